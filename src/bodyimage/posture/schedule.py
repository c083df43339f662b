"""The attempt schedule of the hand IK: which starts a solve tries, in which order, and with
which posture gains; and the one-target solve that runs it.

From each start the solver first runs with the posture term; if that fails, with the task alone,
and, where that converges, a posture polish from there (the full gain, then a quarter of it). The
starts are the given posture (clipped to the ranges), then fixed fallbacks: keyframe ``home``,
the range midpoints and fixed interior points, so the result is deterministic. Before the first
fallback the exact reach test runs (:meth:`ArmChain.out_of_reach`): a target that no posture
reaches gets no restart. The vectorised solve (:mod:`bodyimage.posture.batch`) runs the same
schedule across a batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bodyimage.posture.chain import ArmChain, MaskPlan
from bodyimage.posture.config import IKConfig
from bodyimage.posture.dls import AttemptOutcome, Workspace, attempt, clip_ufunc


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


class AttemptSchedule:
    """The starts and posture gains of an arm's solve (see the module docstring).

    Args:
        chain: the arm.
        cfg: the solver's constants (gains, fallback draws).

    Attributes:
        fallbacks: the fallback starts of the arm's joints (rad), in order.
        stages: posture gains of the runs from one start.
        polish: posture gains of the polish after a task-only run converged.
        count: number of starts: the given one and the fallbacks.
        reach_check: index of the start before which the reach test runs.
    """

    reach_check = 1

    def __init__(self, chain: ArmChain, cfg: IKConfig):
        lo, hi, n = chain.lo, chain.hi, len(chain)
        rng = np.random.default_rng(cfg.fallback_seed)
        a, b = cfg.fallback_interior
        extra = [lo + (hi - lo) * rng.uniform(a, b, n) for _ in range(cfg.fallback_draws)]
        self.fallbacks = (np.clip(chain.home, lo, hi), 0.5 * (lo + hi), *extra)
        self.count = 1 + len(self.fallbacks)
        self.lo, self.hi = lo, hi
        self.gain = cfg.posture_gain
        self.stages = cfg.stage_gains
        self.polish = cfg.polish

    def seed(self, restart: int, q_start: np.ndarray, plan: MaskPlan) -> np.ndarray:
        """The arm's joints (..., n) to start from at ``restart`` (0: ``q_start`` clipped to the
        ranges; k: fallback k − 1); the mask's frozen joints keep ``q_start``."""
        if restart > 0:
            return np.where(plan.free, self.fallbacks[restart - 1], q_start)
        seed = clip_ufunc(q_start, self.lo, self.hi)
        if not plan.all_free:
            np.copyto(seed, q_start, where=plan.frozen)
        return seed

    def needs_polish(self, gain: float) -> bool:
        """Whether a converged run with ``gain`` is followed by the posture polish."""
        return gain == 0.0 and self.gain > 0.0


def solve_one(
    ws: Workspace,
    cfg: IKConfig,
    schedule: AttemptSchedule,
    start: np.ndarray,
    ref: np.ndarray,
    mask: np.ndarray,
) -> IKResult:
    """Solve for the world-frame target set in ``ws`` with the whole schedule.

    Args:
        ws: the arm's workspace, its target set (:meth:`Workspace.set_target`).
        cfg: the solver's constants.
        schedule: the arm's attempt schedule.
        start: full start posture (nq,) in rad; joints outside the arm and frozen joints keep it.
        ref: full reference posture (nq,) in rad.
        mask: the arm's free-joint mask (n,).

    Returns:
        The first converged attempt, else the attempt with the smallest error.
    """
    chain = ws.chain
    sl = chain.qslice
    ws.data.qpos[:] = start
    plan = chain.mask_plan(mask)
    ref_arm, q_start = ref[sl], start[sl]
    best: tuple[float, AttemptOutcome] | None = None
    iterations = restarts = 0
    for restart in range(schedule.count):
        if restart == schedule.reach_check and out_of_reach(ws, cfg, start, mask):
            break
        seed = schedule.seed(restart, q_start, plan)
        restarts = restart
        for gain in schedule.stages:
            out = attempt(ws, cfg, seed, ref_arm, plan, gain)
            iterations += out.iterations
            if out.ok and schedule.needs_polish(gain):
                out, polish_iterations = _polish(ws, cfg, schedule, out, ref_arm, plan)
                iterations += polish_iterations
            score = cfg.score(out.position_error, out.orientation_error)
            if out.ok or best is None or score < best[0]:
                best = (score, out)
            if out.ok:
                break
        if best is not None and best[1].ok:
            break
    assert best is not None
    qpos = start.copy()
    qpos[sl] = best[1].q
    return IKResult(
        side=chain.side,
        qpos=qpos,
        converged=best[1].ok,
        position_error=best[1].position_error,
        orientation_error=best[1].orientation_error,
        iterations=iterations,
        restarts=restarts,
    )


def _polish(
    ws: Workspace,
    cfg: IKConfig,
    schedule: AttemptSchedule,
    converged: AttemptOutcome,
    ref: np.ndarray,
    plan: MaskPlan,
) -> tuple[AttemptOutcome, int]:
    """The posture polish from a converged posture; (the result, iterations used).

    The first polish gain that converges gives the result; if none does, ``converged`` stays.
    """
    iterations = 0
    for gain in schedule.polish:
        out = attempt(ws, cfg, converged.q, ref, plan, gain)
        iterations += out.iterations
        if out.ok:
            return out, iterations
    return converged, iterations


def out_of_reach(ws: Workspace, cfg: IKConfig, start: np.ndarray, mask: np.ndarray) -> bool:
    """The exact reach test (:meth:`ArmChain.out_of_reach`) for the target set in ``ws``."""
    quat = ws.quat_t if ws.has_ori else None
    tolerances = (cfg.position_tolerance, cfg.orientation_tolerance, cfg.reach_slack)
    return ws.chain.out_of_reach(ws.data, start, mask, ws.pos_t, quat, tolerances)
