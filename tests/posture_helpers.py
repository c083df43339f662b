"""Shared helper of the posture tests: an independent FK check of hand errors."""

from __future__ import annotations

import mujoco
import numpy as np

from bodyimage.posture.target import HandTarget
from bodyimage.robot.model import RobotModel


def hand_errors(robot: RobotModel, qpos: np.ndarray, target: HandTarget) -> tuple[float, float]:
    """Position (m) and orientation (rad) error of ``qpos`` against ``target``, from FK."""
    pos, rot = robot.site_pose(qpos, f"{target.side}_hand_grip")
    ep = float(np.linalg.norm(pos - target.position))
    if target.quaternion is None:
        return ep, 0.0
    rt = np.zeros(9)
    mujoco.mju_quat2Mat(rt, target.quaternion)
    rel = rt.reshape(3, 3).T @ rot
    return ep, float(np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0)))
