"""Geometric muscle model: lengths l_geo(θ) and moment arms R(θ) = −∂l/∂θ, batched.

Computed through MuJoCo on the nominal model: spatial tendons through via-point sites, and
over wrapping spheres and cylinders (with their side sites) where a model has them. Lengths in
m, angles in rad, moment arms in m (m per rad). Convention: a muscle with a
positive moment arm about a joint drives that joint's angle up when it pulls; joint torque is
τ = Rᵀ t for tensions t ≥ 0.
"""

from __future__ import annotations

import mujoco
import numpy as np

from bodyimage.robot.model import MuscleGroup, RobotModel
from bodyimage.robot.tendons import (
    compute_tendons,
    positively_spans,
    tendon_jacobian_scatter,
)

__all__ = ["GeometricMuscleModel", "positively_spans", "tendon_jacobian_scatter"]


class GeometricMuscleModel:
    """Muscle lengths and moment arms of the nominal robot at any batch of postures.

    Args:
        robot: the nominal robot model.
    """

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.model = robot.model
        self.data = mujoco.MjData(self.model)
        m = self.model
        # Straight spatial tendons: the length is the sum of site-to-site segment lengths. The
        # segment table lets lengths come from mj_kinematics' site positions alone (the fast path),
        # checked against mj_tendon in the tests. A model whose tendons wrap over geometry takes
        # every length from MuJoCo's own tendon computation (mj_tendon) instead.
        self.wraps = bool(np.any(m.wrap_type[: m.nwrap] != mujoco.mjtWrap.mjWRAP_SITE))
        seg_a, seg_b, seg_t = [], [], []
        for t in range(m.ntendon if not self.wraps else 0):
            adr, num = m.tendon_adr[t], m.tendon_num[t]
            for k in range(num - 1):
                seg_a.append(m.wrap_objid[adr + k])
                seg_b.append(m.wrap_objid[adr + k + 1])
                seg_t.append(t)
        self._seg_a = np.array(seg_a)
        self._seg_b = np.array(seg_b)
        self._seg_to_tendon = np.zeros((len(seg_t), m.ntendon))
        self._seg_to_tendon[np.arange(len(seg_t)), seg_t] = 1.0
        self._jac_flat, self._jac_src = tendon_jacobian_scatter(m)

    # ------------------------------------------------------------------------------ lengths
    def lengths(self, qpos: np.ndarray, muscles: tuple[str, ...] | None = None) -> np.ndarray:
        """Geometric muscle lengths at each posture.

        Args:
            qpos: joint angles, shape (N, nq) or (nq,), rad, qpos order.
            muscles: names to return (all muscles in tendon order if None).

        Returns:
            Lengths in m, shape (N, n_muscles) (or (n_muscles,) for a single posture).
        """
        single = np.ndim(qpos) == 1
        q = self.robot.check_qpos(qpos)
        m, d = self.model, self.data
        if self.wraps:
            out = self._tendon_lengths(q)
            if muscles is not None:
                out = out[:, self.robot.muscle_index(muscles)]
            return out[0] if single else out
        out = np.zeros((len(q), m.ntendon))
        chunk = 2048  # keeps the site buffer in cache
        sites = np.empty((chunk, m.nsite, 3))
        qpos, site_xpos, kinematics = d.qpos, d.site_xpos, mujoco.mj_kinematics
        for start in range(0, len(q), chunk):
            block = q[start : start + chunk]
            for i in range(len(block)):  # the hot loop: ~6 µs per posture
                qpos[:] = block[i]
                kinematics(m, d)
                sites[i] = site_xpos
            s = sites[: len(block)]
            seg = np.linalg.norm(s[:, self._seg_a] - s[:, self._seg_b], axis=2)
            out[start : start + len(block)] = seg @ self._seg_to_tendon
        if muscles is not None:
            out = out[:, self.robot.muscle_index(muscles)]
        return out[0] if single else out

    def _tendon_lengths(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo's tendon lengths (wrapping included) at postures ``q`` (N, nq), (N, ntendon) m."""
        m, d = self.model, self.data
        out = np.empty((len(q), m.ntendon))
        for i in range(len(q)):
            compute_tendons(m, d, q[i])
            out[i] = d.ten_length
        return out

    # ------------------------------------------------------------------------------ moment arms
    def lengths_and_moment_arms(
        self,
        qpos: np.ndarray,
        muscles: tuple[str, ...] | None = None,
        joints: tuple[str, ...] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Lengths and moment arms R = −∂l/∂θ from MuJoCo's tendon Jacobian.

        Args:
            qpos: joint angles, shape (N, nq) or (nq,), rad.
            muscles: muscle names (rows), all if None.
            joints: joint names (columns), all if None.

        Returns:
            (lengths (N, n_muscles) in m, moment arms (N, n_muscles, n_joints) in m).
        """
        single = np.ndim(qpos) == 1
        q = self.robot.check_qpos(qpos)
        m, d = self.model, self.data
        lengths = np.empty((len(q), m.ntendon))
        jac = np.zeros((len(q), m.ntendon * m.nv))
        for i in range(len(q)):
            compute_tendons(m, d, q[i])
            lengths[i] = d.ten_length
            jac[i, self._jac_flat] = d.ten_J[self._jac_src]
        arms = -jac.reshape(len(q), m.ntendon, m.nv)
        if muscles is not None:
            idx = self.robot.muscle_index(muscles)
            lengths, arms = lengths[:, idx], arms[:, idx]
        if joints is not None:
            arms = arms[:, :, self.robot.qpos_index(joints)]
        if single:
            return lengths[0], arms[0]
        return lengths, arms

    def moment_arms(
        self,
        qpos: np.ndarray,
        muscles: tuple[str, ...] | None = None,
        joints: tuple[str, ...] | None = None,
    ) -> np.ndarray:
        """Moment arms R = −∂l/∂θ in m, shape (N, n_muscles, n_joints); see above."""
        return self.lengths_and_moment_arms(qpos, muscles, joints)[1]

    def group_moment_arms(self, qpos: np.ndarray, group: MuscleGroup) -> np.ndarray:
        """Moment arms of one group's muscles about the group's joints, (N, n_muscles, n_joints)."""
        return self.moment_arms(qpos, group.muscles, group.joints)
