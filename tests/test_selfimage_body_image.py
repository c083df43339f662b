"""BodyImage files: round trip, mismatch detection that names the difference, atomic saves."""

import json

import mujoco
import numpy as np
import pytest
import torch

from bodyimage.exceptions import BodyImageMismatchError, InvalidInputError
from bodyimage.robot.model import RobotModel
from bodyimage.selfimage import BodyImage


@pytest.fixture()
def image(robot):
    return BodyImage.untrained(robot, hidden=12, seed=7)


def _inputs(robot, n=4, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(0.25, 0.03, (n, robot.model.ntendon)), rng.uniform(
        10, 300, (n, robot.model.ntendon)
    )


def test_round_trip(image, robot, tmp_path):
    pt, js = image.save(tmp_path)
    assert pt.name == "body_image.pt" and js.name == "body_image.json"
    meta = json.loads(js.read_text())
    assert set(meta["groups"]) == set(robot.groups)
    assert meta["groups"]["left_arm"]["muscles"] == list(robot.groups["left_arm"].muscles)
    assert meta["groups"]["left_arm"]["hidden"] == 12
    assert len(meta["groups"]["left_arm"]["normalisation"]["input_mean"]) == 22
    assert isinstance(meta["robot_hash"], str) and meta["version"] == 1
    state = torch.load(pt, weights_only=True)
    assert "left_arm.hidden.weight" in state and "left_arm.input_transform" in state
    loaded = BodyImage.load(tmp_path, robot)
    lengths, tensions = _inputs(robot)
    a, b = image.joint_angles(lengths, tensions), loaded.joint_angles(lengths, tensions)
    for g in robot.groups:
        np.testing.assert_array_equal(a[g], b[g])
    q = loaded.joint_angles_qpos(lengths[0], tensions[0])
    assert q.shape == (robot.model.nq,)
    np.testing.assert_allclose(q[loaded.qpos_index("right_arm")], a["right_arm"][0], atol=1e-14)


def test_wrong_input_shape_is_rejected(image):
    with pytest.raises(InvalidInputError, match="tendon order"):
        image.joint_angles(np.zeros(33), np.zeros(33))


def test_metadata_name_difference_is_reported(image, robot, tmp_path):
    image.save(tmp_path)
    js = tmp_path / "body_image.json"
    meta = json.loads(js.read_text())
    meta["groups"]["left_arm"]["muscles"][0] = "left_deltoid_front"
    js.write_text(json.dumps(meta))
    with pytest.raises(BodyImageMismatchError, match="left_deltoid_front") as err:
        BodyImage.load(tmp_path, robot)
    assert "group 'left_arm' muscles differ" in str(err.value)


def test_changed_robot_geometry_is_reported(image, tmp_path):
    image.save(tmp_path)
    model = image.robot.model
    changed = mujoco.MjModel.from_xml_path(str(image.robot.path))
    # Move the first via point of the left deltoid_middle by 5 mm.
    t = image.robot.muscle_index("left_deltoid_middle")[0]
    site = model.wrap_objid[model.tendon_adr[t]]
    changed.site_pos[site] += [0.005, 0.0, 0.0]
    with pytest.raises(BodyImageMismatchError, match="left_deltoid_middle") as err:
        BodyImage.load(tmp_path, RobotModel(model=changed))
    assert "keyframe 'initial'" in str(err.value)
    assert "left_rhomboid" not in str(err.value)


def test_changed_joint_range_is_reported(image, tmp_path):
    image.save(tmp_path)
    changed = mujoco.MjModel.from_xml_path(str(image.robot.path))
    j = image.robot.joint_id("right_elbow_pitch")
    changed.jnt_range[j, 0] = np.radians(-150.0)
    with pytest.raises(BodyImageMismatchError, match="right_elbow_pitch.*-150.00"):
        BodyImage.load(tmp_path, RobotModel(model=changed))


def test_weights_from_another_save_are_detected(image, robot, tmp_path):
    image.save(tmp_path / "a")
    BodyImage.untrained(robot, hidden=12, seed=8).save(tmp_path / "b")
    (tmp_path / "a" / "body_image.pt").write_bytes((tmp_path / "b" / "body_image.pt").read_bytes())
    with pytest.raises(BodyImageMismatchError, match="not saved together"):
        BodyImage.load(tmp_path / "a", robot)


def test_failed_save_leaves_old_files_intact(image, robot, tmp_path):
    image.save(tmp_path)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    other = BodyImage.untrained(robot, hidden=12, seed=9)
    other.info = {"bad": float("nan")}  # not JSON: the save must fail before writing anything
    with pytest.raises(ValueError):
        other.save(tmp_path)
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert after == before
    BodyImage.load(tmp_path, robot)  # still loads


def test_missing_files_are_reported(robot, tmp_path):
    with pytest.raises(InvalidInputError, match="not found"):
        BodyImage.load(tmp_path, robot)


def test_servo_offsets_round_trip_and_bad_names(image, robot, tmp_path):
    assert image.servo_joints == robot.servo_joints("left") + robot.servo_joints("right")
    np.testing.assert_array_equal(image.servo_offsets, np.zeros(6))
    image.servo_offsets[2] = -0.012
    image.save(tmp_path)
    meta = json.loads((tmp_path / "body_image.json").read_text())
    assert meta["servo_offsets"]["left_wrist_pitch"] == -0.012
    loaded = BodyImage.load(tmp_path, robot)
    np.testing.assert_array_equal(loaded.servo_offsets, image.servo_offsets)
    np.testing.assert_array_equal(loaded.copy().servo_offsets, image.servo_offsets)
    with pytest.raises(Exception, match="left_wrist_yaw"):
        BodyImage(robot, image.networks, servo_offsets={"left_wrist_yaw": 0.1})
    with pytest.raises(InvalidInputError, match="not finite"):
        BodyImage(robot, image.networks, servo_offsets={"left_wrist_roll": float("nan")})


def test_a_length_only_image_ignores_tension_and_round_trips(image, robot, tmp_path):
    lengths, tensions = _inputs(robot)
    image = image.copy()
    with torch.no_grad():  # an image that uses tension (untrained ones start without)
        for net in image.networks.values():
            net.hidden.weight[:, net.n_muscles :] = 0.01
    image.mark_changed()
    only = image.length_only()
    assert only.info["inputs"] == "length" and "inputs" not in image.info
    assert all(not net.uses_tension for net in only.networks.values())
    assert all(net.uses_tension for net in image.networks.values())  # the original is kept
    a = only.joint_angles_qpos(lengths, tensions)
    b = only.joint_angles_qpos(lengths, tensions * 0.2 + 40.0)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, image.joint_angles_qpos(lengths, tensions))
    for group, net in only.numpy_networks().items():  # nor does the inverse used by control
        t = tensions[0, only.muscle_index(group)]
        np.testing.assert_array_equal(net.tension_offset(t), net.tension_offset(t + 50.0))
    only.save(tmp_path)
    back = BodyImage.load(tmp_path, robot)
    np.testing.assert_array_equal(back.joint_angles_qpos(lengths, tensions), a)
