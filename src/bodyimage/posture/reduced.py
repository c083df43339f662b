"""Damped least squares in reduced coordinates: an arm whose joints are partly computed from
others (docs/architecture.md, "Posture generation").

An arm's joints are of three kinds here: *free* joints, the coordinates ``u`` the iteration moves;
*held* joints, kept where the start has them; and *coupled* joints, each a function ``y = p(x)`` of
one partner joint ``x`` (a joint equality of the model, :mod:`bodyimage.robot.couplings`, the
rhythm ``θ_scapula = A · θ_partner``, a coupling of slope A, or a joint equality of such a scapula
joint composed with it, :class:`~bodyimage.posture.coupled.RhythmChain`). The arm's posture is
``q = g(u)`` and the hand Jacobian in ``u`` is ``J_u = J_q E(u)`` with ``E = ∂q/∂u`` (1 on ``u``'s
own joints, ``p'(x)`` at (coupled joint, partner): the chain rule), so every coupling holds exactly
at every iterate. Each partner's range is narrowed to the angles that keep its coupled joints
within theirs (one interval each), so the limits are a box in ``u``.

The iteration is the hand IK's damped least-squares step with the posture term in the task's
null space and saturation at the bounds (:mod:`bodyimage.posture.dls`; the same constants,
:class:`~bodyimage.posture.config.IKConfig`) and its attempt schedule, in NumPy: the start, then
keyframe ``home``, the box's midpoints and fixed interior draws, each with the posture term,
then the task alone and a posture polish; the exact reach test (every joint that can move free)
runs before the first fallback. Frames: targets in the world frame; angles in rad, m.
"""

from __future__ import annotations

import math
from typing import Protocol

import mujoco
import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.posture.chain import ArmChain
from bodyimage.posture.config import IKConfig
from bodyimage.posture.schedule import IKResult


class Coupling(Protocol):
    """What a coupling gives (:class:`bodyimage.robot.couplings.JointCoupling` is one)."""

    name: str
    joint: str
    partner: str | None

    def value(self, x): ...  # noqa: D102

    def slope(self, x): ...  # noqa: D102

    def preimage(self, lo: float, hi: float, box: tuple[float, float]) -> tuple[float, float]: ...  # noqa: D102


class ReducedArm:
    """One arm's reduced coordinates (module docstring).

    Args:
        chain: the arm.
        couplings: the coupled joints of the arm (none held), each with a partner that is
            neither coupled nor (unless held) outside ``u``; a coupling without a partner
            holds its joint at a constant.
        held: joints kept at the start's angles (a held coupled joint is not computed).

    Attributes:
        reduced: arm-local indices of the joints of ``u``.
        held: the held joints, names.
        lo, hi: the box of ``u`` (rad, (m,)).
        free_mask: the arm's free-joint mask of the reach test (every joint but ``held``).

    Raises:
        InvalidInputError: no angle of a partner keeps it and a joint coupled to it within
            their ranges (the message names both).
    """

    def __init__(self, chain: ArmChain, couplings: tuple[Coupling, ...], held: tuple[str, ...]):
        names = chain.names
        self.chain, self.held = chain, tuple(held)
        active = [c for c in couplings if c.joint not in self.held]
        dependent = {c.joint for c in active}
        self.reduced = np.array(
            [k for k, j in enumerate(names) if j not in self.held and j not in dependent], int
        )
        column = {int(k): i for i, k in enumerate(self.reduced)}
        lo, hi = chain.lo[self.reduced].copy(), chain.hi[self.reduced].copy()
        self._couplings = []  # (coupling, its joint's index, partner's index or -1, u column or -1)
        for c in active:
            k = names.index(c.joint)
            p = names.index(c.partner) if c.partner is not None else -1
            col = column.get(p, -1)
            if col >= 0:
                lo[col], hi[col] = c.preimage(
                    float(chain.lo[k]), float(chain.hi[k]), (float(lo[col]), float(hi[col]))
                )
            elif c.partner is None and not chain.lo[k] <= float(c.value(0.0)) <= chain.hi[k]:
                raise InvalidInputError(f"{c.name!r} holds {c.joint!r} outside its range.")
            self._couplings.append((c, k, p, col))
        self.lo, self.hi = lo, hi
        self._held = np.array([j in self.held for j in names])
        self.free_mask = chain.free_mask(self.held)

    def reduce(self, q_arm: np.ndarray) -> np.ndarray:
        """``u`` of an arm posture (n,) in rad: its own joints, clipped to the box."""
        return np.clip(q_arm[self.reduced], self.lo, self.hi)

    def expand(self, u: np.ndarray, start: np.ndarray) -> np.ndarray:
        """The arm posture (n,) in rad of ``u``: its joints, the held ones of ``start`` (an arm
        posture, rad), the coupled ones computed from their partners."""
        q = start.copy()
        q[self.reduced] = u
        for c, k, p, _ in self._couplings:
            q[k] = c.value(q[p] if p >= 0 else 0.0)
        return q

    def jacobian_map(self, q_arm: np.ndarray) -> np.ndarray:
        """``E = ∂q/∂u`` (n, m) at the arm posture ``q_arm`` (rad) of some ``u``."""
        emap = np.zeros((len(self.chain.names), self.reduced.size))
        emap[self.reduced, np.arange(self.reduced.size)] = 1.0
        for c, k, p, col in self._couplings:
            if col >= 0:
                emap[k, col] = c.slope(q_arm[p])
        return emap


