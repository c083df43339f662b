"""A body image whose numbers cannot be used is refused on load (issue 30, row 3).

Each test saves a real body image, tampers with one file the way a broken run or a hand edit
would (the weights' SHA-256 in ``body_image.json`` updated to match, so only the content is
wrong) and checks that :meth:`BodyImage.load` raises one line naming the folder and what is wrong:
non-finite weights (group and parameter), non-finite or zero normalisation constants, servo
offsets that are not finite or exceed their joint's range.
"""

from __future__ import annotations

import hashlib
import io
import json

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.exceptions import BodyImageError, InvalidInputError
from bodyimage.selfimage import BodyImage
from cli_helpers import failed


@pytest.fixture()
def saved(robot, tmp_path):
    """A freshly saved untrained body image: its folder."""
    folder = tmp_path / "image"
    BodyImage.untrained(robot, hidden=12, seed=0).save(folder)
    return folder


def _edit_weights(folder, edit) -> None:
    """Change the state dict in ``body_image.pt`` and set the metadata's SHA-256 to match."""
    pt, js = folder / "body_image.pt", folder / "body_image.json"
    state = torch.load(pt, weights_only=True)
    edit(state)
    buf = io.BytesIO()
    torch.save(state, buf)
    pt.write_bytes(buf.getvalue())
    meta = json.loads(js.read_text())
    meta["weights_sha256"] = hashlib.sha256(buf.getvalue()).hexdigest()
    js.write_text(json.dumps(meta, indent=2))


def _edit_metadata(folder, edit) -> None:
    """Change ``body_image.json`` (Python's json writes NaN and Infinity, as a hand edit may)."""
    js = folder / "body_image.json"
    meta = json.loads(js.read_text())
    edit(meta)
    js.write_text(json.dumps(meta, indent=2))


def _refused(folder, robot, *expected: str) -> str:
    """The message of the load's refusal: one line, naming the folder and ``expected``."""
    with pytest.raises(InvalidInputError) as err:
        BodyImage.load(folder, robot)
    assert isinstance(err.value, BodyImageError)
    message = str(err.value)
    assert "\n" not in message, message
    assert str(folder) in message, message
    for text in expected:
        assert text in message, message
    assert len(message) < 700, message
    return message


def _set(key, index, value):
    def edit(state):
        state[key].view(-1)[index] = value

    return edit


def test_nan_in_a_hidden_weight_is_refused(saved, robot):
    _edit_weights(saved, _set("left_arm.hidden.weight", 5, float("nan")))
    message = _refused(saved, robot, "left_arm.hidden.weight", "NaN", "body_image.pt")
    assert "right_arm" not in message


def test_an_all_nan_body_image_is_refused_in_a_bounded_message(saved, robot):
    def all_nan(state):
        for value in state.values():
            value.fill_(float("nan"))

    _edit_weights(saved, all_nan)
    message = _refused(saved, robot, "left_scapula.hidden.weight", "more")
    assert message.count("NaN") <= 8


def test_inf_in_an_output_bias_is_refused(saved, robot):
    _edit_weights(saved, _set("right_scapula.output.bias", 1, float("inf")))
    _refused(saved, robot, "right_scapula.output.bias", "inf")


@pytest.mark.parametrize("value", [0.0, float("nan"), float("inf")])
def test_a_bad_output_scale_in_the_weights_is_refused(saved, robot, value):
    _edit_weights(saved, _set("left_arm.output_scale", 1, value))
    message = _refused(saved, robot, "left_arm.output_scale")
    if value == 0.0:
        assert "left_shoulder_pitch" in message and "zero" in message


@pytest.mark.parametrize(
    "key", ["right_arm.input_mean", "right_arm.input_transform", "right_arm.output_centre"]
)
def test_a_non_finite_normalisation_constant_in_the_weights_is_refused(saved, robot, key):
    _edit_weights(saved, _set(key, 0, float("nan")))
    _refused(saved, robot, key, "NaN")


@pytest.mark.parametrize("value", [0.0, float("nan")])
def test_a_bad_output_scale_in_the_metadata_is_refused(saved, robot, value):
    def edit(meta):
        meta["groups"]["right_scapula"]["normalisation"]["output_scale"][2] = value

    _edit_metadata(saved, edit)
    _refused(saved, robot, "body_image.json", "right_scapula", "output_scale")


def test_a_non_finite_input_transform_in_the_metadata_is_refused(saved, robot):
    def edit(meta):
        meta["groups"]["left_scapula"]["normalisation"]["input_transform"][0][0] = float("inf")

    _edit_metadata(saved, edit)
    _refused(saved, robot, "body_image.json", "left_scapula", "input_transform")


@pytest.mark.parametrize(
    "value, expected",
    [(100.0, "100"), (-100.0, "-100"), (float("nan"), "not finite"), ("abc", "not a number")],
)
def test_a_bad_servo_offset_is_refused(saved, robot, value, expected):
    def edit(meta):
        meta["servo_offsets"]["left_wrist_pitch"] = value

    _edit_metadata(saved, edit)
    _refused(saved, robot, "body_image.json", "left_wrist_pitch", expected)


def test_a_servo_offset_wider_than_its_joint_range_is_refused(saved, robot):
    # left_wrist_roll spans [-30°, 20°]: an offset of 60° puts every command at a limit.
    def edit(meta):
        meta["servo_offsets"]["left_wrist_roll"] = float(np.radians(60.0))

    _edit_metadata(saved, edit)
    _refused(saved, robot, "left_wrist_roll", "range")


def test_an_unknown_servo_joint_is_refused_with_the_file(saved, robot):
    _edit_metadata(saved, lambda meta: meta["servo_offsets"].update(left_wrist_yaw=0.1))
    _refused(saved, robot, "left_wrist_yaw")


def test_every_problem_is_listed(saved, robot):
    _edit_weights(saved, _set("left_arm.hidden.weight", 0, float("nan")))

    def edit(meta):
        meta["servo_offsets"]["right_forearm_yaw"] = 100.0
        meta["groups"]["right_arm"]["normalisation"]["output_scale"][0] = 0.0

    _edit_metadata(saved, edit)
    _refused(saved, robot, "left_arm.hidden.weight", "right_forearm_yaw", "right_arm")


def test_plausible_servo_offsets_still_load(robot, tmp_path):
    image = BodyImage.untrained(robot, hidden=12, seed=0)
    # 45° on left_wrist_roll (range width 50°) and -0.3 rad on right_wrist_pitch.
    image.servo_offsets[1] = np.radians(45.0)
    image.servo_offsets[5] = -0.3
    image.save(tmp_path)
    loaded = BodyImage.load(tmp_path, robot)
    np.testing.assert_array_equal(loaded.servo_offsets, image.servo_offsets)


def test_the_constructor_refuses_an_offset_beyond_the_range(robot):
    nets = BodyImage.untrained(robot, hidden=12, seed=0).networks
    with pytest.raises(InvalidInputError, match="left_wrist_pitch.*range"):
        BodyImage(robot, nets, servo_offsets={"left_wrist_pitch": 100.0})


def test_steer_refuses_a_nan_body_image_before_running(saved, tmp_path):
    _edit_weights(saved, _set("left_arm.hidden.weight", 3, float("nan")))
    out = tmp_path / "out"
    result = CliRunner().invoke(
        app, ["steer", "--seed", "0", "--body-image", str(saved), "-o", str(out)]
    )
    failed(result, str(saved), "left_arm.hidden.weight", "NaN")
    assert not out.exists()
