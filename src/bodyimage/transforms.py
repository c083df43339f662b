"""Rigid transforms: 4×4 homogeneous poses and rotation helpers (frames named ``to ← from``)."""

from __future__ import annotations

import mujoco
import numpy as np


def transform(rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    """4×4 transform from a rotation matrix and a translation (m)."""
    t = np.eye(4)
    t[:3, :3] = rotation
    t[:3, 3] = position
    return t


def invert(t: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4×4 transform."""
    out = np.eye(4)
    out[:3, :3] = t[:3, :3].T
    out[:3, 3] = -t[:3, :3].T @ t[:3, 3]
    return out


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` (rad) about the unit vector ``axis`` (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) of the rotation taking orientation ``a`` to ``b``."""
    return float(np.arccos(np.clip((np.trace(a.T @ b) - 1.0) / 2.0, -1.0, 1.0)))


def quaternion(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` of a rotation matrix (MuJoCo's convention)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rotation, dtype=float).ravel())
    return q


def intrinsics_from_fovy(fovy: float, width: int, height: int) -> np.ndarray:
    """Pinhole camera matrix (px) of a MuJoCo camera with vertical field of view ``fovy`` (rad).

    Square pixels; the optical axis meets the image centre, which in OpenCV's convention (pixel
    centres at integer coordinates) is ((width − 1)/2, (height − 1)/2).
    """
    f = 0.5 * height / np.tan(0.5 * fovy)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
