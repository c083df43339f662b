"""Vectorised hand IK: the iteration of :mod:`bodyimage.posture.ik` for many targets at once.

MuJoCo evaluates kinematics and Jacobians target by target (one reused ``MjData``); the error,
damped step, posture term and joint-limit saturation are computed for the whole batch with NumPy.
Targets the vectorised attempt does not converge are handed back to the one-target solver and
its fallback starts. Same frames and units as :class:`bodyimage.posture.ik.HandIK`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

if TYPE_CHECKING:
    from bodyimage.posture.ik import HandIK, _ArmBuffers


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


def batch_attempt(
    ik: HandIK,
    arm: _ArmBuffers,
    pos_t: np.ndarray,
    quat_t: np.ndarray | None,
    seeds: np.ndarray,
    ref: np.ndarray,
    mask: np.ndarray,
    gain: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """Run the damped-least-squares iteration from ``seeds`` (B, n) toward world-frame targets.

    Args:
        ik: the solver whose settings (tolerances, damping, steps) apply.
        arm: buffers of the arm (joint slice, limits, site).
        pos_t: target positions (B, 3), world frame (m).
        quat_t: target orientations (B, 4) ``[w, x, y, z]``, world frame, or None.
        seeds: start values of the arm joints (B, n) (rad).
        ref: reference posture of the arm joints (B, n) (rad).
        mask: 1 for free joints, 0 for frozen ones (n,).
        gain: posture gain.

    Returns:
        (ok, q, position error (m), orientation error (rad) or None, iterations), per target.
    """
    model, data = ik.model, ik.data
    b_count, n = seeds.shape
    has_ori = quat_t is not None
    m = 6 if has_ori else 3
    w = ik.orientation_weight
    rowscale = np.ones((m, 1))
    rowscale[3:] = w
    lo, hi = arm.lo, arm.hi
    free = mask > 0
    ref = np.where(free, ref, seeds)
    q = seeds.copy()
    jac_full = np.zeros((b_count, 6, model.nv))
    xpos = np.zeros((b_count, 3))
    xquat = np.zeros((b_count, 4))
    # Row views, made once: the loop over targets then only calls MuJoCo.
    q_rows = list(q)
    xpos_rows, xquat_rows = list(xpos), list(xquat)
    jacp_rows = [j[:3] for j in jac_full]
    jacr_rows = [j[3:] for j in jac_full]
    copy = mujoco.mju_copy
    qpos = data.qpos[arm.qslice]
    site_xpos, site_xmat = data.site_xpos[arm.site], data.site_xmat[arm.site]
    ep2 = np.zeros(b_count)
    er2 = np.zeros(b_count)
    best_score = np.full(b_count, np.inf)
    best_q = q.copy()
    best_ep2 = np.full(b_count, np.inf)
    best_er2 = np.full(b_count, np.inf)
    stall = np.zeros(b_count, dtype=int)
    last_peak = np.full(b_count, np.inf)
    iterations = np.zeros(b_count, dtype=int)
    ok = np.zeros(b_count, dtype=bool)
    active = np.arange(b_count)
    sl, site = arm.qslice, arm.site
    body_quat = arm.body_quat
    eye = np.eye(m)
    tp2, to2 = ik.position_tolerance**2, ik.orientation_tolerance**2

    for it in range(1, ik.max_iterations + 1):
        if active.size == 0:
            break
        for k in active:
            copy(qpos, q_rows[k])
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            copy(xpos_rows[k], site_xpos)
            if has_ori:
                if body_quat is None:
                    mujoco.mju_mat2Quat(xquat_rows[k], site_xmat)
                else:
                    copy(xquat_rows[k], body_quat)
            mujoco.mj_jacSite(model, data, jacp_rows[k], jacr_rows[k], site)
        jac_all = jac_full[:, :m, sl]
        iterations[active] = it
        e = np.empty((active.size, m))
        e[:, :3] = pos_t[active] - xpos[active]
        ep2[active] = np.einsum("ij,ij->i", e[:, :3], e[:, :3])
        if has_ori:
            er = _quat_error(quat_t[active], xquat[active])
            er2[active] = np.einsum("ij,ij->i", er, er)
            e[:, 3:] = w * er
        score = ep2[active] + w * w * er2[active]
        task_ok = (ep2[active] <= tp2) & (er2[active] <= to2)
        improved = score < best_score[active]
        strong = score < best_score[active] * 0.999
        stall[active] = np.where(strong, 0, stall[active] + 1)
        upd = active[improved]
        best_score[upd] = score[improved]
        best_ep2[upd] = ep2[upd]
        best_er2[upd] = er2[upd]
        best_q[upd] = q[upd]
        settled = last_peak[active] <= ik.posture_tolerance
        finished = task_ok & ((it == ik.max_iterations) | (gain == 0.0) | settled)
        fin = active[finished]
        ok[fin] = True
        best_q[fin] = q[fin]
        best_ep2[fin] = ep2[fin]
        best_er2[fin] = er2[fin]
        keep = ~finished & ~((stall[active] > 12) & ~task_ok)
        active, e, score, task_ok = active[keep], e[keep], score[keep], task_ok[keep]
        if active.size == 0:
            break
        # Damped step with the posture term in the task's null space, batched.
        jw_full = jac_all[active] * rowscale
        qa = q[active]
        work = np.broadcast_to(mask, qa.shape).copy()
        dq_fix = np.zeros_like(qa)
        lam = (ik.damping * score + ik.min_damping)[:, None, None]
        for _ in range(n + 1):
            jw = jw_full * work[:, None, :]
            z = gain * (ref[active] - qa) * work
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
        dq = np.minimum(np.maximum(qa + dq, lo), hi) - qa
        peak = np.linalg.norm(dq, axis=1)
        done_now = task_ok & (peak <= ik.posture_tolerance)
        ok[active[done_now]] = True
        best_q[active[done_now]] = qa[done_now]
        best_ep2[active[done_now]] = ep2[active[done_now]]
        best_er2[active[done_now]] = er2[active[done_now]]
        scale = np.minimum(1.0, ik.max_step / np.maximum(peak, 1e-300))
        q[active] = qa + dq * scale[:, None]
        last_peak[active] = np.minimum(peak, ik.max_step)
        active = active[~done_now]

    # Converged targets return where they converged; the others their best posture.
    er = np.sqrt(best_er2) if has_ori else None
    return ok, best_q, np.sqrt(best_ep2), er, iterations
