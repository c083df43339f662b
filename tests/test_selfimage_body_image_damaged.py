"""A damaged saved body image is refused in one line (issue 30, row 9, and two messages).

Each test saves a real body image and damages one of its files as a broken copy, a cut-short
download or an attacker would: where the weights change, the SHA-256 that ``body_image.json``
holds of them is updated too, so that the damage reaches the loader behind the checksum. Every
refusal is one line of bounded length that names the file and says what is wrong with it, raised
as bodyimage's own error, so that ``bodyimage steer --body-image DIR`` prints it with exit status
2 (never "unexpected <Type>"). A file holding objects other than tensors is refused without
repeating torch's advice to load it with ``weights_only=False``.
"""

from __future__ import annotations

import hashlib
import io
import json
import pickle
from pathlib import Path

import pytest
import torch
from typer.testing import CliRunner

from bodyimage.cli import app, one_line
from bodyimage.exceptions import BodyImageError, BodyImageMismatchError
from bodyimage.selfimage import BodyImage
from cli_helpers import failed

runner = CliRunner()
#: The longest refusal a test accepts (paths of pytest's temporary folders included).
MAX_MESSAGE = 400


@pytest.fixture()
def saved(robot, tmp_path) -> Path:
    """A freshly saved untrained body image: its folder."""
    folder = tmp_path / "image"
    BodyImage.untrained(robot, hidden=12, seed=0).save(folder)
    return folder


def _set_weights(folder: Path, payload: bytes) -> None:
    """Replace ``body_image.pt`` by ``payload`` and set the metadata's SHA-256 to match."""
    (folder / "body_image.pt").write_bytes(payload)
    js = folder / "body_image.json"
    meta = json.loads(js.read_text())
    meta["weights_sha256"] = hashlib.sha256(payload).hexdigest()
    js.write_text(json.dumps(meta, indent=2))


def _edit_metadata(folder: Path, edit) -> None:
    js = folder / "body_image.json"
    meta = json.loads(js.read_text())
    edit(meta)
    js.write_text(json.dumps(meta, indent=2))


def _torch_bytes(obj) -> bytes:
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def _refused(folder: Path, robot, *expected: str) -> str:
    """The load's refusal: bodyimage's error, one bounded line naming ``expected`` (a list of
    differences from the robot is one line once the command line prints it)."""
    with pytest.raises(BodyImageError) as err:
        BodyImage.load(folder, robot)
    message = str(err.value)
    if isinstance(err.value, BodyImageMismatchError):
        message = one_line(message)
    assert "\n" not in message, message
    assert len(message) < MAX_MESSAGE, message
    for text in expected:
        assert text in message, message
    return message


def _steer_refuses(folder: Path, tmp_path: Path, *expected: str) -> str:
    """``bodyimage steer --body-image folder`` fails with one line naming ``expected``."""
    out = tmp_path / "steer"
    line = failed(
        runner.invoke(app, ["steer", "--body-image", str(folder), "-o", str(out)]), *expected
    )
    assert "unexpected" not in line and len(line) < MAX_MESSAGE, line
    assert not out.exists()
    return line


# ---------------------------------------------------------------------- body_image.pt


@pytest.mark.parametrize("cut", [0, 10, 0.5])
def test_a_truncated_or_empty_weights_file_is_refused(saved, robot, tmp_path, cut):
    payload = (saved / "body_image.pt").read_bytes()
    _set_weights(saved, payload[: int(cut * len(payload)) if cut < 1 else cut])
    what = "is empty" if cut == 0 else "is truncated or damaged"
    _refused(saved, robot, str(saved / "body_image.pt"), what)
    _steer_refuses(saved, tmp_path, str(saved / "body_image.pt"), what)


