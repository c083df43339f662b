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
postures, so the result is deterministic; it does not restart when the target is provably out of
the arm's reach (exact chain geometry, see ``HandIK._out_of_reach``), since no start could
converge. An attempt ends when the hand is within the position and orientation tolerances and the
posture term has settled (the Euclidean norm of the last joint step is at most
``posture_tolerance``). Targets and results are in the body (``torso``) frame; angles in rad,
positions in m, quaternions ``[w, x, y, z]``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

try:  # the clip ufunc itself, without np.clip's Python wrapper (a hot path)
    from numpy._core.umath import clip as _clip  # numpy >= 2
except ImportError:  # numpy 1.26
    from numpy.core.umath import clip as _clip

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

    The solver iterates on the robot's kinematic skeleton (:attr:`RobotModel.kinematic_skeleton`,
    the same kinematics without muscles and geoms) and owns one ``MjData`` of it that it reuses;
    an instance is not thread-safe.

    Args:
        robot: the robot model (default: the packaged nominal model).
        reference: reference posture for the redundancy, a full qpos or a keyframe name
            (default keyframe ``initial``).
        orientation_weight: length (m) that one radian of orientation error counts as against
            position error in the least-squares step.
        position_tolerance: convergence threshold on the position error (m).
        orientation_tolerance: convergence threshold on the orientation error (rad).
        posture_tolerance: after the task has converged, iterate on the posture term until the
            joint step (Euclidean norm over the arm's joints, rad) is at most this; the posture
            returned always meets the task tolerances. ``math.inf`` stops as soon as the task
            is met.
        posture_gain: gain of the posture term ``z``.
        max_iterations: iteration budget of one attempt.
        max_step: largest Euclidean norm of the joint step in one iteration (rad); longer steps
            are scaled down to it.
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
        max_step: float = 1.0,
        damping: float = 0.1,
        min_damping: float = 1e-10,
    ):
        self.robot = robot if robot is not None else RobotModel()
        self.model = self.robot.kinematic_skeleton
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
        torso = self._torso
        self._torso_pose = tuple(
            a[torso].copy() for a in (self.data.xpos, self.data.xmat, self.data.xquat)
        )
        self._arms = {side: _ArmBuffers(self.robot, self.model, side, self.data) for side in SIDES}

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
        if self._torso_fixed:
            xpos, xmat, xquat = self._torso_pose
        else:
            torso = self._torso
            xpos, xmat, xquat = self.data.xpos[torso], self.data.xmat[torso], self.data.xquat[torso]
        quat = target.quaternion
        arm.has_ori = quat is not None
        if quat is not None:
            mujoco.mju_mulPose(arm.pos_t, arm.quat_t, xpos, xquat, target.position, quat)
        else:
            mujoco.mju_mulMatVec3(arm.pos_t, xmat, target.position)
            mujoco.mju_addTo3(arm.pos_t, xpos)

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
        closed = np.zeros(n, dtype=bool)  # out of reach: no fallback start can converge
        for attempt in range(len(arm.fallbacks) + 1):
            if attempt == 1:
                for k in np.flatnonzero(~done):
                    self._target_in_world(targets[group[k]], arm)
                    closed[k] = self._out_of_reach(arm, starts[group[k]], mask)
            todo = np.flatnonzero(~(done | closed))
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
                todo = np.flatnonzero(~(done | closed))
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
        sl = arm.qslice
        ref_arm = ref[sl]
        q_start = start[sl]
        plan = arm.mask_arrays(mask)
        seed = _clip(q_start, arm.lo, arm.hi)
        if not plan.all_free:
            np.copyto(seed, q_start, where=plan.frozen)

        # Attempts: the seed with the posture term; if that fails, the task alone from the same
        # seed and a posture polish from where it converged; then the same from fixed fallbacks,
        # unless the target is out of the arm's reach (then no start can converge).
        gain = self.posture_gain
        gains = (gain, 0.0) if gain > 0.0 else (0.0,)
        best: tuple[float, np.ndarray, float, float | None] | None = None
        iterations = restarts = 0
        converged = False
        for attempt in range(len(arm.fallbacks) + 1):
            if attempt > 0:
                if attempt == 1 and self._out_of_reach(arm, start, mask):
                    break
                seed = np.where(mask > 0, arm.fallbacks[attempt - 1], q_start)
            restarts = attempt
            for g in gains:
                ok, q, it, ep, er = self._attempt(arm, seed, ref_arm, plan, g)
                iterations += it
                if ok and g == 0.0 and gain > 0.0:
                    # Polish toward the reference posture; gentler if the full step fails.
                    for g2 in (gain, 0.25 * gain):
                        ok2, q2, it2, ep2, er2 = self._attempt(arm, q, ref_arm, plan, g2)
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
        qpos[sl] = best[1]
        return IKResult(
            side=target.side,
            qpos=qpos,
            converged=converged,
            position_error=best[2],
            orientation_error=best[3],
            iterations=iterations,
            restarts=restarts,
        )

    def out_of_reach(
        self, target: HandTarget, q0: np.ndarray | str | None = None, *, frozen: Iterable[str] = ()
    ) -> bool:
        """Whether no posture that moves only the non-frozen joints from ``q0`` reaches
        ``target``, by the exact chain geometry (see :meth:`_out_of_reach`); cheap (one
        kinematics pass). False means possibly reachable, not certainly."""
        return self._reach_test(
            target, self._full_qpos(q0, "q0"), self.free_mask(target.side, frozen)
        )

    def _reach_test(self, target: HandTarget, start: np.ndarray, mask: np.ndarray) -> bool:
        """:meth:`out_of_reach` without the input checks (a valid qpos and free mask)."""
        arm = self._arms[target.side]
        if not self._torso_fixed:
            self.data.qpos[:] = start
            mujoco.mj_kinematics(self.model, self.data)
        self._target_in_world(target, arm)
        return self._out_of_reach(arm, start, mask)

    def _out_of_reach(self, arm: _ArmBuffers, start: np.ndarray, mask: np.ndarray) -> bool:
        """Whether no posture that moves only ``mask``'s free joints reaches the target.

        Exact geometry of the arm's serial chain of hinges (checked when the arm is set up):
        the anchor ``A`` of the first free joint stays where the start puts it, the distance
        between consecutive joint anchors never changes, and the anchor ``H`` of the last joint
        (the wrist centre) is rigid in the grip-site frame, at ``h`` there. By the triangle
        inequality ``|H − A|`` lies in ``[reach_min, reach_max]`` for every posture. A result
        within the tolerances has ``H`` within ``tol_p + tol_o·|h|`` of the ``H`` the target
        pose implies (``|h| + tol_p`` of the target position for a position-only target), so
        a target farther than that (plus 1 nm for rounding) from the reachable shell cannot
        converge from any start. Uses the world-frame target stored in ``arm``.
        """
        bounds = arm.reach_bounds(mask)
        if bounds is None:
            return False
        joint, reach_min, reach_max = bounds
        data = self.data
        data.qpos[:] = start
        mujoco.mj_kinematics(self.model, data)
        anchor = data.xanchor[joint]
        if arm.has_ori:
            wrist = np.zeros(3)
            mujoco.mju_rotVecQuat(wrist, arm.h_site, arm.quat_t)
            wrist += arm.pos_t
            slack = self.position_tolerance + self.orientation_tolerance * arm.h_norm
        else:
            wrist = arm.pos_t
            slack = self.position_tolerance + arm.h_norm
        dist = float(np.linalg.norm(wrist - anchor))
        slack += 1e-9
        return dist > reach_max + slack or dist < reach_min - slack

    def _attempt(
        self, arm: _ArmBuffers, seed: np.ndarray, ref: np.ndarray, plan: _MaskPlan, gain: float
    ) -> tuple[bool, np.ndarray, int, float, float | None]:
        """One damped-least-squares run from ``seed``; returns (ok, q, iterations, ep, er).

        The iteration works on the full joint vector (``data.qpos``, one dof per joint) so that
        every array MuJoCo and NumPy touch is contiguous; joints that are not free have a zero
        Jacobian column and a zero posture term, so they keep their value exactly. The step is
        computed on the unweighted task rows: weighting the orientation rows by ``w`` with
        damping ``λ I`` gives the same step as no row weights with damping
        ``λ diag(1, 1, 1, 1/w², 1/w², 1/w²)`` (the weights cancel in ``Jᵀ (J Jᵀ + Λ)⁻¹``).
        """
        model, data = self.model, self.data
        kinematics, com_pos, jac_site = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_jacSite
        # NumPy ufuncs with a positional output and MuJoCo's own small-matrix products (np.dot
        # goes through a Python dispatcher): the cheapest calls for small arrays.
        sub, add, norm = np.subtract, np.add, mujoco.mju_norm
        mat_vec, mat_t_vec = mujoco.mju_mulMatVec, mujoco.mju_mulMatTVec
        sid = arm.site
        has_ori = arm.has_ori
        w2 = self.orientation_weight**2
        tp2 = self.position_tolerance**2
        to2 = self.orientation_tolerance**2
        post_tol = self.posture_tolerance
        lam_e, lam_min, max_step = self.damping, self.min_damping, self.max_step
        max_it = self.max_iterations
        e, e_p, e_r, jm, z, dq, qn, clipped = (
            arm.e, arm.e_p, arm.e_r, arm.jac_rows, arm.z, arm.dq, arm.qn, arm.clipped
        )  # fmt: skip
        mm, mm_flat, damp_flat, y, tmp = arm.mm, arm.mm_flat, arm.damp_flat, arm.y, arm.tmp
        xpos, xmat, quat, quat_t, rvec = arm.xpos, arm.xmat, arm.quat, arm.quat_t, arm.rvec
        rot = arm.xmat33
        pos_t = arm.pos_t
        frozen_runs, lo_free, hi_free = plan.frozen_runs, plan.lo_free, plan.hi_free
        use_z = gain > 0.0
        body_quat = arm.body_quat
        cur_quat = quat if body_quat is None else body_quat

        q = data.qpos  # writing q moves the model; only the free joints ever change
        q_arm = arm.q
        q_arm[:] = seed
        # Reference: the arm's free joints are pulled toward ``ref``; every other joint has its
        # own value as reference, so that its posture term z = gain (ref - q) is exactly zero.
        ref_full = arm.ref_full
        np.copyto(ref_full, q)
        np.copyto(ref_full[arm.qslice], ref, where=plan.free)
        best_q = q.copy()
        best_score = math.inf
        best_ep2 = best_er2 = math.inf
        ep2 = er2 = 0.0
        last_peak = math.inf  # size of the previous step (rad)
        stall = 0
        it = 0
        ok = False
        while it < max_it:
            it += 1
            kinematics(model, data)
            sub(pos_t, xpos, e_p)
            if has_ori:
                if body_quat is None:
                    mujoco.mju_mat2Quat(quat, xmat)
                mujoco.mju_subQuat(rvec, quat_t, cur_quat)
                mat_vec(e_r, rot, rvec)
                ex, ey, ez, rx, ry, rz = e.tolist()
                er2 = rx * rx + ry * ry + rz * rz
            else:
                ex, ey, ez = e.tolist()
            ep2 = ex * ex + ey * ey + ez * ez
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
            com_pos(model, data)  # mj_jacSite needs the dof axes and subtree centres
            jac_site(model, data, arm.jacp, arm.jacr, sid)
            for a, b in frozen_runs:  # frozen joints: no Jacobian column
                jm[:, a:b] = 0.0
            mujoco.mju_mulMatMatT(mm, jm, jm)
            lam = lam_e * score + lam_min
            mujoco.mju_addToScl(mm_flat, damp_flat, lam)
            mujoco.mju_cholFactor(mm, 0.0)
            if use_z:
                sub(ref_full, q, z)
                if gain != 1.0:
                    mujoco.mju_scl(z, z, gain)
                mat_vec(tmp, jm, z)
                sub(e, tmp, tmp)
                mujoco.mju_cholSolve(y, mm, tmp)
                mat_t_vec(dq, jm, y)
                add(dq, z, dq)
            else:
                mujoco.mju_cholSolve(y, mm, e)
                mat_t_vec(dq, jm, y)
            # Joint limits: q + dq equals its clip to the ranges exactly when it stays inside.
            add(q, dq, qn)
            _clip(qn, lo_free, hi_free, out=clipped)
            if qn.tobytes() != clipped.tobytes():
                self._saturate(arm, q, ref_full, plan, gain, lam)
            peak = norm(dq)
            if task_ok and peak <= post_tol:
                ok = True
                break
            if peak > max_step:
                mujoco.mju_addToScl(q, dq, max_step / peak)
                peak = max_step
            else:
                add(q, dq, q)
            last_peak = peak
        sl = arm.qslice
        if ok:
            return True, q[sl].copy(), it, math.sqrt(ep2), (math.sqrt(er2) if has_ori else None)
        er = math.sqrt(best_er2) if has_ori else None
        return False, best_q[sl], it, math.sqrt(best_ep2), er

    @staticmethod
    def _saturate(
        arm: _ArmBuffers, q: np.ndarray, ref: np.ndarray, plan: _MaskPlan, gain: float, lam: float
    ) -> None:
        """Re-solve the step ``arm.dq`` with the joints that would leave their range clamped.

        On entry ``arm.jac_rows`` holds the Jacobian of the step (frozen columns zero),
        ``arm.qn`` holds ``q + dq`` and ``arm.clipped`` its clip to the free joints' ranges. A
        clamped joint moves exactly to its bound; the others take the damped step with the
        posture term toward ``ref`` for the task error that remains. Clamping is repeated until
        no free joint leaves its range. Overwrites ``arm.jac_rows``.
        """
        sub, add_to = mujoco.mju_sub, mujoco.mju_addTo
        dq, qn, clipped = arm.dq, arm.qn, arm.clipped
        jm, z, mm, y, tmp, e = arm.jac_rows, arm.z, arm.mm, arm.y, arm.tmp, arm.e
        jfull = jm.copy()
        ref_w, dq_fix, e_eff = arm.ref_w, arm.dq_fix, arm.e_eff
        np.copyto(ref_w, ref)
        dq_fix.fill(0.0)
        sl = arm.qslice
        first = sl.start
        clamped: set[int] = set()
        for _ in range(len(arm.qadr)):
            q_l = q[sl].tolist()
            out = [
                (i, c)
                for i, a, c in zip(
                    range(first, sl.stop), qn[sl].tolist(), clipped[sl].tolist(), strict=True
                )
                if a != c and i not in clamped
            ]
            if not out:
                break
            for i, c in out:
                step = c - q_l[i - first]
                dq_fix[i] = step
                clamped.add(i)
                jm[:, i] = 0.0
                ref_w[i] = q_l[i - first]  # no posture term on a clamped joint
            mujoco.mju_mulMatVec(e_eff, jfull, dq_fix)
            sub(e_eff, e, e_eff)
            mujoco.mju_mulMatMatT(mm, jm, jm)
            mujoco.mju_addToScl(arm.mm_flat, arm.damp_flat, lam)
            mujoco.mju_cholFactor(mm, 0.0)
            if gain > 0.0:
                sub(z, ref_w, q)
                if gain != 1.0:
                    mujoco.mju_scl(z, z, gain)
                mujoco.mju_mulMatVec(tmp, jm, z)
                sub(tmp, e_eff, tmp)
                mujoco.mju_cholSolve(y, mm, tmp)
                mujoco.mju_mulMatTVec(dq, jm, y)
                add_to(dq, z)
            else:
                mujoco.mju_cholSolve(y, mm, e_eff)
                mujoco.mju_mulMatTVec(dq, jm, y)
            add_to(dq, dq_fix)
            mujoco.mju_add(qn, q, dq)
            _clip(qn, plan.lo_free, plan.hi_free, out=clipped)
        sub(dq, clipped, q)


