"""Vectorised hand IK: the attempt schedule of :mod:`bodyimage.posture.schedule` for many targets
of one arm at once.

Each stage of the schedule runs :func:`bodyimage.posture.dls.attempt_batch` on the targets still
open. Once fewer than ``IKConfig.batch_minimum`` targets are left after the first start, NumPy's
per-call cost outweighs the batch and the rest are solved one by one with the whole schedule
(:func:`bodyimage.posture.schedule.solve_one`). Same frames and units as
:class:`bodyimage.posture.ik.HandIK`; targets here are already in the world frame.
"""

from __future__ import annotations

import numpy as np

from bodyimage.posture.config import IKConfig
from bodyimage.posture.dls import BatchOutcome, Workspace, attempt_batch
from bodyimage.posture.schedule import AttemptSchedule, IKResult, out_of_reach, solve_one


def solve_group(
    ws: Workspace,
    cfg: IKConfig,
    schedule: AttemptSchedule,
    targets: tuple[np.ndarray, np.ndarray | None],
    starts: np.ndarray,
    ref: np.ndarray,
    mask: np.ndarray,
) -> list[IKResult]:
    """Solve targets of one arm and one kind (all with or all without orientation), in order.

    Args:
        ws: the arm's workspace (its target is overwritten).
        cfg: the solver's constants.
        schedule: the arm's attempt schedule.
        targets: world-frame positions (B, 3) in m and orientations (B, 4) ``[w, x, y, z]``, or
            None for position-only targets.
        starts: full start postures (B, nq) in rad.
        ref: full reference posture (nq,) in rad.
        mask: the arm's free-joint mask (n,).
    """
    group = _Group(ws, cfg, schedule, targets, starts, ref, mask)
    for restart in range(schedule.count):
        if restart == schedule.reach_check:
            group.close_out_of_reach()
        todo = group.open()
        if todo.size == 0:
            break
        if restart > 0 and todo.size < cfg.batch_minimum:
            group.hand_off(todo, restart)
            break
        group.restarts[todo] = restart
        seeds = schedule.seed(restart, group.q_start, group.plan)
        for gain in schedule.stages:
            todo = group.open()
            if todo.size == 0 or (gain != cfg.posture_gain and todo.size < cfg.batch_minimum):
                break
            group.stage(todo, seeds[todo], gain)
    return group.results()


class _Group:
    """Per-target state of :func:`solve_group`: best postures and errors, counts, flags."""

    def __init__(
        self,
        ws: Workspace,
        cfg: IKConfig,
        schedule: AttemptSchedule,
        targets: tuple[np.ndarray, np.ndarray | None],
        starts: np.ndarray,
        ref: np.ndarray,
        mask: np.ndarray,
    ):
        sl = ws.chain.qslice
        self.ws, self.cfg, self.schedule = ws, cfg, schedule
        self.pos_w, self.quat_w = targets
        self.starts, self.ref, self.mask = starts, ref, mask
        self.q_start = starts[:, sl]
        self.plan = ws.chain.mask_plan(mask)
        self.ref_arm = np.broadcast_to(ref[sl], self.q_start.shape)
        n = len(starts)
        self.best_q = self.q_start.copy()
        self.best_score = np.full(n, np.inf)
        self.best_ep = np.full(n, np.inf)
        self.best_er = np.full(n, np.inf) if self.quat_w is not None else None
        self.done = np.zeros(n, dtype=bool)
        self.closed = np.zeros(n, dtype=bool)  # out of reach: no fallback start can converge
        self.iterations = np.zeros(n, dtype=int)
        self.restarts = np.zeros(n, dtype=int)

    def open(self) -> np.ndarray:
        """Indices of the targets neither converged nor out of reach."""
        return np.flatnonzero(~(self.done | self.closed))

    def _target(self, k: int) -> tuple[np.ndarray, np.ndarray | None]:
        return self.pos_w[k], None if self.quat_w is None else self.quat_w[k]

    def _batch(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        return self.pos_w[idx], None if self.quat_w is None else self.quat_w[idx]

    def close_out_of_reach(self) -> None:
        """The reach test for every target not converged yet."""
        for k in np.flatnonzero(~self.done):
            self.ws.set_target(*self._target(k))
            self.closed[k] = out_of_reach(self.ws, self.cfg, self.starts[k], self.mask)

    def hand_off(self, todo: np.ndarray, restart: int) -> None:
        """Solve ``todo`` one by one with the whole schedule (from the given start again)."""
        sl = self.ws.chain.qslice
        for k in todo:
            self.ws.set_target(*self._target(k))
            res = solve_one(self.ws, self.cfg, self.schedule, self.starts[k], self.ref, self.mask)
            self.best_q[k] = res.qpos[sl]
            self.best_ep[k] = res.position_error
            if self.best_er is not None:
                self.best_er[k] = res.orientation_error
            self.done[k] = res.converged
            self.iterations[k] += res.iterations
            self.restarts[k] = restart + res.restarts

    def _run(self, idx: np.ndarray, seeds: np.ndarray, gain: float) -> BatchOutcome:
        out = attempt_batch(
            self.ws, self.cfg, self._batch(idx), self.starts[idx], seeds, self.ref_arm[idx],
            self.mask, gain,
        )  # fmt: skip
        self.iterations[idx] += out.iterations
        return out

    def stage(self, todo: np.ndarray, seeds: np.ndarray, gain: float) -> None:
        """One run of the schedule for ``todo`` from ``seeds``, the polish, the best kept."""
        out = self._run(todo, seeds, gain)
        q, ep, er = out.q, out.position_error, out.orientation_error
        if self.schedule.needs_polish(gain) and out.ok.any():
            self._polish(todo, np.flatnonzero(out.ok), q, ep, er)
        score = self.cfg.score(ep, er)
        better = out.ok | (score < self.best_score[todo])
        upd = todo[better]
        self.best_q[upd], self.best_ep[upd] = q[better], ep[better]
        self.best_score[upd] = score[better]
        if self.best_er is not None:
            self.best_er[upd] = er[better]
        self.done[todo[out.ok]] = True

    def _polish(
        self,
        todo: np.ndarray,
        sel: np.ndarray,
        q: np.ndarray,
        ep: np.ndarray,
        er: np.ndarray | None,
    ) -> None:
        """The posture polish of the converged ``todo[sel]``, in place on ``q``, ``ep``, ``er``:
        each polish gain for those the previous one did not converge; failures keep the
        posture they converged to."""
        for gain in self.schedule.polish:
            sub = todo[sel]
            out = self._run(sub, q[sel], gain)
            ok = out.ok
            q[sel[ok]], ep[sel[ok]] = out.q[ok], out.position_error[ok]
            if er is not None:
                er[sel[ok]] = out.orientation_error[ok]
            if ok.all():
                break
            sel = sel[~ok]

    def results(self) -> list[IKResult]:
        """One result per target, in order (full qpos: the start outside the arm)."""
        sl, side = self.ws.chain.qslice, self.ws.chain.side
        out = []
        for k, start in enumerate(self.starts):
            qpos = start.copy()
            qpos[sl] = self.best_q[k]
            out.append(
                IKResult(
                    side=side,
                    qpos=qpos,
                    converged=bool(self.done[k]),
                    position_error=float(self.best_ep[k]),
                    orientation_error=None if self.best_er is None else float(self.best_er[k]),
                    iterations=int(self.iterations[k]),
                    restarts=int(self.restarts[k]),
                )
            )
        return out
