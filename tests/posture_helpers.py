"""Shared helpers of the posture tests: FK-generated targets and independent error checks."""

from __future__ import annotations

import mujoco
import numpy as np

from bodyimage.posture.target import HandTarget
from bodyimage.robot.model import RobotModel


def fk_targets(
    robot: RobotModel, n: int, seed: int, orientation: bool = True
) -> tuple[list[HandTarget], np.ndarray]:
    """Targets by FK of random configurations, alternating arms.

    The scapula stays at keyframe ``initial``; every other arm joint is uniform in the middle 80%
    of its range.
    """
    rng = np.random.default_rng(seed)
    base = robot.keyframe("initial")
    targets, qs = [], []
    for i in range(n):
        side = ("left", "right")[i % 2]
        names = robot.arm_joints(side)[3:]
        lim = robot.joint_limits(names)
        width = lim[:, 1] - lim[:, 0]
        q = base.copy()
        q[robot.qpos_index(names)] = rng.uniform(lim[:, 0] + 0.1 * width, lim[:, 1] - 0.1 * width)
        pos, rot = robot.site_pose(q, f"{side}_hand_grip")
        targets.append(HandTarget.from_pose(side, pos, rot if orientation else None))
        qs.append(q)
    return targets, np.array(qs)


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