class ReducedSolver:
    """The damped least-squares schedule in reduced coordinates (module docstring).

    Args:
        model, data: the kinematic skeleton and the ``MjData`` used for it (not thread-safe).
        cfg: the solver's constants.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, cfg: IKConfig):
        self.model, self.data, self.cfg = model, data, cfg
        w = cfg.orientation_weight
        self._damp = {3: np.ones(3), 6: np.array([1.0] * 3 + [1.0 / w**2] * 3)}
        self._jac = np.zeros((6, model.nv))
        self._starts: dict[int, tuple[np.ndarray, ...]] = {}

    def fallbacks(self, arm: ReducedArm) -> tuple[np.ndarray, ...]:
        """The fallback starts in ``u`` (rad): ``home``, the box's midpoints, fixed draws."""
        starts = self._starts.get(id(arm))
        if starts is None:
            cfg, lo, hi = self.cfg, arm.lo, arm.hi
            rng = np.random.default_rng(cfg.fallback_seed)
            a, b = cfg.fallback_interior
            extra = [lo + (hi - lo) * rng.uniform(a, b, lo.size) for _ in range(cfg.fallback_draws)]
            starts = self._starts[id(arm)] = (arm.reduce(arm.chain.home), 0.5 * (lo + hi), *extra)
        return starts

    def solve(self, arm: ReducedArm, world, start: np.ndarray, ref: np.ndarray) -> IKResult:
        """Solve the world-frame ``world`` (position m, quaternion or None) from ``start`` (a
        full qpos, rad, whose held joints and other arms stay), pulled toward ``ref`` (a full
        qpos, rad).

        Returns:
            The first converged attempt, else the one with the smallest error; ``qpos`` exactly
            on every coupling.
        """
        sl = arm.chain.qslice
        self.data.qpos[:] = start  # the joints outside the arm stay at the start
        held = start[sl]
        u_ref = arm.reduce(ref[sl])
        seeds = (arm.reduce(held), *self.fallbacks(arm))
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
        return IKResult(arm.chain.side, qpos, ok, ep, er if has_ori else None, iterations, restarts)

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

    def _beyond_reach(self, arm: ReducedArm, start: np.ndarray, world) -> bool:
        """The exact reach test with every joint but the held ones free (a necessary
        condition)."""
        cfg = self.cfg
        tolerances = (cfg.position_tolerance, cfg.orientation_tolerance, cfg.reach_slack)
        pos, quat = world
        return arm.chain.out_of_reach(self.data, start, arm.free_mask, pos, quat, tolerances)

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
            e, ep2, er2, q_arm = self._error(arm, u, held, world)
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
            jac = self._jacobian(arm, e.size, q_arm)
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

    def _error(self, arm: ReducedArm, u, held, world):
        """Kinematics at ``u``; the task error (position m, then the orientation rotation
        vector in the world frame, rad), its squared parts and the arm posture (rad)."""
        data, chain = self.data, arm.chain
        q_arm = arm.expand(u, held)
        data.qpos[chain.qslice] = q_arm
        mujoco.mj_kinematics(self.model, data)
        pos, quat = world
        e_p = pos - data.site_xpos[chain.site]
        if quat is None:
            return e_p, float(e_p @ e_p), 0.0, q_arm
        xmat = data.site_xmat[chain.site]
        current, rvec = np.zeros(4), np.zeros(3)
        mujoco.mju_mat2Quat(current, xmat)
        mujoco.mju_subQuat(rvec, quat, current)
        e_r = xmat.reshape(3, 3) @ rvec
        return np.concatenate((e_p, e_r)), float(e_p @ e_p), float(e_r @ e_r), q_arm

    def _jacobian(self, arm: ReducedArm, rows: int, q_arm: np.ndarray) -> np.ndarray:
        """``J_u = J_q E(u)`` (rows, m) at the posture of the last :meth:`_error`."""
        data, jac = self.data, self._jac
        mujoco.mj_comPos(self.model, data)  # mj_jacSite needs the dof axes and centres
        mujoco.mj_jacSite(self.model, data, jac[:3], jac[3:], arm.chain.site)
        return jac[:rows, arm.chain.qslice] @ arm.jacobian_map(q_arm)

    def _saturated_step(self, arm: ReducedArm, jac, e, u, z, lam) -> np.ndarray:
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
