"""Hand-pose inverse kinematics for one arm on the nominal model's MuJoCo kinematics.

Each iteration linearises the hand-pose error with ``mj_jacSite`` and takes a damped
(Levenberg–Marquardt) step that reaches the target to first order while moving the free joints as
close as possible to a reference posture, i.e. the posture term acts in the null space of the
hand task:

    dq = z + Jᵀ (J Jᵀ + λ I)⁻¹ (e − J z),   z = q_ref − q,   λ = λ_e ‖e‖² + λ_min.

Joint limits are enforced inside the step by saturation: a joint whose step would leave its range
is clamped to the bound and the step is re-solved for the others (the clamp is redone every
iteration, so a joint leaves its bound as soon as the task pulls it inward). Frozen joints keep
their starting value. If an attempt does not converge, the solve restarts from fixed fallback
postures, so the result is deterministic. Targets and results are in the body (``torso``) frame;
angles in rad, positions in m, quaternions ``[w, x, y, z]``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy._core.umath import clip as _clip

from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.posture.batch import batch_attempt
from bodyimage.posture.target import HandTarget
from bodyimage.robot.model import BODY_FRAME, SIDES, RobotModel


@dataclass(frozen=True)
class IKResult:
    """Outcome of one hand-pose IK solve.

    Attributes:
        side: the arm that was solved.
        qpos: full joint vector (nq,) in rad; joints of the other arm are those of the start.
        converged: whether the position and orientation errors are within tolerance.
        position_error: distance of the grip site from the target position (m).
        orientation_error: rotation angle between grip-site and target orientation (rad), or
            None for a position-only target.
        iterations: total iterations over all attempts.
        restarts: number of fallback starts used (0 if the first attempt converged).
    """

    side: str
    qpos: np.ndarray
    converged: bool
    position_error: float
    orientation_error: float | None
    iterations: int
    restarts: int


class HandIK:
    """Damped least-squares hand-pose IK with joint limits, frozen joints and a posture term.

    The solver owns one ``MjData`` that it reuses; an instance is not thread-safe.

    Args:
        robot: the robot model (default: the packaged nominal model).
        reference: reference posture for the redundancy, a full qpos or a keyframe name
            (default keyframe ``initial``).
        orientation_weight: length (m) that one radian of orientation error counts as against
            position error in the least-squares step.
        position_tolerance: convergence threshold on the position error (m).
        orientation_tolerance: convergence threshold on the orientation error (rad).
        posture_tolerance: after the task has converged, iterate on the posture term until the
            largest joint step is below this (rad); ``math.inf`` stops as soon as the task is met.
        max_iterations: iteration budget of one attempt.
        max_step: largest joint change in one iteration (rad).
        damping: λ_e, the error-proportional damping (1/m²).
        min_damping: λ_min, the constant damping floor (m²).
    """

    def __init__(
        self,
        robot: RobotModel | None = None,
        *,
        reference: np.ndarray | str = "initial",
        orientation_weight: float = 0.2,
        position_tolerance: float = 1e-6,
        orientation_tolerance: float = 1e-6,
        posture_tolerance: float = 1e-3,
        posture_gain: float = 1.0,
        max_iterations: int = 60,
        max_step: float = 0.5,
        damping: float = 0.1,
        min_damping: float = 1e-10,
    ):
        self.robot = robot if robot is not None else RobotModel()
        self.model = self.robot.model
        self.data = mujoco.MjData(self.model)
        for name, value in (
            ("orientation_weight", orientation_weight),
            ("position_tolerance", position_tolerance),
            ("orientation_tolerance", orientation_tolerance),
            ("posture_tolerance", posture_tolerance),
            ("max_step", max_step),
        ):
            if not value > 0:
                raise InvalidInputError(f"{name} must be positive; got {value}.")
        if max_iterations < 1:
            raise InvalidInputError(f"max_iterations must be at least 1; got {max_iterations}.")
        self._initial = self.robot.keyframe("initial")
        self._masks: dict[tuple[str, tuple[str, ...]], np.ndarray] = {}
        self.reference = self._full_qpos(reference, "reference")
        self.orientation_weight = float(orientation_weight)
        self.position_tolerance = float(position_tolerance)
        self.orientation_tolerance = float(orientation_tolerance)
        self.posture_tolerance = float(posture_tolerance)
        self.posture_gain = float(posture_gain)
        self.max_iterations = int(max_iterations)
        self.max_step = float(max_step)
        self.damping = float(damping)
        self.min_damping = float(min_damping)
        self._torso = self.robot.body_id(BODY_FRAME)
        # With every joint in the two arms (the nominal model), the body frame never moves.
        arm_joints = {j for side in SIDES for j in self.robot.arm_joints(side)}
        self._torso_fixed = arm_joints == set(self.robot.joint_names)
        self.data.qpos[:] = self.reference
        mujoco.mj_kinematics(self.model, self.data)
        self._arms = {side: _ArmBuffers(self.robot, side, self.data) for side in SIDES}

    # ----------------------------------------------------------------------------- helpers
    def _full_qpos(self, q: np.ndarray | str | None, what: str) -> np.ndarray:
        if q is None:
            return self._initial
        if isinstance(q, str):
            return self.robot.keyframe(q)
        arr = np.asarray(q, dtype=float)
        if arr.shape != (self.model.nq,) or not np.all(np.isfinite(arr)):
            raise InvalidInputError(
                f"{what} must be a finite qpos of shape ({self.model.nq},); got shape {arr.shape}."
            )
        return arr.copy()

    def free_mask(self, side: str, frozen: Iterable[str] = ()) -> np.ndarray:
        """1.0 for each of ``side``'s 10 arm joints that may move, 0.0 for frozen ones."""
        key = (side, tuple(frozen))
        mask = self._masks.get(key)
        if mask is None:
            mask = self._masks[key] = self._free_mask(side, key[1])
            mask.flags.writeable = False
        return mask

    def _free_mask(self, side: str, frozen: tuple[str, ...]) -> np.ndarray:
        arm = self._arms[side] if side in self._arms else None
        if arm is None:
            raise UnknownNameError("side", side, SIDES)
        mask = np.ones(len(arm.names))
        for name in frozen:
            if name not in arm.names:
                if name in self.robot.joint_names:
                    raise InvalidInputError(
                        f"Frozen joint {name!r} is not a joint of the {side} arm; the other arm "
                        "never moves in a one-arm solve."
                    )
                raise UnknownNameError("joint", name, self.robot.joint_names)
            mask[arm.names.index(name)] = 0.0
        return mask

    def _target_in_world(self, target: HandTarget, arm: _ArmBuffers) -> None:
        """Write the target pose in MuJoCo's world frame into ``arm`` (body pose from ``data``)."""
        torso = self._torso
        mujoco.mju_mulMatVec3(arm.pos_t, self.data.xmat[torso], target.position)
        mujoco.mju_addTo3(arm.pos_t, self.data.xpos[torso])
        arm.has_ori = target.quaternion is not None
        if arm.has_ori:
            mujoco.mju_mulQuat(arm.quat_t, self.data.xquat[torso], target.quaternion)

    # ----------------------------------------------------------------------------- solving
    def solve(
        self,
        target: HandTarget,
        q0: np.ndarray | str | None = None,
        *,
        frozen: Iterable[str] = (),
        reference: np.ndarray | str | None = None,
    ) -> IKResult:
        """Solve for ``target`` (body frame) starting from ``q0``.

        Args:
            target: hand target of one arm, body frame.
            q0: start posture, a full qpos (rad) or keyframe name; default keyframe ``initial``.
                Joints outside the target's arm and frozen joints keep their ``q0`` values.
            frozen: names of joints of the target's arm that must not move.
            reference: posture the redundancy is pulled toward (default: the solver's).

        Returns:
            The result; if no attempt converged, the attempt with the smallest error.
        """
        if not isinstance(target, HandTarget):
            raise InvalidInputError(f"target must be a HandTarget; got {type(target).__name__}.")
        start = self._full_qpos(q0, "q0")
        ref = self.reference if reference is None else self._full_qpos(reference, "reference")
        mask = self.free_mask(target.side, frozen)
        return self._solve(target, start, ref, mask)

    def solve_many(
        self,
        targets: Sequence[HandTarget],
        q0: np.ndarray | str | None = None,
        *,
        frozen: Iterable[str] = (),
        reference: np.ndarray | str | None = None,
        vectorized: bool = True,
    ) -> list[IKResult]:
        """Solve a batch of targets (body frame), in order.

        Args:
            targets: hand targets, either arm.
            q0: one start for all (full qpos or keyframe name) or an (N, nq) array of starts.
            frozen: joints that must not move; each target uses the names of its own arm.
            reference: posture the redundancy is pulled toward (default: the solver's).
            vectorized: iterate all targets together (NumPy across the batch); targets that do
                not converge so are solved again one by one with the fallback starts. False
                solves every target with :meth:`solve`.
        """
        frozen = tuple(frozen)
        for i, target in enumerate(targets):
            if not isinstance(target, HandTarget):
                raise InvalidInputError(f"target {i} is not a HandTarget.")
        starts = self._starts(q0, len(targets))
        ref = self.reference if reference is None else self._full_qpos(reference, "reference")
        masks = {}
        for side in SIDES:
            own = set(self._arms[side].names)
            mine = tuple(j for j in frozen if j in own)
            unknown = [j for j in frozen if j not in self.robot.joint_names]
            if unknown:
                raise UnknownNameError("joint", unknown[0], self.robot.joint_names)
            masks[side] = self.free_mask(side, mine)
        if not vectorized:
            return [self._solve(t, starts[i], ref, masks[t.side]) for i, t in enumerate(targets)]
        out: list[IKResult | None] = [None] * len(targets)
        for side in SIDES:
            idx = [i for i, t in enumerate(targets) if t.side == side]
            for has_ori in (True, False):
                group = [i for i in idx if (targets[i].quaternion is not None) == has_ori]
                if group:
                    self._solve_group(targets, group, starts, ref, masks[side], out)
        return out  # type: ignore[return-value]

    def _solve_group(
        self,
        targets: Sequence[HandTarget],
        group: list[int],
        starts: np.ndarray,
        ref: np.ndarray,
        mask: np.ndarray,
        out: list,
    ) -> None:
        """Vectorised first attempt for targets of one arm and one kind; fallbacks one by one."""
        arm = self._arms[targets[group[0]].side]
        data = self.data
        pos_w = np.zeros((len(group), 3))
        has_ori = targets[group[0]].quaternion is not None
        quat_w = np.zeros((len(group), 4)) if has_ori else None
        for k, i in enumerate(group):
            data.qpos[:] = starts[i]
            if not self._torso_fixed:
                mujoco.mj_kinematics(self.model, data)
            self._target_in_world(targets[i], arm)
            pos_w[k] = arm.pos_t
            if quat_w is not None:
                quat_w[k] = arm.quat_t
        q_start = starts[group][:, arm.qslice]
        free = mask > 0
        ref_arm = np.broadcast_to(ref[arm.qslice], q_start.shape)
        gain = self.posture_gain
        n = len(group)
        best_q = q_start.copy()
        best_score = np.full(n, np.inf)
        best_ep = np.full(n, np.inf)
        best_er = np.full(n, np.inf) if has_ori else None
        done = np.zeros(n, dtype=bool)
        iterations = np.zeros(n, dtype=int)
        restarts = np.zeros(n, dtype=int)
        # The same sequence of attempts as the one-target solver, each vectorised over the
        # targets still open: start with the posture term, then the task alone followed by a
        # posture polish, then the fallback starts.
        for attempt in range(len(arm.fallbacks) + 1):
            todo = np.flatnonzero(~done)
            if todo.size == 0:
                break
            if (attempt > 0 or iterations.any()) and todo.size < 16:
                # Few left: NumPy's per-call cost outweighs the batch; solve them one by one.
                for k in todo:
                    res = self._solve(targets[group[k]], starts[group[k]], ref, mask)
                    best_q[k] = res.qpos[arm.qslice]
                    best_ep[k] = res.position_error
                    if best_er is not None:
                        best_er[k] = res.orientation_error
                    done[k] = res.converged
                    iterations[k] += res.iterations
                    restarts[k] = attempt + res.restarts
                break
            base = np.clip(q_start, arm.lo, arm.hi) if attempt == 0 else arm.fallbacks[attempt - 1]
            seeds_all = np.where(free, base, q_start)
            restarts[todo] = attempt
            for g in (gain, 0.0) if gain > 0.0 else (0.0,):
                todo = np.flatnonzero(~done)
                if todo.size == 0 or (g != gain and todo.size < 16):
                    break
                args = (pos_w[todo], None if quat_w is None else quat_w[todo])
                ok, q, ep, er, its = batch_attempt(
                    self, arm, *args, seeds_all[todo], ref_arm[todo], mask, g
                )
                iterations[todo] += its
                if g == 0.0 and gain > 0.0 and ok.any():
                    sel = np.flatnonzero(ok)
                    for g2 in (gain, 0.25 * gain):
                        sub = todo[sel]
                        args2 = (pos_w[sub], None if quat_w is None else quat_w[sub])
                        ok2, q2, ep2, er2, its2 = batch_attempt(
                            self, arm, *args2, q[sel], ref_arm[sub], mask, g2
                        )
                        iterations[sub] += its2
                        q[sel[ok2]], ep[sel[ok2]] = q2[ok2], ep2[ok2]
                        if er is not None:
                            er[sel[ok2]] = er2[ok2]
                        if ok2.all():
                            break
                        sel = sel[~ok2]  # retry gently; failures keep the converged posture
                score = ep**2 + (0.0 if er is None else (self.orientation_weight * er) ** 2)
                better = ok | (score < best_score[todo])
                upd = todo[better]
                best_q[upd], best_ep[upd], best_score[upd] = q[better], ep[better], score[better]
                if best_er is not None:
                    best_er[upd] = er[better]
                done[todo[ok]] = True
        for k, i in enumerate(group):
            qpos = starts[i].copy()
            qpos[arm.qslice] = best_q[k]
            out[i] = IKResult(
                side=arm.side,
                qpos=qpos,
                converged=bool(done[k]),
                position_error=float(best_ep[k]),
                orientation_error=None if best_er is None else float(best_er[k]),
                iterations=int(iterations[k]),
                restarts=int(restarts[k]),
            )

    def _starts(self, q0: np.ndarray | str | None, n: int) -> np.ndarray:
        if q0 is None or isinstance(q0, str):
            return np.tile(self._full_qpos(q0, "q0"), (n, 1))
        arr = np.asarray(q0, dtype=float)
        if arr.ndim == 1:
            return np.tile(self._full_qpos(arr, "q0"), (n, 1))
        if arr.shape != (n, self.model.nq) or not np.all(np.isfinite(arr)):
            raise InvalidInputError(
                f"q0 must be a qpos ({self.model.nq},) or ({n}, {self.model.nq}); got {arr.shape}."
            )
        return arr

    def _solve(
        self, target: HandTarget, start: np.ndarray, ref: np.ndarray, mask: np.ndarray
    ) -> IKResult:
        arm = self._arms[target.side]
        data = self.data
        data.qpos[:] = start
        if not self._torso_fixed:
            mujoco.mj_kinematics(self.model, data)
        self._target_in_world(target, arm)
        arm.set_rows(self.orientation_weight)
        ref_arm = ref[arm.qslice]
        q_start = start[arm.qslice]
        seed = np.minimum(np.maximum(q_start, arm.lo), arm.hi)
        if not mask.all():
            seed = np.where(mask > 0, seed, q_start)

        # Attempts: the seed with the posture term; if that fails, the task alone from the same
        # seed and a posture polish from where it converged; then the same from fixed fallbacks.
        gain = self.posture_gain
        best: tuple[float, np.ndarray, float, float | None] | None = None
        iterations = restarts = 0
        converged = False
        for attempt in range(len(arm.fallbacks) + 1):
            if attempt > 0:
                seed = np.where(mask > 0, arm.fallbacks[attempt - 1], q_start)
            restarts = attempt
            for g in (gain, 0.0) if gain > 0.0 else (0.0,):
                ok, q, it, ep, er = self._attempt(arm, seed, ref_arm, mask, g)
                iterations += it
                if ok and g == 0.0 and gain > 0.0:
                    # Polish toward the reference posture; gentler if the full step fails.
                    for g2 in (gain, 0.25 * gain):
                        ok2, q2, it2, ep2, er2 = self._attempt(arm, q, ref_arm, mask, g2)
                        iterations += it2
                        if ok2:
                            q, ep, er = q2, ep2, er2
                            break
                score = ep * ep + (0.0 if er is None else (self.orientation_weight * er) ** 2)
                if ok or best is None or score < best[0]:
                    best = (score, q, ep, er)
                if ok:
                    converged = True
                    break
            if converged:
                break
        assert best is not None
        qpos = start.copy()
        qpos[arm.qslice] = best[1]
        return IKResult(
            side=target.side,
            qpos=qpos,
            converged=converged,
            position_error=best[2],
            orientation_error=best[3],
            iterations=iterations,
            restarts=restarts,
        )

    def _attempt(
        self, arm: _ArmBuffers, seed: np.ndarray, ref: np.ndarray, mask: np.ndarray, gain: float
    ) -> tuple[bool, np.ndarray, int, float, float | None]:
        """One damped-least-squares run from ``seed``; returns (ok, q, iterations, ep, er)."""
        model, data = self.model, self.data
        sid = arm.site
        has_ori = arm.has_ori
        w = self.orientation_weight
        w2 = w * w
        tp2 = self.position_tolerance**2
        to2 = self.orientation_tolerance**2
        post_tol = self.posture_tolerance
        lam_e, lam_min, max_step = self.damping, self.min_damping, self.max_step
        max_it = self.max_iterations
        sub, dot, norm, clip = mujoco.mju_sub, mujoco.mju_dot, mujoco.mju_norm, _clip
        e, e_p, e_r, jac_arm, jw, z, dq, qn = (
            arm.e,
            arm.e_p,
            arm.e_r,
            arm.jac_arm,
            arm.jw,
            arm.z,
            arm.dq,
            arm.qn,
        )
        mm, mm_flat, eye_flat, y, tmp = arm.mm, arm.mm_flat, arm.eye_flat, arm.y, arm.tmp
        t1, t2, lo, hi = arm.t1, arm.t2, arm.lo, arm.hi
        xpos, xmat, pos_t, quat, quat_t, rvec, rvec_w = (
            arm.xpos,
            arm.xmat,
            arm.pos_t,
            arm.quat,
            arm.quat_t,
            arm.rvec,
            arm.rvec_w,
        )
        scale, gmask, frozen, lo_free, hi_free = arm.mask_arrays(mask, gain)
        use_z = gain > 0.0
        # Frozen joints get their own value as reference, so that z = gain (ref - q) is zero there.
        ref_eff = arm.ref
        np.copyto(ref_eff, ref)
        np.copyto(ref_eff, seed, where=frozen)
        ref = ref_eff
        body_quat = arm.body_quat

        q = arm.q  # a view of data.qpos: writing q moves the model
        q[:] = seed
        best_q = seed.copy()
        best_score = math.inf
        best_ep2 = best_er2 = math.inf
        ep2 = er2 = 0.0
        margin = -1.0  # lower bound on the free joints' distance to their limits (rad)
        last_peak = math.inf  # size of the previous step (rad)
        stall = 0
        it = 0
        ok = False
        while it < max_it:
            it += 1
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            sub(e_p, pos_t, xpos)
            ep2 = dot(e_p, e_p)
            if has_ori:
                if body_quat is None:
                    mujoco.mju_mat2Quat(quat, xmat)
                    mujoco.mju_subQuat(rvec, quat_t, quat)
                else:
                    mujoco.mju_subQuat(rvec, quat_t, body_quat)
                mujoco.mju_mulMatVec3(rvec_w, xmat, rvec)
                er2 = dot(rvec_w, rvec_w)
                mujoco.mju_scl(e_r, rvec_w, w)
            score = ep2 + w2 * er2
            task_ok = ep2 <= tp2 and er2 <= to2
            if score < best_score:
                stall = 0 if score < best_score * 0.999 else stall + 1
                best_score, best_ep2, best_er2 = score, ep2, er2
                best_q[:] = q
            else:
                stall += 1
            if task_ok and (it == max_it or not use_z or last_peak <= post_tol):
                ok = True
                break
            if stall > 12 and not task_ok:
                break
            mujoco.mj_jacSite(model, data, arm.jacp, arm.jacr, sid)
            np.multiply(jac_arm, scale, out=jw)
            mujoco.mju_mulMatMatT(mm, jw, jw)
            lam = lam_e * score + lam_min
            mujoco.mju_addToScl(mm_flat, eye_flat, lam)
            mujoco.mju_cholFactor(mm, 0.0)
            if use_z:
                sub(z, ref, q)
                if gain != 1.0:
                    mujoco.mju_scl(z, z, gain)
                mujoco.mju_mulMatVec(tmp, jw, z)
                sub(tmp, e, tmp)
                mujoco.mju_cholSolve(y, mm, tmp)
                mujoco.mju_mulMatTVec(dq, jw, y)
                mujoco.mju_addTo(dq, z)
            else:
                mujoco.mju_cholSolve(y, mm, e)
                mujoco.mju_mulMatTVec(dq, jw, y)
            peak = norm(dq)
            near = peak >= margin
            if near:
                mujoco.mju_add(qn, q, dq)
                clip(qn, lo, hi, out=t2)
                sub(t1, qn, t2)
                if dot(t1, t1) > 0.0:
                    self._saturate(arm, q, ref, scale, gmask, lam)
                    peak = norm(dq)
            if task_ok and peak <= post_tol:
                ok = True
                break
            if peak > max_step:
                mujoco.mju_addToScl(q, dq, max_step / peak)
                peak = max_step
            else:
                mujoco.mju_addTo(q, dq)
            if near:
                np.subtract(q, lo_free, out=t1)
                np.subtract(hi_free, q, out=t2)
                margin = min(t1.min(), t2.min())
            else:
                margin -= peak
            last_peak = peak
        if ok:
            return True, q.copy(), it, math.sqrt(ep2), (math.sqrt(er2) if has_ori else None)
        er = math.sqrt(best_er2) if has_ori else None
        return False, best_q, it, math.sqrt(best_ep2), er

    @staticmethod
    def _saturate(
        arm: _ArmBuffers,
        q: np.ndarray,
        ref: np.ndarray,
        scale: np.ndarray,
        gmask: np.ndarray,
        lam: float,
    ) -> None:
        """Re-solve the step ``arm.dq`` with the joints that would leave their range clamped.

        On entry ``arm.qn`` holds ``q + dq`` and ``arm.t2`` its clip to the joint ranges.
        """
        dq, qn, clipped = arm.dq, arm.qn, arm.t2
        jw, z, mm, y, tmp = arm.jw, arm.z, arm.mm, arm.y, arm.tmp
        scale_w = scale.copy()
        gmask_w = gmask.copy()
        e_eff = arm.e.copy()
        dq_fix = np.zeros_like(dq)
        jw_full = arm.jac_arm * arm.rowscale
        for _ in range(len(q)):
            out = np.flatnonzero(qn != clipped)
            if out.size == 0:
                break
            steps = clipped[out] - q[out]
            dq_fix[out] = steps
            scale_w[:, out] = 0.0
            gmask_w[out] = 0.0
            e_eff -= jw_full[:, out] @ steps
            np.multiply(arm.jac_arm, scale_w, out=jw)
            np.subtract(ref, q, out=z)
            np.multiply(z, gmask_w, out=z)
            mujoco.mju_mulMatMatT(mm, jw, jw)
            mujoco.mju_addToScl(arm.mm_flat, arm.eye_flat, lam)
            mujoco.mju_mulMatVec(tmp, jw, z)
            np.subtract(e_eff, tmp, out=tmp)
            mujoco.mju_cholFactor(mm, 0.0)
            mujoco.mju_cholSolve(y, mm, tmp)
            mujoco.mju_mulMatTVec(dq, jw, y)
            dq += z
            dq += dq_fix
            np.add(q, dq, out=qn)
            _clip(qn, arm.lo, arm.hi, out=clipped)
        np.subtract(clipped, q, out=dq)