@dataclass(frozen=True)
class _MaskPlan:
    """Arrays of one free-joint mask of an arm: arm-length flags, full-length (nv) masks."""

    free: np.ndarray  # arm joints that move (bool)
    frozen: np.ndarray  # arm joints that do not (bool)
    all_free: bool
    frozen_runs: tuple[tuple[int, int], ...]  # dof ranges [a, b) of the arm's frozen joints
    lo_free: np.ndarray  # lower bounds of the free joints, -inf elsewhere
    hi_free: np.ndarray  # upper bounds of the free joints, +inf elsewhere


class _ArmBuffers:
    """Preallocated arrays of one arm's solve (no allocation inside the iteration loop)."""

    def __init__(self, robot: RobotModel, model: mujoco.MjModel, side: str, data: mujoco.MjData):
        if model.nq != model.nv:
            raise InvalidInputError("HandIK needs one dof per joint (hinge or slide joints).")
        self.side = side
        self.names = list(robot.arm_joints(side))
        self.qadr = robot.qpos_index(tuple(self.names))
        n = len(self.qadr)
        if not np.array_equal(self.qadr, np.arange(self.qadr[0], self.qadr[0] + n)):
            raise InvalidInputError(f"The {side} arm's joints must be contiguous in qpos.")
        self.qslice = slice(int(self.qadr[0]), int(self.qadr[0]) + n)
        self.nv = int(model.nv)
        self.q = data.qpos[self.qslice]
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{side}_hand_grip")
        self.xpos = data.site_xpos[self.site]
        self.xmat = data.site_xmat[self.site]
        self.xmat33 = self.xmat.reshape(3, 3)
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
        self._setup_reach(model, data)

        nv = self.nv
        self.jac = np.zeros((6, nv))
        self.jacp = self.jac[:3]
        self.jacr = self.jac[3:]
        self.quat = np.zeros(4)
        self.rvec = np.zeros(3)
        self.z = np.zeros(nv)
        self.dq = np.zeros(nv)
        self.qn = np.zeros(nv)
        self.clipped = np.zeros(nv)
        self.ref_full = np.zeros(nv)
        self.ref_w = np.zeros(nv)
        self.dq_fix = np.zeros(nv)
        self.pos_t = np.zeros(3)
        self.quat_t = np.array([1.0, 0.0, 0.0, 0.0])
        self.has_ori = False
        self._rows_key: tuple[int, float] | None = None
        self._plans: dict[bytes, _MaskPlan] = {}
        self._reach_cache: dict[bytes, tuple[int, float, float] | None] = {}
        self.set_rows(1.0)

    def _setup_reach(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Joint anchors of the arm's chain for the reach test (see ``HandIK._out_of_reach``).

        The test is used only if the joints on the path from the root to the grip site's body
        are exactly the arm's joints, in chain order, and all are hinges; otherwise it is off.
        """
        adr = model.jnt_qposadr.tolist()
        self.joint_ids = [adr.index(int(a)) for a in self.qadr]
        self.segments: np.ndarray | None = None
        body = int(model.site_bodyid[self.site])
        path: list[int] = []
        while body > 0:
            first, count = int(model.body_jntadr[body]), int(model.body_jntnum[body])
            path[:0] = list(range(first, first + count))
            body = int(model.body_parentid[body])
        hinge = mujoco.mjtJoint.mjJNT_HINGE
        if path != self.joint_ids or any(model.jnt_type[j] != hinge for j in path):
            return
        mujoco.mj_kinematics(model, data)
        anchors = data.xanchor[self.joint_ids]
        self.segments = np.linalg.norm(np.diff(anchors, axis=0), axis=1)
        # The last anchor in the grip-site frame: fixed, since no joint lies between them.
        rel = anchors[-1] - data.site_xpos[self.site]
        self.h_site = data.site_xmat[self.site].reshape(3, 3).T @ rel
        self.h_norm = float(np.linalg.norm(self.h_site))

    def reach_bounds(self, mask: np.ndarray) -> tuple[int, float, float] | None:
        """(first free joint id, min, max distance of its anchor to the last anchor), or None."""
        key = mask.tobytes()
        if key not in self._reach_cache:
            free = np.flatnonzero(mask > 0)
            bounds = None
            if self.segments is not None and free.size:
                seg = self.segments[free[0] :]
                total = float(seg.sum())
                longest = float(seg.max()) if seg.size else 0.0
                bounds = (self.joint_ids[free[0]], max(0.0, 2.0 * longest - total), total)
            self._reach_cache[key] = bounds
        return self._reach_cache[key]

    def mask_arrays(self, mask: np.ndarray) -> _MaskPlan:
        """The arrays of a free-joint mask of this arm (cached)."""
        key = mask.tobytes()
        plan = self._plans.get(key)
        if plan is None:
            free = mask > 0
            runs, first = [], self.qslice.start
            for k, f in enumerate(free.tolist()):
                if f:
                    continue
                if runs and runs[-1][1] == first + k:
                    runs[-1][1] += 1
                else:
                    runs.append([first + k, first + k + 1])
            lo_free = np.full(self.nv, -np.inf)
            hi_free = np.full(self.nv, np.inf)
            lo_free[self.qslice] = np.where(free, self.lo, -np.inf)
            hi_free[self.qslice] = np.where(free, self.hi, np.inf)
            plan = self._plans[key] = _MaskPlan(
                free=free,
                frozen=~free,
                all_free=bool(free.all()),
                frozen_runs=tuple((a, b) for a, b in runs),
                lo_free=lo_free,
                hi_free=hi_free,
            )
        return plan

    def set_rows(self, weight: float) -> None:
        """Use the buffers of 3 (position) or 6 (pose) task rows; ``weight`` as in HandIK."""
        m = 6 if self.has_ori else 3
        if (m, weight) == self._rows_key:
            return
        self._rows_key = (m, weight)
        self.rows = m
        self.e = np.zeros(m)
        self.e_p = self.e[:3]
        self.e_r = self.e[3:]
        self.tmp = np.zeros(m)
        self.e_eff = np.zeros(m)
        self.y = np.zeros(m)
        self.mm = np.zeros((m, m))
        self.mm_flat = self.mm.reshape(-1)
        # Damping of the unweighted rows: 1 for position, 1/w² for orientation (see _attempt).
        self.damp_flat = np.diag([1.0] * 3 + [1.0 / weight**2] * (m - 3)).reshape(-1)
        self.jac_rows = self.jac[:m]  # contiguous: the first m rows
