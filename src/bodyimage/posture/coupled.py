"""The coupled rhythm procedure: the scapulohumeral rhythm held on the *final* posture.

The paper's four steps (:mod:`bodyimage.posture.rhythm`) put each coupled scapula joint at
A × the shoulder angle of step 2, solved with the scapula held; step 4 then moves the shoulder
again, so the final posture is on the rhythm only as far as step 4 leaves the shoulder where
step 2 put it, and for an arm with narrow ranges the posture the procedure insists on can lie
outside them where a posture on the rhythm exists. This procedure solves one coupled problem
instead, in reduced coordinates ``u``: the arm's joints outside the scapula (the shoulder, i.e.
glenohumeral, and the distal joints) are free, each coupled scapula joint is
``θ_scapula = A · θ_partner`` and a scapula joint without a partner stays where the initial
posture has it::

    q_arm = E u + c,   E = ∂q_arm/∂u  (1 on u's own joints, A at (scapula joint, partner)),

so the hand Jacobian in ``u`` is ``J_u = J_q E`` (the chain rule; ``J_q`` from ``mj_jacSite``)
and the rhythm holds exactly at every iterate. The ranges of both joints of a pair make one
interval of the partner: its own range intersected with the scapula joint's range divided by
``A``, so the limits of the scapula and of the shoulder are a box in ``u``.

The iteration is the hand IK's damped least-squares step with the posture term in the task's
null space and saturation at the bounds (:mod:`bodyimage.posture.dls`; the same constants,
:class:`~bodyimage.posture.config.IKConfig`), in NumPy: it is not the compiled path of the
paper's procedure. The starts follow the hand IK's schedule (:mod:`bodyimage.posture.schedule`)
in ``u``: the initial posture projected onto the rhythm, then keyframe ``home``, the box's
midpoints and fixed interior draws, each with the posture term, then the task alone and a
posture polish; the exact reach test (the coupled scapula joints free) runs before the first
fallback. Frames: targets in the body frame, solved in the world frame; angles in rad, m.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.posture.ik import HandIK
from bodyimage.posture.schedule import IKResult
from bodyimage.posture.target import HandTarget


class CoupledArm:
    """One arm's reduced coordinates of the coupled rhythm (module docstring).

    Args:
        ik: the hand IK (its chain, kinematic skeleton and constants).
        side: the arm.
        pairs: the arm's (scapula joint, partner joint) pairs, joint names.
        ratio: the rhythm ratio ``A`` (dimensionless).

    Attributes:
        reduced: arm-local indices of the joints of ``u`` (the arm's joints outside the scapula).
        held: the scapula joints without a partner (held at the initial posture), names.
        jacobian_map: ``E`` (n, m): ∂q_arm/∂u.
        lo, hi: the box of ``u`` (rad, (m,)), both joints' ranges of each pair within it.
        free_mask: the arm's free-joint mask of the reach test (every joint but ``held``).

    Raises:
        InvalidInputError: no angle of a partner keeps it and its scapula joint within their
            ranges (the message names both).
    """

    def __init__(self, ik: HandIK, side: str, pairs: tuple[tuple[str, str], ...], ratio: float):
        chain = ik.chain(side)
        names = chain.names
        scapula = set(ik.robot.scapula_joints(side))
        coupled = {a for a, _ in pairs}
        self.chain = chain
        self.reduced = np.array([k for k, j in enumerate(names) if j not in scapula], dtype=int)
        self.held = tuple(j for j in names if j in scapula and j not in coupled)
        column = {int(k): i for i, k in enumerate(self.reduced)}
        emap = np.zeros((len(names), len(self.reduced)))
        emap[self.reduced, np.arange(len(self.reduced))] = 1.0
        lo, hi = chain.lo[self.reduced].copy(), chain.hi[self.reduced].copy()
        for scap, partner in pairs:
            s, c = names.index(scap), column[names.index(partner)]
            emap[s, c] = ratio
            if ratio != 0.0:
                a, b = sorted((chain.lo[s] / ratio, chain.hi[s] / ratio))
                lo[c], hi[c] = max(lo[c], a), min(hi[c], b)
            if (ratio == 0.0 and not chain.lo[s] <= 0.0 <= chain.hi[s]) or lo[c] > hi[c]:
                raise InvalidInputError(
                    f"rhythm ratio {ratio:g}: no angle of {partner!r} within its range puts "
                    f"{scap!r} (A × it) within its range; the coupled procedure needs one."
                )
        self.jacobian_map, self.lo, self.hi = emap, lo, hi
        self._held = np.array([j in self.held for j in names])
        self.free_mask = chain.free_mask(self.held)

    def reduce(self, q_arm: np.ndarray) -> np.ndarray:
        """``u`` of an arm posture (n,) in rad: its own joints, clipped to the box."""
        return np.clip(q_arm[self.reduced], self.lo, self.hi)

    def expand(self, u: np.ndarray, held: np.ndarray) -> np.ndarray:
        """The arm posture (n,) in rad of ``u``: ``E u + c``, ``c`` the held joints of ``held``
        (an arm posture whose held scapula joints are kept, rad)."""
        q = self.jacobian_map @ u
        q[self._held] = held[self._held]
        return q


class CoupledRhythm:
    """The coupled rhythm procedure on every arm of ``ik`` (module docstring).

    Args:
        ik: the hand IK; its ``data`` is used for the kinematics (not thread-safe, like it).
        pairs: per arm, its (scapula joint, partner joint) pairs.
        ratio: the rhythm ratio ``A``.
    """

    def __init__(self, ik: HandIK, pairs: dict[str, tuple[tuple[str, str], ...]], ratio: float):
        self.ik = ik
        self.cfg = cfg = ik.config
        self.arms = {side: CoupledArm(ik, side, p, ratio) for side, p in pairs.items()}
        self._starts = {}
        rng_a, rng_b = cfg.fallback_interior
        for side, arm in self.arms.items():
            rng = np.random.default_rng(cfg.fallback_seed)
            lo, hi = arm.lo, arm.hi
            extra = [lo + (hi - lo) * rng.uniform(rng_a, rng_b, lo.size)
                     for _ in range(cfg.fallback_draws)]  # fmt: skip
            self._starts[side] = (arm.reduce(arm.chain.home), 0.5 * (lo + hi), *extra)
        w = cfg.orientation_weight
        self._damp = {3: np.ones(3), 6: np.array([1.0] * 3 + [1.0 / w**2] * 3)}
        self._jac = np.zeros((6, ik.model.nv))

    def solve(self, target: HandTarget, start: np.ndarray) -> IKResult:
        """Solve ``target`` (body frame) on the rhythm, from ``start`` (a full qpos, rad, whose
        held scapula joints and other arms stay).

        Returns:
            The first converged attempt, else the one with the smallest error; ``qpos`` exactly
            on the rhythm and within the joint ranges.
        """
        arm = self.arms[target.side]
        chain = arm.chain
        sl = chain.qslice
        world = self.ik.world_target(target, start)
        self.ik.data.qpos[:] = start  # the joints outside the arm stay at the start
        held = start[sl]
        u_ref = arm.reduce(self.ik.reference[sl])
        seeds = (arm.reduce(held), *self._starts[target.side])
        best, iterations, restarts = None, 0, 0
        for restart, seed in enumerate(seeds):
            if restart == 1 and self._beyond_reach(arm, start, world):
                break
            restarts = restart
            out, used = self._from_seed(arm, world, seed, held, u_ref)
            iterations += used
            if best is None or out[0] or out[4] < best[4]:
                best = out
            if out[0]:
                break
        assert best is not None
        ok, u, ep, er, _ = best
        qpos = start.copy()
        qpos[sl] = arm.expand(u, held)
        has_ori = world[1] is not None
        return IKResult(target.side, qpos, ok, ep, er if has_ori else None, iterations, restarts)

    def _from_seed(self, arm, world, seed, held, u_ref):
        """The schedule from one seed: with the posture term, then the task alone and, where
        that converges, the polish; ((ok, u, ep m, er rad, score m²), iterations)."""
        cfg, iterations, best = self.cfg, 0, None
        for gain in cfg.stage_gains:
            out, used = self._attempt(arm, world, seed, held, u_ref, gain)
            iterations += used
            if out[0] and gain == 0.0 and cfg.posture_gain > 0.0:
                for polish in cfg.polish:
                    refined, used = self._attempt(arm, world, out[1], held, u_ref, polish)
                    iterations += used
                    if refined[0]:
                        out = refined
                        break
            if best is None or out[0] or out[4] < best[4]:
                best = out
            if out[0]:
                break
        return best, iterations

    def _beyond_reach(self, arm: CoupledArm, start: np.ndarray, world) -> bool:
        """The exact reach test with the coupled scapula free (a necessary condition)."""
        cfg = self.cfg
        tolerances = (cfg.position_tolerance, cfg.orientation_tolerance, cfg.reach_slack)
        pos, quat = world
        return arm.chain.out_of_reach(self.ik.data, start, arm.free_mask, pos, quat, tolerances)

    def _attempt(self, arm, world, seed, held, u_ref, gain):
        """One damped least-squares run in ``u`` from ``seed`` (dls.py's stopping rules);
        ((ok, u, ep m, er rad, score m²), iterations)."""
        cfg = self.cfg
        w2, post_tol = cfg.orientation_weight**2, cfg.posture_tolerance
        u = seed.copy()
        best = (False, u.copy(), math.inf, math.inf, math.inf)
        stall, last_peak, it = 0, math.inf, 0
        while it < cfg.max_iterations:
            it += 1
            e, ep2, er2 = self._error(arm, u, held, world)
            score = ep2 + w2 * er2
            task_ok = ep2 <= cfg.position_tolerance**2 and er2 <= cfg.orientation_tolerance**2
            if score < best[4]:
                stall = 0 if score < best[4] * cfg.stall_improvement else stall + 1
                best = (False, u.copy(), math.sqrt(ep2), math.sqrt(er2), score)
            else:
                stall += 1
            if task_ok and (it == cfg.max_iterations or gain == 0.0 or last_peak <= post_tol):
                return (True, u, math.sqrt(ep2), math.sqrt(er2), score), it
            if stall > cfg.stall_limit and not task_ok:
                break
            jac = self._jacobian(arm, e.size)
            lam = cfg.damping * score + cfg.min_damping
            z = gain * (u_ref - u) if gain > 0.0 else np.zeros_like(u)
            du = self._saturated_step(arm, jac, e, u, z, lam)
            peak = float(np.linalg.norm(du))
            if task_ok and peak <= post_tol:
                return (True, u, math.sqrt(ep2), math.sqrt(er2), score), it
            scale = cfg.max_step / peak if peak > cfg.max_step else 1.0
            u = u + scale * du
            last_peak = min(peak, cfg.max_step)
        return best, it

    def _error(self, arm: CoupledArm, u, held, world) -> tuple[np.ndarray, float, float]:
        """Kinematics at ``u``; the task error (position m, then the orientation rotation
        vector in the world frame, rad) and its squared parts."""
        data, chain = self.ik.data, arm.chain
        data.qpos[chain.qslice] = arm.expand(u, held)
        mujoco.mj_kinematics(self.ik.model, data)
        pos, quat = world
        e_p = pos - data.site_xpos[chain.site]
        if quat is None:
            return e_p, float(e_p @ e_p), 0.0
        xmat = data.site_xmat[chain.site]
        current, rvec = np.zeros(4), np.zeros(3)
        mujoco.mju_mat2Quat(current, xmat)
        mujoco.mju_subQuat(rvec, quat, current)
        e_r = xmat.reshape(3, 3) @ rvec
        return np.concatenate((e_p, e_r)), float(e_p @ e_p), float(e_r @ e_r)

    def _jacobian(self, arm: CoupledArm, rows: int) -> np.ndarray:
        """``J_u = J_q E`` (rows, m) at the posture of the last :meth:`_error` (chain rule)."""
        data, jac = self.ik.data, self._jac
        mujoco.mj_comPos(self.ik.model, data)  # mj_jacSite needs the dof axes and centres
        mujoco.mj_jacSite(self.ik.model, data, jac[:3], jac[3:], arm.chain.site)
        return jac[:rows, arm.chain.qslice] @ arm.jacobian_map

    def _saturated_step(self, arm: CoupledArm, jac, e, u, z, lam) -> np.ndarray:
        """The damped step ``du`` (rad) with the coordinates that would leave the box clamped
        at their bound and the step re-solved for the others (dls.py's saturation)."""
        damp = self._damp[e.size]
        free = np.ones(u.size, dtype=bool)
        fix = np.zeros(u.size)
        du = _damped_step(jac, e, z, lam, damp)
        for _ in range(u.size):
            moved = u + du
            leaving = free & ((moved < arm.lo) | (moved > arm.hi))
            if not leaving.any():
                break
            fix[leaving] = np.clip(moved[leaving], arm.lo[leaving], arm.hi[leaving]) - u[leaving]
            free &= ~leaving
            step = _damped_step(jac * free, e - jac @ fix, np.where(free, z, 0.0), lam, damp)
            du = np.where(free, step, fix)
        return np.clip(u + du, arm.lo, arm.hi) - u


def _damped_step(jac, e, z, lam, damp) -> np.ndarray:
    """``dq = z + Jᵀ (J Jᵀ + λ Λ)⁻¹ (e − J z)`` (dls.py's step; ``damp``: Λ's diagonal)."""
    gram = jac @ jac.T
    gram[np.diag_indices_from(gram)] += lam * damp
    return z + jac.T @ np.linalg.solve(gram, e - jac @ z)
