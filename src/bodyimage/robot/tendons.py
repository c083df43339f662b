"""Two facts about a model's muscles that need only MuJoCo: the dense tendon Jacobian and whether
a set of moment arms positively spans its joints. The robot description is checked with them
(:mod:`bodyimage.robot.model`); the geometric muscle model builds on them
(:mod:`bodyimage.robot.muscles`)."""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.optimize import linprog


def tendon_jacobian_scatter(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays that scatter MuJoCo's sparse tendon Jacobian into a dense one.

    ``dense.ravel()[flat] = data.ten_J[src]`` fills a (ntendon, nv) matrix of ∂l/∂q.
    """
    m = model
    rows = np.repeat(np.arange(m.ntendon), m.ten_J_rownnz)
    cols = np.concatenate(
        [m.ten_J_colind[a : a + n] for a, n in zip(m.ten_J_rowadr, m.ten_J_rownnz, strict=True)]
    )
    src = np.concatenate(
        [np.arange(a, a + n) for a, n in zip(m.ten_J_rowadr, m.ten_J_rownnz, strict=True)]
    )
    return rows * m.nv + cols, src


def compute_tendons(model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray) -> None:
    """MuJoCo's tendon lengths and Jacobian at ``qpos`` (rad) into ``data.ten_length`` and
    ``data.ten_J`` (wrapping over spheres and cylinders included): the position stages they
    need, and no more."""
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_tendon(model, data)


def moment_arms_at(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """Moment arms R = −∂l/∂q of every tendon at one posture, (ntendon, nv) in m."""
    data = mujoco.MjData(model)
    compute_tendons(model, data, qpos)
    flat, src = tendon_jacobian_scatter(model)
    jac = np.zeros(model.ntendon * model.nv)
    jac[flat] = data.ten_J[src]
    return -jac.reshape(model.ntendon, model.nv)


def positively_spans(arms: np.ndarray, rank_tol: float = 1e-9) -> bool:
    """Whether non-negative tensions reach every joint-torque direction.

    The columns rᵢ (torque per unit tension of muscle i) positively span Rⁿ iff they span Rⁿ and
    some strictly positive combination of them is zero (then any torque is reachable by adding
    enough of that null combination to a signed solution). Solved as an LP: find t ≥ 1, Σ tᵢ rᵢ = 0.

    Args:
        arms: moment arms of one group at one posture, shape (n_muscles, n_joints).
    """
    a = np.asarray(arms, dtype=float).T  # (n_joints, n_muscles): torque = a @ t
    n_joints, n_muscles = a.shape
    if np.linalg.matrix_rank(a, tol=rank_tol) < n_joints:
        return False
    res = linprog(
        c=np.ones(n_muscles),
        A_eq=a,
        b_eq=np.zeros(n_joints),
        bounds=[(1.0, None)] * n_muscles,
        method="highs",
    )
    return bool(res.status == 0)