class _ArmBuffers:
    """Preallocated arrays of one arm's solve (no allocation inside the iteration loop)."""

    def __init__(self, robot: RobotModel, side: str, data: mujoco.MjData):
        model = robot.model
        self.side = side
        self.names = list(robot.arm_joints(side))
        self.qadr = robot.qpos_index(tuple(self.names))
        n = len(self.qadr)
        if not np.array_equal(self.qadr, np.arange(self.qadr[0], self.qadr[0] + n)):
            raise InvalidInputError(f"The {side} arm's joints must be contiguous in qpos.")
        self.qslice = slice(int(self.qadr[0]), int(self.qadr[0]) + n)
        self.q = data.qpos[self.qslice]
        self.site = robot.site_id(f"{side}_hand_grip")
        self.xpos = data.site_xpos[self.site]
        self.xmat = data.site_xmat[self.site]
        # The grip site's orientation is its body's when the site is not rotated on the body.
        body = int(model.site_bodyid[self.site])
        rotated = not np.allclose(model.site_quat[self.site], [1.0, 0.0, 0.0, 0.0], atol=0.0)
        self.body_quat = None if rotated else data.xquat[body]
        lim = robot.joint_limits(tuple(self.names))
        self.lo, self.hi = lim[:, 0].copy(), lim[:, 1].copy()
        # Fallback starts: home, then the range midpoints, then fixed interior points.
        home = robot.keyframe("home")[self.qadr]
        mid = 0.5 * (self.lo + self.hi)
        rng = np.random.default_rng(20240605)
        extra = [self.lo + (self.hi - self.lo) * rng.uniform(0.2, 0.8, n) for _ in range(2)]
        self.fallbacks = [np.clip(home, self.lo, self.hi), mid, *extra]

        self.jac = np.zeros((6, model.nv))
        self.jacp = self.jac[:3]
        self.jacr = self.jac[3:]
        self.quat = np.zeros(4)
        self.rvec = np.zeros(3)
        self.rvec_w = np.zeros(3)
        self.z = np.zeros(n)
        self.dq = np.zeros(n)
        self.qn = np.zeros(n)
        self.t1 = np.zeros(n)
        self.t2 = np.zeros(n)
        self.pos_t = np.zeros(3)
        self.quat_t = np.array([1.0, 0.0, 0.0, 0.0])
        self.has_ori = False
        self._rows_key: tuple[int, float] | None = None
        self._mask_cache: dict[tuple, tuple] = {}
        self.ref = np.zeros(n)
        self.set_rows(1.0)

    def mask_arrays(
        self, mask: np.ndarray, gain: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Column scale, posture gains, frozen flags and the free joints' bounds of a mask."""
        key = (mask.tobytes(), gain, self._rows_key)
        arrays = self._mask_cache.get(key)
        if arrays is None:
            free = mask > 0
            arrays = (
                self.rowscale * mask,
                gain * mask,
                ~free,
                np.where(free, self.lo, -np.inf),
                np.where(free, self.hi, np.inf),
            )
            self._mask_cache[key] = arrays
        return arrays

    def set_rows(self, weight: float) -> None:
        """Use the buffers of 3 (position) or 6 (pose) task rows."""
        m = 6 if self.has_ori else 3
        if (m, weight) == self._rows_key:
            return
        self._rows_key = (m, weight)
        n = len(self.qadr)
        self.rows = m
        self.e = np.zeros(m)
        self.e_p = self.e[:3]
        self.e_r = self.e[3:]
        self.tmp = np.zeros(m)
        self.y = np.zeros(m)
        self.mm = np.zeros((m, m))
        self.mm_flat = self.mm.reshape(-1)
        self.eye_flat = np.eye(m).reshape(-1)
        self.jw = np.zeros((m, n))
        self.jac_arm = self.jac[:m, self.qslice]
        self.rowscale = np.ones((m, 1))
        self.rowscale[3:] = weight
