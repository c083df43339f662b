"""The self-body image of the second robot (tests/data/other_robot): pretraining on its
geometric model with its own groups, tension range and domain; the body-image inverse and the
tension QP of control; saving, loading and an online update, all on one injected RobotModel."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from bodyimage.control import BodyImageController, TensionLimits
from bodyimage.exceptions import BodyImageMismatchError
from bodyimage.robot.model import RobotModel
from bodyimage.robot.muscles import GeometricMuscleModel
from bodyimage.selfimage import (
    BodyImage,
    PretrainConfig,
    Replay,
    ServoCalibration,
    TeacherData,
    UpdateConfig,
    evaluate_geometric,
    pretrain,
    pretraining_domain,
    update,
)
from bodyimage.selfimage.screening import TeacherScreen
from robot_files import OTHER_TOML

#: Its coarse fit is warned about (a group beyond 0.5° on held-out samples): expected here.
pytestmark = pytest.mark.filterwarnings("ignore:pretraining fit")

#: A small pretraining (seconds): what the tests need of it, not the default's accuracy.
SMALL = {"range_samples": 3000, "task_samples": 1500, "hidden": 32, "lbfgs_iterations": 300}


@pytest.fixture(scope="module")
def other() -> RobotModel:
    return RobotModel.from_file(OTHER_TOML)


@pytest.fixture(scope="module")
def config(other) -> PretrainConfig:
    return PretrainConfig.for_robot(other, **SMALL)


@pytest.fixture(scope="module")
def image(other, config, tmp_path_factory) -> BodyImage:
    torch.set_num_threads(2)
    return pretrain(other, config, tmp_path_factory.mktemp("pretrain"))[0]


def _near_initial(robot: RobotModel, n: int, seed: int) -> np.ndarray:
    lim = pretraining_domain(robot)
    q = robot.keyframe("initial") + np.random.default_rng(seed).normal(0.0, 0.12, (n, 8))
    return np.clip(q, lim[:, 0], lim[:, 1])


def test_pretraining_learns_the_second_robots_groups(other, config, image):
    assert list(image.networks) == ["girdle", "shoulder", "elbow"]
    assert image.servo_joints == ("wrist_turn", "wrist_bend")
    held_out = evaluate_geometric(image, config, n=500)
    # The domain keeps shoulder_flex away from -90 deg (its description), the tensions are its
    # working range.
    assert np.degrees(pretraining_domain(other)[other.qpos_index("shoulder_flex")[0]]).tolist() == (
        pytest.approx([-75.0, 30.0])
    )
    assert held_out["task"]["all"] < 1.5, held_out
    assert held_out["task"]["girdle"] < 0.3 and held_out["task"]["elbow"] < 0.3, held_out


def test_the_inverse_reaches_the_target_through_the_networks(other, image):
    controller = BodyImageController(image)
    assert controller.robot is other and controller.limits == TensionLimits(10.0, 180.0)
    geometric = GeometricMuscleModel(other)
    for q in _near_initial(other, 20, seed=1):
        cmd = controller.command(q)
        assert cmd.servo_joints == ("wrist_turn", "wrist_bend")
        np.testing.assert_allclose(cmd.servo_angles, q[other.qpos_index(cmd.servo_joints)])
        for name, error in cmd.angle_error.items():
            assert np.abs(error).max() < 1e-4, name
        back = image.joint_angles_qpos(cmd.lengths, cmd.tensions)
        learned = other.qpos_index(other.learned_joint_names)
        np.testing.assert_allclose(back[learned], q[learned], atol=1e-4)
        # The inverse stays near the geometric lengths where the image is close to them.
        assert np.abs(cmd.lengths - geometric.lengths(q)).max() < 0.01
        assert np.all(cmd.tensions >= 10.0 - 1e-6) and np.all(cmd.tensions <= 180.0 + 1e-6)
    assert controller.command(other.keyframe("initial")).feasible


def test_save_load_and_an_online_update(other, image, config, tmp_path, robot):
    image.save(tmp_path)
    loaded = BodyImage.load(tmp_path, other)
    q = _near_initial(other, 5, seed=2)
    lengths = GeometricMuscleModel(other).lengths(q)
    tensions = np.full_like(lengths, 40.0)
    np.testing.assert_array_equal(
        loaded.joint_angles_qpos(lengths, tensions), image.joint_angles_qpos(lengths, tensions)
    )
    with pytest.raises(BodyImageMismatchError, match="groups are"):
        BodyImage.load(tmp_path, robot)  # Kengoro
    # Teacher data, screening and servo calibration take the second robot's names.
    teacher = TeacherData.for_robot(other)
    screen = TeacherScreen(loaded, other)
    servo = ServoCalibration(loaded)
    shifted = q + np.radians(1.0)
    for k in range(len(q)):
        assert screen.check("right", shifted[k], q[k], lengths[k], tensions[k]) is None
        servo.observe("right", shifted[k], q[k])
    teacher.append(lengths, tensions, shifted, valid=True)
    report = update(loaded, teacher, Replay.from_pretraining(other, config), UpdateConfig(epochs=2))
    assert set(report.new_samples) == {"girdle", "shoulder", "elbow"}
    assert np.all(loaded.servo_offsets < 0.0)  # the estimate read 1 deg high: offsets pull back