@pytest.mark.parametrize(
    "payload",
    [
        _torch_bytes({"left_arm.hidden.weight": Path("/")}),  # an object torch does not allow
        pickle.dumps({"left_arm.hidden.weight": 1}, protocol=4),  # a plain pickle
    ],
    ids=["object", "pickle"],
)
def test_weights_holding_other_objects_are_refused_without_torchs_advice(
    saved, robot, tmp_path, payload
):
    _set_weights(saved, payload)
    expected = (str(saved / "body_image.pt"), "holds objects other than tensors; refused")
    message = _refused(saved, robot, *expected)
    line = _steer_refuses(saved, tmp_path, *expected)
    for said in (message, line):
        assert "weights_only" not in said and "succeed" not in said, said


@pytest.mark.parametrize(
    "state, expected",
    [
        ([torch.zeros(3)], "they are a list"),
        ({"left_arm.hidden.weight": 3}, "not tensors by name"),
        ({}, "missing tensors left_scapula.input_mean"),
    ],
)
def test_weights_that_are_not_the_networks_are_refused(saved, robot, state, expected):
    _set_weights(saved, _torch_bytes(state))
    _refused(saved, robot, str(saved / "body_image.pt"), expected)


def test_a_hidden_size_that_the_weights_do_not_have_is_refused_by_shape(saved, robot):
    _edit_metadata(saved, lambda meta: meta["groups"]["left_arm"].update(hidden=13))
    _refused(saved, robot, "left_arm.hidden.weight (12, 22), not (13, 22)")


def test_a_huge_hidden_size_is_refused_before_building_a_network(saved, robot):
    _edit_metadata(saved, lambda meta: meta["groups"]["left_arm"].update(hidden=10**12))
    _refused(saved, robot, "body_image.json", "hidden", "1000000000000")


# ---------------------------------------------------------------------- body_image.json


def test_metadata_that_is_a_json_list_is_refused(saved, robot, tmp_path):
    js = saved / "body_image.json"
    js.write_text(json.dumps([json.loads(js.read_text())]))
    _refused(saved, robot, str(js), "holds an array, not an object")
    _steer_refuses(saved, tmp_path, str(js), "holds an array, not an object")


def test_a_group_without_hidden_is_refused(saved, robot, tmp_path):
    _edit_metadata(saved, lambda meta: meta["groups"]["right_arm"].pop("hidden"))
    expected = (str(saved / "body_image.json"), "group 'right_arm' lacks 'hidden'")
    _refused(saved, robot, *expected)
    _steer_refuses(saved, tmp_path, *expected)


@pytest.mark.parametrize("value", ["abc", "12", 12.5, -1, 0, True])
def test_a_hidden_size_that_is_no_whole_number_is_refused(saved, robot, value):
    _edit_metadata(saved, lambda meta: meta["groups"]["left_arm"].update(hidden=value))
    _refused(saved, robot, str(saved / "body_image.json"), "group 'left_arm': hidden is")


def test_utf16_metadata_is_refused(saved, robot, tmp_path):
    js = saved / "body_image.json"
    js.write_bytes(js.read_text().encode("utf-16"))
    _refused(saved, robot, str(js), "is not UTF-8 text")
    _steer_refuses(saved, tmp_path, str(js), "is not UTF-8 text")


@pytest.mark.parametrize(
    "edit, expected",
    [
        (lambda m: m.update(groups=["left_arm"]), "groups is an array, not an object"),
        (lambda m: m["groups"].update(left_arm=[1]), "group 'left_arm' is an array"),
        (lambda m: m["groups"]["left_arm"].update(joints=5), "joints is a number 5"),
        (lambda m: m["groups"]["left_arm"].update(joint_limits="x"), "joint_limits is a string"),
        (lambda m: m["groups"]["left_arm"].update(joint_limits=[[1], [1, 2]]), "joint_limits"),
        (lambda m: m["groups"]["left_arm"].update(geometric_lengths_initial=["a"]), "lengths"),
        (lambda m: m.update(info=[1]), "info is an array, not an object"),
    ],
)
def test_metadata_fields_of_the_wrong_type_are_refused(saved, robot, edit, expected):
    _edit_metadata(saved, edit)
    _refused(saved, robot, str(saved / "body_image.json"), "is damaged", expected)


