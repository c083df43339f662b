"""The damped-least-squares iteration of the hand IK: one attempt from one start.

Each iteration linearises the hand-pose error with ``mj_jacSite`` and takes a damped
(Levenberg–Marquardt) step that reaches the target to first order while moving the free joints as
close as possible to a reference posture, i.e. the posture term acts in the null space of the
hand task:

    dq = z + Jᵀ (J Jᵀ + λ Λ)⁻¹ (e − J z),   z = gain (q_ref − q),   λ = λ_e ‖e‖²_w + λ_min,

with ``e = (e_p, e_r)`` the position (m) and orientation (rad, rotation vector) error in the
world frame, ``‖e‖²_w = ‖e_p‖² + w² ‖e_r‖²`` and ``Λ = diag(1, 1, 1, 1/w², 1/w², 1/w²)``:
weighting the orientation rows by ``w`` with damping ``λ I`` is the same step as no row weights
with damping ``λ Λ`` (the weights cancel in ``Jᵀ (J Jᵀ + Λ)⁻¹``).

Joint limits are enforced inside the step by saturation: a joint whose step would leave its range
is clamped to the bound and the step is re-solved for the others (redone every iteration, so a
joint leaves its bound as soon as the task pulls it inward). Frozen joints have no Jacobian
column and no posture term, so they keep their start value exactly. An attempt ends when the hand
is within the position and orientation tolerances and the posture term has settled (the norm of
the last joint step is at most ``posture_tolerance``), when it stalls, or at the iteration
budget; every constant is in :class:`bodyimage.posture.config.IKConfig`.

The step has two implementations of the same formula, each bit-for-bit what the solver has
always computed: :func:`attempt` for one target, in place on preallocated buffers with MuJoCo's
small-matrix routines and a Cholesky factorisation (the hot path), and
:func:`attempt_batch` for many targets at once, the linear algebra in NumPy across the batch
(row-weighted Jacobian, LU solve). Rounding differs between the two, so the same target can stop
one iteration apart (a step of at most ``posture_tolerance``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

try:  # the clip ufunc itself, without np.clip's Python wrapper (a hot path)
    from numpy._core.umath import clip as clip_ufunc  # numpy >= 2
except ImportError:  # numpy 1.26
    from numpy.core.umath import clip as clip_ufunc

from bodyimage.posture.chain import ArmChain, MaskPlan
from bodyimage.posture.config import IKConfig


class AttemptOutcome(NamedTuple):
    """Result of one attempt.

    Attributes:
        ok: whether the task tolerances were met and the posture term settled.
        q: the arm's joints (n,) in rad: where it converged, else the best posture met.
        iterations: iterations used.
        position_error: of ``q`` (m).
        orientation_error: of ``q`` (rad), or None for a position-only target.
    """

    ok: bool
    q: np.ndarray
    iterations: int
    position_error: float
    orientation_error: float | None


class Workspace:
    """Preallocated arrays of one arm's solve on one ``MjData`` (no allocation in the loop).

    Holds the world-frame target (:meth:`set_target`) and views of the ``data`` arrays the
    iteration reads (the arm's qpos, the site's pose). Not thread-safe, like its ``data``.

    Args:
        chain: the arm.
        data: the solver's ``MjData`` of ``chain.model``.
        orientation_weight: ``w`` of :class:`IKConfig` (m/rad).
    """

    def __init__(self, chain: ArmChain, data: mujoco.MjData, orientation_weight: float):
        self.chain = chain
        self.model = chain.model
        self.data = data
        self.weight = orientation_weight
        site = chain.site
        self.q = data.qpos[chain.qslice]
        self.xpos = data.site_xpos[site]
        self.xmat = data.site_xmat[site]
        self.xmat33 = self.xmat.reshape(3, 3)
        # The site's orientation is its body's when the site is not rotated on the body.
        self.body_quat = None if chain.site_rotated else data.xquat[chain.site_body]
        nv = chain.nv
        self.jac = np.zeros((6, nv))
        self.jacp, self.jacr = self.jac[:3], self.jac[3:]
        self.quat, self.rvec = np.zeros(4), np.zeros(3)
        self.z, self.dq, self.qn, self.clipped = (np.zeros(nv) for _ in range(4))
        self.ref_full, self.ref_w, self.dq_fix = (np.zeros(nv) for _ in range(3))
        self.pos_t = np.zeros(3)
        self.quat_t = np.array([1.0, 0.0, 0.0, 0.0])
        self.has_ori = False
        self.rows = 0
        self._rows(3)

    def set_target(self, position: np.ndarray, quaternion: np.ndarray | None) -> None:
        """The world-frame target: position (m), orientation ``[w, x, y, z]`` or None."""
        mujoco.mju_copy3(self.pos_t, position)
        self.has_ori = quaternion is not None
        if quaternion is not None:
            mujoco.mju_copy4(self.quat_t, quaternion)
        self._rows(6 if self.has_ori else 3)

    def target_buffers(self, orientation: bool) -> tuple[np.ndarray, np.ndarray]:
        """The target's position (3,) and orientation (4,) arrays, to write a world-frame
        target into in place (saves the copies of :meth:`set_target` on the one-target hot
        path). ``orientation`` False: a position-only target."""
        self.has_ori = orientation
        self._rows(6 if orientation else 3)
        return self.pos_t, self.quat_t

    def _rows(self, m: int) -> None:
        """Use the buffers of 3 (position) or 6 (pose) task rows."""
        if m == self.rows:
            return
        self.rows = m
        self.e = np.zeros(m)
        self.e_p, self.e_r = self.e[:3], self.e[3:]
        self.tmp, self.e_eff, self.y = np.zeros(m), np.zeros(m), np.zeros(m)
        self.mm = np.zeros((m, m))
        self.mm_flat = self.mm.reshape(-1)
        # Damping of the unweighted rows: 1 for position, 1/w² for orientation (module doc).
        self.damp_flat = np.diag([1.0] * 3 + [1.0 / self.weight**2] * (m - 3)).reshape(-1)
        self.jac_rows = self.jac[:m]  # contiguous: the first m rows


# --------------------------------------------------------------------------- one target
def attempt(
    ws: Workspace, cfg: IKConfig, seed: np.ndarray, ref: np.ndarray, plan: MaskPlan, gain: float
) -> AttemptOutcome:
    """One damped-least-squares run from ``seed`` toward the target set in ``ws``.

    Args:
        ws: the arm's workspace; ``ws.data.qpos`` holds the start for the joints outside the
            arm (they do not move).
        cfg: the solver's constants.
        seed: start of the arm's joints (n,) in rad; frozen joints keep their seed value.
        ref: reference posture of the arm's joints (n,) in rad.
        plan: the free-joint mask's arrays.
        gain: posture gain (0: the task alone).

    The iteration works on the full joint vector (``data.qpos``, one dof per joint) so that every
    array MuJoCo and NumPy touch is contiguous. Why one long function: this loop is the solver's
    hot path; the error and the step are written inline on locals hoisted once per attempt,
    because calling them as functions that read the workspace's attributes made every solve
    measurably slower (``benchmarks/bench_posture.py``). Only the rare joint-limit saturation
    (:func:`_saturate`) is a call.
    """
    model, data, chain = ws.model, ws.data, ws.chain
    kinematics, com_pos, jac_site = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_jacSite
    # NumPy ufuncs with a positional output and MuJoCo's own small-matrix products (np.dot goes
    # through a Python dispatcher): the cheapest calls for small arrays.
    sub, add, norm = np.subtract, np.add, mujoco.mju_norm
    mat_vec, mat_t_vec = mujoco.mju_mulMatVec, mujoco.mju_mulMatTVec
    w2 = cfg.orientation_weight**2
    tp2, to2 = cfg.position_tolerance**2, cfg.orientation_tolerance**2
    post_tol, max_step, max_it = cfg.posture_tolerance, cfg.max_step, cfg.max_iterations
    lam_e, lam_min = cfg.damping, cfg.min_damping
    stall_limit, progress = cfg.stall_limit, cfg.stall_improvement
    e, e_p, e_r, jm, z, dq, qn, clipped = (
        ws.e, ws.e_p, ws.e_r, ws.jac_rows, ws.z, ws.dq, ws.qn, ws.clipped
    )  # fmt: skip
    mm, mm_flat, damp_flat, y, tmp = ws.mm, ws.mm_flat, ws.damp_flat, ws.y, ws.tmp
    xpos, xmat, rot, quat, quat_t, rvec = ws.xpos, ws.xmat, ws.xmat33, ws.quat, ws.quat_t, ws.rvec
    pos_t, ref_full, has_ori, body_quat = ws.pos_t, ws.ref_full, ws.has_ori, ws.body_quat
    cur_quat = quat if body_quat is None else body_quat
    frozen_runs, lo_free, hi_free = plan.frozen_runs, plan.lo_free, plan.hi_free
    sid, jacp, jacr = chain.site, ws.jacp, ws.jacr
    use_z = gain > 0.0

    q = data.qpos  # writing q moves the model; only the free joints ever change
    ws.q[:] = seed
    # Reference: the arm's free joints are pulled toward ``ref``; every other joint has its own
    # value as reference, so that its posture term z = gain (ref - q) is exactly zero.
    np.copyto(ref_full, q)
    np.copyto(ref_full[chain.qslice], ref, where=plan.free)
    best_q = q.copy()
    best_score = best_ep2 = best_er2 = math.inf
    ep2 = er2 = 0.0
    last_peak = math.inf  # size of the previous step (rad)
    stall = it = 0
    ok = False
    while it < max_it:
        it += 1
        # The task error: position, then orientation (site frame, rotated to the world).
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
            stall = 0 if score < best_score * progress else stall + 1
            best_score, best_ep2, best_er2 = score, ep2, er2
            best_q[:] = q
        else:
            stall += 1
        if task_ok and (it == max_it or not use_z or last_peak <= post_tol):
            ok = True
            break
        if stall > stall_limit and not task_ok:
            break
        # The damped step (module docstring).
        com_pos(model, data)  # mj_jacSite needs the dof axes and subtree centres
        jac_site(model, data, jacp, jacr, sid)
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
        clip_ufunc(qn, lo_free, hi_free, out=clipped)
        if qn.tobytes() != clipped.tobytes():
            _saturate(ws, q, plan, gain, lam)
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
    sl = chain.qslice
    if ok:
        return AttemptOutcome(True, q[sl].copy(), it, math.sqrt(ep2), _sqrt(er2, has_ori))
    return AttemptOutcome(False, best_q[sl], it, math.sqrt(best_ep2), _sqrt(best_er2, has_ori))


def _sqrt(value: float, has: bool) -> float | None:
    return math.sqrt(value) if has else None


def _saturate(ws: Workspace, q: np.ndarray, plan: MaskPlan, gain: float, lam: float) -> None:
    """Re-solve the step ``ws.dq`` with the joints that would leave their range clamped.

    On entry ``ws.jac_rows`` holds the Jacobian of the step (frozen columns zero), ``ws.qn``
    holds ``q + dq`` and ``ws.clipped`` its clip to the free joints' ranges. A clamped joint
    moves exactly to its bound; the others take the damped step with the posture term toward
    ``ws.ref_full`` for the task error that remains. Clamping is repeated until no free joint
    leaves its range. Overwrites ``ws.jac_rows``.
    """
    sub, add_to = mujoco.mju_sub, mujoco.mju_addTo
    dq, qn, clipped = ws.dq, ws.qn, ws.clipped
    jm, z, mm, y, tmp, e = ws.jac_rows, ws.z, ws.mm, ws.y, ws.tmp, ws.e
    jfull = jm.copy()
    ref_w, dq_fix, e_eff = ws.ref_w, ws.dq_fix, ws.e_eff
    np.copyto(ref_w, ws.ref_full)
    dq_fix.fill(0.0)
    sl = ws.chain.qslice
    first = sl.start
    clamped: set[int] = set()
    for _ in range(len(ws.chain)):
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
            dq_fix[i] = c - q_l[i - first]
            clamped.add(i)
            jm[:, i] = 0.0
            ref_w[i] = q_l[i - first]  # no posture term on a clamped joint
        mujoco.mju_mulMatVec(e_eff, jfull, dq_fix)
        sub(e_eff, e, e_eff)
        mujoco.mju_mulMatMatT(mm, jm, jm)
        mujoco.mju_addToScl(ws.mm_flat, ws.damp_flat, lam)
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
        clip_ufunc(qn, plan.lo_free, plan.hi_free, out=clipped)
    sub(dq, clipped, q)


# --------------------------------------------------------------------------- many targets
class BatchOutcome(NamedTuple):
    """Result of one attempt for B targets (arrays over the batch).

    Attributes:
        ok: (B,) whether each converged.
        q: (B, n) the arm's joints (rad): where it converged, else the best posture met.
        position_error: (B,) m.
        orientation_error: (B,) rad, or None for position-only targets.
        iterations: (B,) iterations used.
    """

    ok: np.ndarray
    q: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray | None
    iterations: np.ndarray


def attempt_batch(
    ws: Workspace,
    cfg: IKConfig,
    targets: tuple[np.ndarray, np.ndarray | None],
    starts: np.ndarray,
    seeds: np.ndarray,
    ref: np.ndarray,
    mask: np.ndarray,
    gain: float,
) -> BatchOutcome:
    """:func:`attempt` for B targets of one arm, the step computed across the batch in NumPy.

    MuJoCo evaluates kinematics and Jacobians target by target on ``ws.data``; the error,
    damped step, posture term and joint-limit saturation are computed for the whole batch.

    Args:
        ws: the arm's workspace (its ``data`` is used; its target is not).
        cfg: the solver's constants.
        targets: world-frame positions (B, 3) in m and orientations (B, 4) ``[w, x, y, z]`` or
            None (position-only targets).
        starts: full start postures (B, nq) in rad: the joints outside the arm.
        seeds: start values of the arm's joints (B, n) in rad.
        ref: reference posture of the arm's joints (B, n) in rad.
        mask: 1 for free joints, 0 for frozen ones (n,).
        gain: posture gain.
    """
    run = _BatchRun(ws, cfg, targets, starts, seeds, np.where(mask > 0, ref, seeds), mask)
    active = np.arange(len(seeds))
    for it in range(1, cfg.max_iterations + 1):
        if active.size == 0:
            break
        run.evaluate(active)
        run.iterations[active] = it
        keep = run.record(active, it, gain)
        active = active[keep]
        if active.size == 0:
            break
        run.move(active, gain)
        active = run.active
    er = np.sqrt(run.best_er2) if run.has_ori else None
    return BatchOutcome(run.ok, run.best_q, np.sqrt(run.best_ep2), er, run.iterations)


class _BatchRun:
    """The state of :func:`attempt_batch`: postures, errors, best postures, per target."""

    def __init__(
        self,
        ws: Workspace,
        cfg: IKConfig,
        targets: tuple[np.ndarray, np.ndarray | None],
        starts: np.ndarray,
        seeds: np.ndarray,
        ref: np.ndarray,
        mask: np.ndarray,
    ):
        chain = ws.chain
        b_count, n = seeds.shape
        self.ws, self.cfg, self.mask, self.ref = ws, cfg, mask, ref
        self.pos_t, self.quat_t = targets
        self.has_ori = self.quat_t is not None
        self.m = 6 if self.has_ori else 3
        self.rowscale = np.ones((self.m, 1))
        self.rowscale[3:] = cfg.orientation_weight
        self.eye = np.eye(self.m)
        self.q_full = np.array(starts, dtype=float)
        self.q = self.q_full[:, chain.qslice]
        self.q[:] = seeds
        self.jac_full = np.zeros((b_count, 6, chain.nv))
        self.xpos = np.zeros((b_count, 3))
        self.xquat = np.zeros((b_count, 4))
        # Row views, made once: the loop over targets then only calls MuJoCo.
        self.rows = list(
            zip(
                self.q_full,
                self.xpos,
                self.xquat,
                self.jac_full[:, :3],
                self.jac_full[:, 3:],
                strict=True,
            )
        )
        self.ep2, self.er2 = np.zeros(b_count), np.zeros(b_count)
        self.best_score = np.full(b_count, np.inf)
        self.best_q = seeds.copy()
        self.best_ep2, self.best_er2 = np.full(b_count, np.inf), np.full(b_count, np.inf)
        self.stall = np.zeros(b_count, dtype=int)
        self.last_peak = np.full(b_count, np.inf)
        self.iterations = np.zeros(b_count, dtype=int)
        self.ok = np.zeros(b_count, dtype=bool)
        self.n = n

    def evaluate(self, active: np.ndarray) -> None:
        """Site poses and Jacobians of the active targets (MuJoCo, one by one), then errors."""
        ws = self.ws
        model, data, site = ws.model, ws.data, ws.chain.site
        copy = mujoco.mju_copy
        site_xpos, site_xmat, body_quat = ws.xpos, ws.xmat, ws.body_quat
        rows, has_ori, qpos = self.rows, self.has_ori, data.qpos
        for k in active.tolist():
            q, xpos, xquat, jacp, jacr = rows[k]
            copy(qpos, q)
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            copy(xpos, site_xpos)
            if has_ori:
                if body_quat is None:
                    mujoco.mju_mat2Quat(xquat, site_xmat)
                else:
                    copy(xquat, body_quat)
            mujoco.mj_jacSite(model, data, jacp, jacr, site)
        xpos, xquat = self.xpos, self.xquat
        e = np.empty((active.size, self.m))
        e[:, :3] = self.pos_t[active] - xpos[active]
        self.ep2[active] = np.einsum("ij,ij->i", e[:, :3], e[:, :3])
        if self.has_ori:
            er = _quat_error(self.quat_t[active], xquat[active])
            self.er2[active] = np.einsum("ij,ij->i", er, er)
            e[:, 3:] = self.cfg.orientation_weight * er
        self.e = e

    def record(self, active: np.ndarray, it: int, gain: float) -> np.ndarray:
        """Best postures and stalls; marks the converged. Returns which active targets go on."""
        cfg = self.cfg
        w = cfg.orientation_weight
        ep2, er2 = self.ep2[active], self.er2[active]
        score = ep2 + w * w * er2
        task_ok = (ep2 <= cfg.position_tolerance**2) & (er2 <= cfg.orientation_tolerance**2)
        improved = score < self.best_score[active]
        strong = score < self.best_score[active] * cfg.stall_improvement
        self.stall[active] = np.where(strong, 0, self.stall[active] + 1)
        self._keep_best(active[improved], score[improved])
        settled = self.last_peak[active] <= cfg.posture_tolerance
        finished = task_ok & ((it == cfg.max_iterations) | (gain == 0.0) | settled)
        self._finish(active[finished])
        keep = ~finished & ~((self.stall[active] > cfg.stall_limit) & ~task_ok)
        self.e, self.score, self.task_ok = self.e[keep], score[keep], task_ok[keep]
        return keep

    def _keep_best(self, idx: np.ndarray, score: np.ndarray) -> None:
        self.best_score[idx] = score
        self.best_ep2[idx] = self.ep2[idx]
        self.best_er2[idx] = self.er2[idx]
        self.best_q[idx] = self.q[idx]

    def _finish(self, idx: np.ndarray, q: np.ndarray | None = None) -> None:
        self.ok[idx] = True
        self.best_q[idx] = self.q[idx] if q is None else q
        self.best_ep2[idx] = self.ep2[idx]
        self.best_er2[idx] = self.er2[idx]

    def move(self, active: np.ndarray, gain: float) -> None:
        """The damped step of the active targets; ends those whose posture term settled."""
        cfg = self.cfg
        jw_full = self.jac_full[:, : self.m, self.ws.chain.qslice][active] * self.rowscale
        qa = self.q[active]
        lam = (cfg.damping * self.score + cfg.min_damping)[:, None, None]
        dq = self._step(jw_full, qa, self.ref[active], gain, lam)
        peak = np.linalg.norm(dq, axis=1)
        done_now = self.task_ok & (peak <= cfg.posture_tolerance)
        self._finish(active[done_now], qa[done_now])
        scale = np.minimum(1.0, cfg.max_step / np.maximum(peak, 1e-300))
        self.q[active] = qa + dq * scale[:, None]
        self.last_peak[active] = np.minimum(peak, cfg.max_step)
        self.active = active[~done_now]

    def _step(
        self, jw_full: np.ndarray, qa: np.ndarray, ref: np.ndarray, gain: float, lam: np.ndarray
    ) -> np.ndarray:
        """Damped steps (B, n) with the posture term in the task's null space and saturation."""
        lo, hi, e, eye = self.ws.chain.lo, self.ws.chain.hi, self.e, self.eye
        work = np.broadcast_to(self.mask, qa.shape).copy()
        dq_fix = np.zeros_like(qa)
        for _ in range(self.n + 1):
            jw = jw_full * work[:, None, :]
            z = gain * (ref - qa) * work
            mm = jw @ jw.transpose(0, 2, 1) + lam * eye
            rhs = e - np.einsum("bij,bj->bi", jw_full, dq_fix) - np.einsum("bij,bj->bi", jw, z)
            y = np.linalg.solve(mm, rhs[..., None])[..., 0]
            dq = z + np.einsum("bij,bi->bj", jw, y) + dq_fix
            qn = qa + dq
            out = ((qn > hi) | (qn < lo)) & (work > 0)
            if not out.any():
                break
            clipped = np.minimum(np.maximum(qn, lo), hi)
            dq_fix = np.where(out, clipped - qa, dq_fix)
            work[out] = 0.0
        return np.minimum(np.maximum(qa + dq, lo), hi) - qa


def _quat_error(quat_t: np.ndarray, quat_c: np.ndarray) -> np.ndarray:
    """World-frame rotation vectors (B, 3) taking orientations ``quat_c`` to ``quat_t`` (B, 4)."""
    w1, v1 = quat_t[:, :1], quat_t[:, 1:]
    w2, v2 = quat_c[:, :1], -quat_c[:, 1:]  # conjugate of the current orientation
    w = w1 * w2 - np.sum(v1 * v2, axis=1, keepdims=True)
    v = w1 * v2 + w2 * v1 + np.cross(v1, v2)
    sign = np.where(w < 0.0, -1.0, 1.0)
    w, v = w * sign, v * sign
    s = np.linalg.norm(v, axis=1, keepdims=True)
    angle = 2.0 * np.arctan2(s, w)
    factor = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 2.0 / np.maximum(w, 1e-300))
    return v * factor
