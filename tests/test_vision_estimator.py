"""Joint-angle estimation from the simulated head camera, against the simulator's truth."""

import numpy as np
import pytest

from bodyimage.experiments.vision_accuracy import hand_pose_errors, wheel_angle_errors
from bodyimage.robot.model import RobotModel
from bodyimage.sim.oracle import Oracle
from bodyimage.sim.plant import Plant
from bodyimage.vision.estimator import JointAngleEstimator, MarkerLayout

W, H = 960, 720


@pytest.fixture(scope="module")
def scene():
    robot = RobotModel()
    plant = Plant(0, wheel="removed")
    plant.initial_posture()
    estimator = JointAngleEstimator(robot, MarkerLayout.nominal(robot), W, H)
    image = plant.camera_image(W, H)
    yield robot, plant, estimator, image
    plant.close()


def test_object_relative_hand_pose_is_accurate_and_camera_relative_is_not():
    errors = hand_pose_errors(seed=1, postures=6, width=W, height=H)
    assert len(errors["obj_mm"]) >= 10
    # The hand markers are mounted with ~1 mm per axis of error (~1.7 mm in 3D) that no
    # estimator can see, plus ~1-2 mm of detection and pose error at this range: 3.5 mm.
    assert np.median(errors["obj_mm"]) <= 3.5
    assert np.median(errors["obj_deg"]) <= 1.5
    # The camera moves with the body and is mounted with an error: ≥ 3x worse.
    assert np.median(errors["cam_mm"]) >= 3 * np.median(errors["obj_mm"])


def test_estimate_gives_every_arm_joint(scene):
    robot, plant, estimator, image = scene
    est = estimator.estimate(image)
    truth = Oracle(plant).joint_angles()
    for side in ("left", "right"):
        hand = est.hands[side]
        assert hand.reason is None
        assert set(hand.joints) == set(robot.arm_joints(side))
        err = [hand.joints[j] - truth[j] for j in robot.arm_joints(side)[3:7]]
        assert np.degrees(np.abs(err)).max() < 10.0  # same hand pose, redundancy aside


def test_occluded_hand_marker_gives_a_reason(scene):
    robot, plant, estimator, image = scene
    est = estimator.estimate(image)
    corners = est.detections.observations[1].corners
    covered = image.copy()
    x0, y0 = corners.min(axis=0).astype(int)
    x1, y1 = corners.max(axis=0).astype(int)
    covered[y0 : (y0 + y1) // 2 + 2, x0 - 3 : x1 + 3] = (200, 190, 180)  # the other hand
    est = estimator.estimate(covered)
    assert est.hands["left"].joints is None and est.hands["left"].reason
    assert est.hands["right"].joints is not None


def test_missing_object_marker_gives_a_reason_for_both_hands(scene):
    robot, plant, estimator, image = scene
    est = estimator.estimate(image)
    corners = est.detections.observations[0].corners
    covered = image.copy()
    x0, y0 = corners.min(axis=0).astype(int) - 4
    x1, y1 = corners.max(axis=0).astype(int) + 4
    covered[y0:y1, x0:x1] = 60
    est = estimator.estimate(covered)
    for side in ("left", "right"):
        assert est.hands[side].joints is None
        assert "marker 0 not seen" in est.hands[side].reason


def test_noisy_image_gives_no_wrong_estimate(scene):
    robot, plant, estimator, image = scene
    truth = Oracle(plant)
    rng = np.random.default_rng(3)
    noisy = np.clip(image + rng.normal(0, 70, image.shape), 0, 255).astype(np.uint8)
    est = estimator.estimate(noisy)
    for side in ("left", "right"):
        hand = est.hands[side]
        if hand.joints is None:
            assert hand.reason
        else:  # an estimate that passes the checks must be right
            pos, _ = truth.hand_pose(side)
            assert np.linalg.norm(hand.hand_in_body[:3, 3] - pos) < 0.01


def test_an_unreachable_hand_pose_is_refused(scene):
    robot, plant, estimator, image = scene
    wrong = MarkerLayout.nominal(robot)
    shifted = wrong.object_in_body.copy()
    shifted[0, 3] += 0.5  # the object believed 0.5 m farther away than it is
    bad = JointAngleEstimator(
        robot,
        MarkerLayout(
            wrong.hand_marker_id,
            wrong.object_marker_id,
            wrong.sizes,
            wrong.grip_from_hand_marker,
            shifted,
        ),
        W,
        H,
        posture=estimator.posture,
    )
    est = bad.estimate(image)
    for side in ("left", "right"):
        assert est.hands[side].joints is None
        assert "IK did not reach" in est.hands[side].reason


def test_camera_relative_mode_feeds_the_ablation_pose_to_the_ik(scene):
    robot, plant, estimator, image = scene
    est = estimator.estimate(image, relative_to="camera")
    hand = est.hands["left"]
    if hand.joints is not None:
        q = robot.as_qpos(hand.joints)
        pos, _ = robot.site_pose(q, "left_hand_grip")
        assert np.linalg.norm(pos - hand.hand_in_body_camera_relative[:3, 3]) < 1e-4
    with pytest.raises(ValueError, match="relative_to"):
        estimator.estimate(image, relative_to="world")


def test_wheel_angle_from_the_hub_marker():
    errors = wheel_angle_errors(seed=2, width=W, height=H, angles_deg=[-20, -10, -5, 5, 10, 20])
    assert len(errors) == 6
    assert np.sqrt(np.mean(np.square(errors))) < 0.5
