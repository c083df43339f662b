"""The estimator's IK choices: the paper's rhythm IK and the two ablations of the sweep."""

import mujoco
import numpy as np
import pytest

from bodyimage.exceptions import UnknownNameError
from bodyimage.experiments.learning import LearningConfig
from bodyimage.robot.model import RobotModel
from bodyimage.vision.estimator import (
    ESTIMATION_SOLVERS,
    HandPose,
    JointAngleEstimator,
    MarkerLayout,
)


@pytest.fixture(scope="module")
def setup():
    robot = RobotModel()
    estimators = {
        s: JointAngleEstimator(robot, MarkerLayout.nominal(robot), 320, 240, solver=s)
        for s in ESTIMATION_SOLVERS
    }
    return robot, estimators


def _seen_hand(robot: RobotModel, q: np.ndarray, side: str) -> HandPose:
    """The hand pose (body frame) of posture ``q``, as vision would hand it to the IK."""
    m, d = robot.model, mujoco.MjData(robot.model)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    sid = robot.site_id(f"{side}_hand_grip")
    pos, rot = robot.in_body_frame(d, d.site_xpos[sid], d.site_xmat[sid].reshape(3, 3))
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, pos
    return HandPose(side, pose, pose, None)


def test_every_solver_reaches_the_seen_hand_pose_and_uses_the_scapula_its_own_way(setup):
    robot, estimators = setup
    q = robot.keyframe("initial").copy()
    i = robot.qpos_index(["left_shoulder_pitch", "left_elbow_pitch"])
    q[i] += np.radians([-12.0, 8.0])
    seen = _seen_hand(robot, q, "left")
    scap = robot.qpos_index(["left_scapula_roll", "left_scapula_pitch", "left_scapula_yaw"])
    solved = {}
    for name, est in estimators.items():
        hand = est.solve(seen)
        assert hand.joints is not None and hand.ik_position_error < 1e-4, (name, hand.reason)
        solved[name] = robot.as_qpos(hand.joints, robot.keyframe("initial"))
    initial = robot.keyframe("initial")
    np.testing.assert_allclose(solved["scapula-fixed"][scap], initial[scap], atol=1e-9)
    assert np.abs(solved["rhythm"][scap] - initial[scap]).max() > np.radians(0.5)
    assert not np.allclose(solved["plain"], solved["rhythm"], atol=1e-3)


def test_unknown_solver_is_refused():
    robot = RobotModel()
    with pytest.raises(UnknownNameError, match="estimation IK"):
        JointAngleEstimator(robot, MarkerLayout.nominal(robot), 320, 240, solver="ikpy")
    with pytest.raises(UnknownNameError, match="rhythm"):  # suggests the near name
        LearningConfig(estimator_ik="rythm")
