"""Today's single-target damped-least-squares attempt in Python, as it was before it was
compiled: the reference ``bodyimage.posture.dls.attempt`` must equal bit for bit.

A copy of ``attempt`` and ``_saturate`` as of commit 79d95b1, kept unchanged so that the tests
compare the compiled iteration against it.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from bodyimage.posture.chain import MaskPlan
from bodyimage.posture.config import IKConfig
from bodyimage.posture.dls import AttemptOutcome, Workspace, clip_ufunc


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
