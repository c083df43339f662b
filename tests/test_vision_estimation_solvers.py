"""The estimator's IK choices: the paper's rhythm IK, the two ablations of the sweep and the
anchored teacher."""

import mujoco
import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError, UnknownNameError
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
        hand = est.solve(seen, anchor=robot.keyframe("initial"))
        assert hand.joints is not None and hand.ik_position_error < 1e-4, (name, hand.reason)
        solved[name] = robot.as_qpos(hand.joints, robot.keyframe("initial"))
    initial = robot.keyframe("initial")
    np.testing.assert_allclose(solved["scapula-fixed"][scap], initial[scap], atol=1e-9)
    assert np.abs(solved["rhythm"][scap] - initial[scap]).max() > np.radians(0.5)
    assert not np.allclose(solved["plain"], solved["rhythm"], atol=1e-3)
    # The coupled rhythm: the scapula exactly A × the final shoulder angle, pitch held.
    coupled = solved["coupled-rhythm"]
    shoulder = robot.qpos_index(["left_shoulder_roll", "left_shoulder_yaw"])
    np.testing.assert_allclose(coupled[scap[[0, 2]]], coupled[shoulder] / 2.7, atol=1e-12)
    assert coupled[scap[1]] == initial[scap[1]]


def test_the_coupled_teacher_needs_the_coupled_posture_ik(setup):
    robot, estimators = setup
    paper = estimators["rhythm"].posture
    with pytest.raises(InvalidInputError, match="coupled-rhythm estimation IK needs the coupled"):
        JointAngleEstimator(
            robot, MarkerLayout.nominal(robot), 320, 240, posture=paper, solver="coupled-rhythm"
        )
    assert estimators["coupled-rhythm"].posture.procedure == "coupled"


def test_the_anchored_teacher_moves_the_belief_only_as_far_as_the_seen_hand_needs(setup):
    """Of the postures that put the hand where vision sees it, the anchored IK returns one near
    the anchor (the robot's belief): a belief wrong only in the arm's null space comes back
    nearly unchanged, and nearer than what the rhythm IK makes of the same hand pose."""
    robot, estimators = setup
    truth = robot.keyframe("initial").copy()
    arm = robot.qpos_index(robot.arm_joints("left"))
    shoulder = robot.qpos_index(["left_shoulder_pitch", "left_shoulder_roll", "left_elbow_pitch"])
    truth[shoulder] += np.radians([-15.0, 6.0, 10.0])
    seen = _seen_hand(robot, truth, "left")
    # A belief off the truth by a scapula error the hand hides (the arm moved along its null
    # space: the hand pose kept, the scapula 3 deg off), and by 1 deg that shows at the hand.
    from bodyimage.posture.target import HandTarget

    scap = robot.qpos_index(["left_scapula_roll", "left_scapula_pitch", "left_scapula_yaw"])
    shifted = truth.copy()
    shifted[scap] += np.radians([3.0, -3.0, 2.0])
    pose = seen.pose
    target = HandTarget.from_pose("left", pose[:3, 3], pose[:3, :3])
    frozen = [robot.joint_names[i] for i in scap]
    hidden = estimators["anchored"].posture.ik.solve(target, shifted, frozen=frozen)
    assert hidden.converged
    belief = hidden.qpos.copy()
    belief[shoulder[0]] += np.radians(1.0)
    hand = estimators["anchored"].solve(seen, anchor=belief)
    assert hand.joints is not None and hand.ik_position_error < 1e-4, hand.reason
    anchored = robot.as_qpos(hand.joints, belief)
    rhythm = robot.as_qpos(estimators["rhythm"].solve(seen).joints, belief)
    to_belief = np.degrees(np.abs(anchored[arm] - belief[arm]).max())
    assert to_belief < 1.5  # the 1 deg the hand shows, spread over the arm, not the 3 deg hidden
    assert np.degrees(np.abs(rhythm[arm] - belief[arm]).max()) > 2 * to_belief
    # anchored-arm: the same hand pose from the muscle-driven joints, the servos where believed.
    held = estimators["anchored-arm"].solve(seen, anchor=belief)
    assert held.joints is not None and held.ik_position_error < 1e-4, held.reason
    servo = robot.qpos_index(robot.servo_joints("left"))
    np.testing.assert_allclose(robot.as_qpos(held.joints, belief)[servo], belief[servo], atol=1e-12)
    for name in ("anchored", "anchored-arm"):
        with pytest.raises(InvalidInputError, match="anchor"):
            estimators[name].solve(seen)


def test_unknown_solver_is_refused():
    robot = RobotModel()
    with pytest.raises(UnknownNameError, match="estimation IK"):
        JointAngleEstimator(robot, MarkerLayout.nominal(robot), 320, 240, solver="ikpy")
    with pytest.raises(UnknownNameError, match="rhythm"):  # suggests the near name
        LearningConfig(estimator_ik="rythm")
