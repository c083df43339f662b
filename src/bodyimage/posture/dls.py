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
small-matrix routines and a Cholesky factorisation (the hot path: compiled with Numba, calling
MuJoCo's C functions directly, :mod:`bodyimage.posture.native`), and
:func:`attempt_batch` for many targets at once, the linear algebra in NumPy across the batch
(row-weighted Jacobian, LU solve). Rounding differs between the two, so the same target can stop
one iteration apart (a step of at most ``posture_tolerance``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numba
import numpy as np

try:  # the clip ufunc itself, without np.clip's Python wrapper (a hot path)
    from numpy._core.umath import clip as clip_ufunc  # noqa: F401  (numpy >= 2; the schedule)
except ImportError:  # numpy 1.26
    from numpy.core.umath import clip as clip_ufunc  # noqa: F401  (the schedule's seeds)

from bodyimage.posture import native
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

    The iteration is compiled (:func:`_attempt_kernel`, Numba) and calls MuJoCo's C functions
    directly (:mod:`bodyimage.posture.native`): the same operations, in the same order, as the
    Python loop it replaced (``tests/posture_dls_reference.py``), bit for bit, without a
    Python call per operation.
    """
    chain, data = ws.chain, ws.data
    sl = chain.qslice
    out_q = np.empty(len(chain))
    body_quat = ws.body_quat if ws.body_quat is not None else ws.quat
    ok, it, ep2, er2 = _attempt_kernel(
        ws.model._address, data._address, data.qpos, sl.start, sl.stop,
        np.asarray(seed, dtype=float), np.asarray(ref, dtype=float), plan.free,
        ws.xpos, ws.xmat, body_quat, ws.body_quat is not None, ws.pos_t, ws.quat_t, ws.has_ori,
        ws.e, ws.jac, ws.rows, ws.z, ws.dq, ws.qn, ws.clipped, ws.ref_full, ws.ref_w, ws.dq_fix,
        ws.e_eff, ws.mm, ws.damp_flat, ws.y, ws.tmp, ws.quat, ws.rvec, plan.frozen_array,
        plan.lo_free, plan.hi_free, chain.site, cfg.orientation_weight**2,
        cfg.position_tolerance**2, cfg.orientation_tolerance**2, cfg.posture_tolerance,
        cfg.max_step, cfg.max_iterations, cfg.damping, cfg.min_damping, cfg.stall_limit,
        cfg.stall_improvement, float(gain), out_q,
    )  # fmt: skip
    has_ori = ws.has_ori
    return AttemptOutcome(bool(ok), out_q, int(it), math.sqrt(ep2), _sqrt(er2, has_ori))


def _sqrt(value: float, has: bool) -> float | None:
    return math.sqrt(value) if has else None


@numba.njit(cache=True, nogil=True)
def _attempt_kernel(
    m_ptr, d_ptr, q, a0, a1, seed, ref, free, xpos, xmat, body_quat, use_body_quat, pos_t,
    quat_t, has_ori, e, jac, m, z, dq, qn, clipped, ref_full, ref_w, dq_fix, e_eff, mm,
    damp_flat, y, tmp, quat, rvec, frozen_runs, lo_free, hi_free, site, w2, tp2, to2, post_tol,
    max_step, max_it, lam_e, lam_min, stall_limit, progress, gain, out_q,
):  # fmt: skip
    """The iteration of :func:`attempt` on the workspace's arrays (module docstring's step).

    ``q`` is ``data.qpos`` (writing it moves the model; only the free joints ever change),
    ``jac`` the (6, nv) Jacobian buffer of which the first ``m`` rows are the task's. Writes the
    result (the converged posture, else the best one met) into ``out_q`` and returns
    ``(ok, iterations, position error², orientation error²)`` of it.
    """
    nv = q.shape[0]
    use_z = gain > 0.0
    jm = jac[:m]
    jacp, jacr = jac[:3], jac[3:]
    e_r = e[3:]
    _start(q, a0, a1, seed, ref, free, ref_full)
    best_q = q.copy()
    best_score = best_ep2 = best_er2 = np.inf
    ep2 = er2 = 0.0
    last_peak = np.inf  # size of the previous step (rad)
    stall = it = 0
    ok = False
    while it < max_it:
        it += 1
        _task_error(
            m_ptr, d_ptr, e.ctypes.data, e_r.ctypes.data, pos_t.ctypes.data, xpos.ctypes.data,
            xmat.ctypes.data, quat_t.ctypes.data, body_quat.ctypes.data, quat.ctypes.data,
            rvec.ctypes.data, has_ori, use_body_quat,
        )  # fmt: skip
        if has_ori:
            rx, ry, rz = e[3], e[4], e[5]
            er2 = rx * rx + ry * ry + rz * rz
        ex, ey, ez = e[0], e[1], e[2]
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
        native.mj_comPos(m_ptr, d_ptr)  # mj_jacSite needs the dof axes and subtree centres
        native.mj_jacSite(m_ptr, d_ptr, jacp.ctypes.data, jacr.ctypes.data, site)
        for r in range(frozen_runs.shape[0]):  # frozen joints: no Jacobian column
            for col in range(frozen_runs[r, 0], frozen_runs[r, 1]):
                for row in range(m):
                    jm[row, col] = 0.0
        lam = lam_e * score + lam_min
        _solve_step(
            dq.ctypes.data, jm.ctypes.data, e.ctypes.data, ref_full.ctypes.data, q.ctypes.data,
            m, nv, lam, gain, mm.ctypes.data, damp_flat.ctypes.data, z.ctypes.data,
            tmp.ctypes.data, y.ctypes.data,
        )  # fmt: skip
        # Joint limits: q + dq equals its clip to the ranges exactly when it stays inside.
        native.mju_add(qn.ctypes.data, q.ctypes.data, dq.ctypes.data, nv)
        if not _clip_is_identity(qn, lo_free, hi_free, clipped):
            _saturate(
                q, a0, a1, jm, m, e, z, dq, qn, clipped, ref_full, ref_w, dq_fix, e_eff, mm,
                damp_flat, y, tmp, lo_free, hi_free, gain, lam,
            )  # fmt: skip
        peak = native.mju_norm(dq.ctypes.data, nv)
        if task_ok and peak <= post_tol:
            ok = True
            break
        last_peak = _move(q.ctypes.data, dq.ctypes.data, nv, peak, max_step)
    if ok:
        out_q[:] = q[a0:a1]
        return True, it, ep2, er2
    out_q[:] = best_q[a0:a1]
    return False, it, best_ep2, best_er2


@numba.njit(cache=True, nogil=True)
def _start(q, a0, a1, seed, ref, free, ref_full) -> None:
    """Put the arm's joints ``q[a0:a1]`` at ``seed`` and set the reference ``ref_full`` (nv,):
    the arm's free joints are pulled toward ``ref`` (rad); every other joint has its own value
    as reference, so that its posture term z = gain (ref - q) is exactly zero."""
    for k in range(a1 - a0):
        q[a0 + k] = seed[k]
    ref_full[:] = q
    for k in range(a1 - a0):
        if free[k]:
            ref_full[a0 + k] = ref[k]


# The steps of the iteration below take the addresses of the buffers (``a.ctypes.data``), not
# the arrays: an array argument is reference-counted at every call, which made the iteration
# several per cent slower.
@numba.njit(cache=True, nogil=True)
def _task_error(
    m_ptr, d_ptr, e, e_r, pos_t, xpos, xmat, quat_t, body_quat, quat, rvec, has_ori,
    use_body_quat,
):  # fmt: skip
    """Forward kinematics, then the task error ``e`` (m,): the position error (m), then with
    ``has_ori`` the orientation error ``e_r`` = ``e[3:]`` (rad, the rotation vector in the site
    frame, rotated to the world). The site's orientation is ``body_quat`` if ``use_body_quat``,
    else computed from its matrix ``xmat`` into ``quat``; ``rvec`` is a work buffer (3,)."""
    native.mj_kinematics(m_ptr, d_ptr)
    native.mju_sub(e, pos_t, xpos, 3)
    if has_ori:
        if not use_body_quat:
            native.mju_mat2Quat(quat, xmat)
        native.mju_subQuat(rvec, quat_t, body_quat if use_body_quat else quat)
        native.mju_mulMatVec(e_r, xmat, rvec, 3, 3)


@numba.njit(cache=True, nogil=True)
def _solve_step(dq, jm, e, ref, q, m, nv, lam, gain, mm, damp_flat, z, tmp, y) -> None:
    """The damped step ``dq`` (nv,) in rad for the task error ``e`` (m,) and Jacobian ``jm``
    (m, nv) with damping ``lam`` (module docstring), with the posture term ``z`` = gain
    (``ref`` − ``q``) when ``gain`` > 0. Leaves the Cholesky factor of ``jm jmᵀ + lam Λ`` in
    ``mm`` (``damp_flat``: Λ); ``tmp`` (m,) and ``y`` (m,) are work buffers."""
    native.mju_mulMatMatT(mm, jm, jm, m, nv, m)
    native.mju_addToScl(mm, damp_flat, lam, m * m)
    native.mju_cholFactor(mm, m, 0.0)
    if gain > 0.0:
        native.mju_sub(z, ref, q, nv)
        if gain != 1.0:
            native.mju_scl(z, z, gain, nv)
        native.mju_mulMatVec(tmp, jm, z, m, nv)
        native.mju_sub(tmp, e, tmp, m)
        native.mju_cholSolve(y, mm, tmp, m)
        native.mju_mulMatTVec(dq, jm, y, m, nv)
        native.mju_addTo(dq, z, nv)
    else:
        native.mju_cholSolve(y, mm, e, m)
        native.mju_mulMatTVec(dq, jm, y, m, nv)


@numba.njit(cache=True, nogil=True)
def _move(q, dq, nv, peak, max_step) -> float:
    """Add the step ``dq`` (nv,) of norm ``peak`` to ``q`` (rad), shortened to ``max_step``
    if longer; returns the length of the move."""
    if peak > max_step:
        native.mju_addToScl(q, dq, max_step / peak, nv)
        return max_step
    native.mju_addTo(q, dq, nv)
    return peak


@numba.njit(cache=True, nogil=True)
def _clip_is_identity(x, lo, hi, out) -> bool:
    """``out`` = NumPy's ``clip(x, lo, hi)``; whether it equals ``x`` bit for bit."""
    same = True
    for i in range(x.shape[0]):
        v = x[i]
        if not np.isnan(v):  # NumPy's clip: max with lo, then min with hi; NaN stays
            v = v if v > lo[i] else lo[i]
            if not np.isnan(v):
                v = v if v < hi[i] else hi[i]
        out[i] = v
        if v != x[i] or np.signbit(v) != np.signbit(x[i]) or np.isnan(v):
            same = False
    return same


@numba.njit(cache=True, nogil=True)
def _saturate(
    q, a0, a1, jm, m, e, z, dq, qn, clipped, ref_full, ref_w, dq_fix, e_eff, mm, damp_flat, y,
    tmp, lo_free, hi_free, gain, lam,
):  # fmt: skip
    """Re-solve the step ``dq`` with the joints that would leave their range clamped.

    On entry ``jm`` holds the Jacobian of the step (frozen columns zero), ``qn`` holds
    ``q + dq`` and ``clipped`` its clip to the free joints' ranges. A clamped joint moves exactly
    to its bound; the others take the damped step with the posture term toward ``ref_full`` for
    the task error that remains. Clamping is repeated until no free joint leaves its range.
    Overwrites ``jm``.
    """
    nv = q.shape[0]
    jfull = jm.copy()
    ref_w[:] = ref_full
    dq_fix[:] = 0.0
    clamped = np.zeros(nv, dtype=np.bool_)
    for _ in range(a1 - a0):
        leaving = False
        for i in range(a0, a1):
            if qn[i] != clipped[i] and not clamped[i]:
                leaving = True
                dq_fix[i] = clipped[i] - q[i]
                clamped[i] = True
                for row in range(m):
                    jm[row, i] = 0.0
                ref_w[i] = q[i]  # no posture term on a clamped joint
        if not leaving:
            break
        native.mju_mulMatVec(e_eff.ctypes.data, jfull.ctypes.data, dq_fix.ctypes.data, m, nv)
        native.mju_sub(e_eff.ctypes.data, e.ctypes.data, e_eff.ctypes.data, m)
        _solve_step(
            dq.ctypes.data, jm.ctypes.data, e_eff.ctypes.data, ref_w.ctypes.data, q.ctypes.data,
            m, nv, lam, gain, mm.ctypes.data, damp_flat.ctypes.data, z.ctypes.data,
            tmp.ctypes.data, y.ctypes.data,
        )  # fmt: skip
        native.mju_addTo(dq.ctypes.data, dq_fix.ctypes.data, nv)
        native.mju_add(qn.ctypes.data, q.ctypes.data, dq.ctypes.data, nv)
        _clip_is_identity(qn, lo_free, hi_free, clipped)
    native.mju_sub(dq.ctypes.data, clipped.ctypes.data, q.ctypes.data, nv)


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
