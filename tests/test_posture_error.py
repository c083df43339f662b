"""Joint errors split into the part that moves the hand and the part in its null space."""

import mujoco
import numpy as np

from bodyimage.experiments.posture_error import ORIENTATION_LENGTH, JointErrorSplit
from bodyimage.robot.model import RobotModel


def test_split_is_orthogonal_and_the_null_part_leaves_the_hand_where_it_is():
    robot = RobotModel()
    split = JointErrorSplit(robot)
    theta = robot.keyframe("initial")
    rng = np.random.default_rng(3)
    arm = robot.qpos_index(robot.arm_joints("left"))
    error = np.radians(rng.normal(0.0, 3.0, len(arm)))
    moving, null = split.split(theta, error, "left")
    np.testing.assert_allclose(moving + null, error, atol=1e-12)
    assert abs(moving @ null) < 1e-10  # orthogonal projections
    assert np.linalg.norm(null) > 0.1 * np.linalg.norm(error)  # 10 joints, 6-D hand: room
    # The null part moves the hand by far less (second order) than the moving part.
    m, d = robot.model, mujoco.MjData(robot.model)
    site = robot.site_id("left_hand_grip")

    def hand(q):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        return d.site_xpos[site].copy(), d.site_xmat[site].reshape(3, 3).copy()

    p0, r0 = hand(theta)
    for part, small in ((null, True), (moving, False)):
        q = theta.copy()
        q[arm] += part
        p, r = hand(q)
        angle = np.arccos(np.clip((np.trace(r0.T @ r) - 1) / 2, -1, 1))
        shift = np.linalg.norm(p - p0) + ORIENTATION_LENGTH * angle
        assert bool(shift < 1e-3) == small, (shift, small)