def test_missing_joint_ranges_are_a_difference_not_a_silent_pass(saved, robot):
    _edit_metadata(saved, lambda meta: meta["groups"]["left_arm"].update(joint_limits=[]))
    _refused(saved, robot, "group 'left_arm' has 0 joint ranges in the file, 4 joints")


@pytest.mark.parametrize(
    "text, expected",
    [
        ("[" * 100_000 + "]" * 100_000, "is not valid JSON"),
        ('{"format": ' + "1" * 5000 + "}", "integer of more than 4300 digits"),
    ],
)
def test_metadata_that_python_cannot_parse_is_refused(saved, robot, text, expected):
    (saved / "body_image.json").write_text(text)
    _refused(saved, robot, str(saved / "body_image.json"), expected)


def test_long_values_of_another_format_are_quoted_by_an_excerpt(saved, robot):
    _edit_metadata(saved, lambda meta: meta.update(version=10**399, format="x" * 10**5))
    _refused(saved, robot, "format is 'xxx")
    _edit_metadata(saved, lambda meta: meta.update(format="bodyimage.body_image"))
    _refused(saved, robot, "format version is 1000")


# ---------------------------------------------------------------------- the two messages


def test_a_missing_body_image_says_how_to_make_one_on_the_command_line(robot, tmp_path):
    message = _refused(tmp_path, robot, "not found", "`bodyimage learn -o FOLDER`")
    assert "save()" not in message
    _steer_refuses(tmp_path, tmp_path, "not found", "`bodyimage learn")


def test_the_checksum_mismatch_ends_its_sentence(saved, robot, tmp_path):
    other = tmp_path / "other"
    BodyImage.untrained(robot, hidden=12, seed=8).save(other)
    (saved / "body_image.pt").write_bytes((other / "body_image.pt").read_bytes())
    line = _steer_refuses(saved, tmp_path, "not saved together. Pretrain a new body image")
    assert "together Pretrain" not in line


def test_several_differences_are_separated(saved, robot):
    def edit(meta):
        meta["version"] = 2
        meta["weights_sha256"] = "0" * 64

    _edit_metadata(saved, edit)
    with pytest.raises(BodyImageError) as err:
        BodyImage.load(saved, robot)
    assert "this code reads 1;\n  - body_image.pt" in str(err.value)
    assert str(err.value).count(".\nPretrain a new body image") == 1


# ---------------------------------------------------------------------- found by fuzzing
# (tests/test_fuzz_saved_state.py; issue 30, round two)


@pytest.mark.parametrize(
    "edit, expected",
    [
        (lambda meta: meta.pop("format"), "format is None"),
        (lambda meta: meta.update(groups={}), "groups are []"),
    ],
)
def test_metadata_that_does_not_match_names_the_metadata_file(saved, robot, edit, expected):
    """The differences named the folder only: which of its files was wrong went unsaid."""
    _edit_metadata(saved, edit)
    _refused(saved, robot, str(saved / "body_image.json"), "does not match this robot", expected)


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity", "1e999"])
def test_metadata_holding_a_number_json_does_not_have_is_refused(saved, robot, tmp_path, token):
    """Python's JSON reader takes NaN and Infinity (and 1e999 as infinity), which a body image
    never holds: a NaN in its info was loaded, and failed the next save ("Out of range float")."""
    js = saved / "body_image.json"
    meta = json.loads(js.read_text())
    meta["info"] = {"loss": "TOKEN"}
    js.write_text(json.dumps(meta).replace('"TOKEN"', token))
    _refused(saved, robot, str(js), f"holds {token} at info.loss, a number that is not finite")
    _steer_refuses(saved, tmp_path, str(js), "not finite")
