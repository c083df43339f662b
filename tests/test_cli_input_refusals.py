"""Hostile robot files and targets are refused in one line (issue 30, rows 9 and 15).

- Row 9: a robot description nested 10,000 levels deep (arrays or inline tables, which Python's
  TOML reader reads recursively; tables, whose value a message would quote) and an integer of
  400 digits, too large for a float, where the description wants a number (Table I's hand target,
  the rhythm ratio, a pretraining range). The integer of 400 digits in an ``ik`` targets file is
  refused since rows 4 and 12 (tests/test_cli_ik_input_bounds.py).
- Row 15: a key given twice in one object of a targets file (JSON leaves undefined which one
  counts; Python's reader kept the last one silently), and a ``body_image.domain_deg`` key that
  names no joint of the arms, refused where the description is read, before any work (it was
  found only at pretraining).
"""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.exceptions import InvalidInputError
from bodyimage.posture import files
from bodyimage.robot.description import load_description
from cli_helpers import failed
from robot_files import kengoro_copy, other_copy

runner = CliRunner()
DEEP = 10_000
BIG = "1" + "0" * 399
TARGET = {"arm": "right", "position": [0.3, -0.2, -0.1]}


def _info_refuses(path, *expected: str) -> str:
    """``bodyimage --robot path model info`` fails with one line naming the file."""
    line = failed(runner.invoke(app, ["--robot", str(path), "model", "info"]), str(path), *expected)
    assert "unexpected" not in line and len(line) < 400, line
    return line


def _appended(path, text: str):
    path.write_text(path.read_text() + "\n" + text + "\n")
    return path


# ---------------------------------------------------------------------- row 9: robot files


@pytest.mark.parametrize(
    "value",
    ["[" * DEEP + "]" * DEEP, "{ a = " * DEEP + "1" + " }" * DEEP],
    ids=["arrays", "inline tables"],
)
def test_a_robot_file_nested_too_deeply_to_read_is_refused(tmp_path, value):
    path = _appended(other_copy(tmp_path), f"[extra]\nx = {value}")
    with pytest.raises(InvalidInputError, match="nests arrays or inline tables too deeply"):
        load_description(path)
    _info_refuses(path, "too deeply")


def test_tables_nested_10000_deep_are_refused_by_the_key(tmp_path):
    # Table headers are read without recursion; the wrong value is too deep to quote.
    path = other_copy(tmp_path, (r"^domain_deg = .*$", ""))
    path = _appended(path, "[body_image.domain_deg.shoulder_flex." + ".".join(["a"] * DEEP) + "]")
    _info_refuses(path, "body_image.domain_deg.shoulder_flex: must be [low, high]; got a table")


@pytest.mark.parametrize(
    "edit, key",
    [
        ((r'^target = "initial"', f"target = {{ position = [{BIG}, 0.0, 0.0] }}"), "position[0]"),
        ((r"^ratio = .*$", f"ratio = {BIG}"), "rhythm.ratio"),
        (
            (r"shoulder_flex = \[-75.0, 30.0\]", f"shoulder_flex = [-75.0, {BIG}]"),
            "shoulder_flex[1]",
        ),
        ((r"^ratio = .*$", f"ratio = -{BIG}"), "rhythm.ratio"),
    ],
)
def test_an_integer_too_large_for_a_float_is_refused(tmp_path, edit, key):
    path = other_copy(tmp_path, edit)
    _info_refuses(path, key, "an integer of 400 digits")
    if "target" in edit[0]:  # Table I's hand target: the IK target of table1
        out = tmp_path / "table1.json"
        line = failed(runner.invoke(app, ["table1", "--robot", str(path), "-o", str(out)]), key)
        assert "unexpected" not in line
        assert not out.exists()


# ---------------------------------------------------------------------- row 15: domain_deg


def test_a_pretraining_range_of_no_joint_is_refused_when_read(tmp_path):
    path = other_copy(tmp_path, (r"shoulder_flex = \[", "shoulder_flx = ["))
    with pytest.raises(InvalidInputError, match=r"body_image\.domain_deg\.shoulder_flx") as err:
        load_description(path)
    assert "names no joint of the arms" in str(err.value)
    _info_refuses(path, "body_image.domain_deg.shoulder_flx", "names no joint")
    out = tmp_path / "r.json"
    targets = tmp_path / "targets.json"
    targets.write_text(json.dumps({"targets": [TARGET]}))
    argv = ["ik", "--robot", str(path), "--input", str(targets), "-o", str(out)]
    failed(runner.invoke(app, argv), "body_image.domain_deg.shoulder_flx")
    assert not out.exists()


def test_kengoros_range_names_the_end_of_joint_names(tmp_path):
    # shoulder_pitch: left_shoulder_pitch and right_shoulder_pitch, as before.
    assert load_description(kengoro_copy(tmp_path)).pretraining_domain[0][0] == "shoulder_pitch"
    path = kengoro_copy(tmp_path, (r"shoulder_pitch = \[", "houlder_pitch = ["))
    with pytest.raises(InvalidInputError, match="houlder_pitch: names no joint"):
        load_description(path)


# ---------------------------------------------------------------------- row 15: duplicate keys


LINE = json.dumps(TARGET)
#: (file name, text, how the message names where the key is twice, the key).
TWICE = {
    "arm": ("t.json", '{"targets": [{"arm": "left", "arm": "right", "position": [0.3, 0, 0]}]}',
            "targets file {path}", "arm"),
    "targets": ("t.json", '{"targets": [], "targets": [' + LINE + "]}", "targets file {path}",
                "targets"),
    "lines": ("t.jsonl", LINE + '\n{"arm": "right", "position": [0, 0, 0], "arm": "left"}\n',
              "{path} line 2", "arm"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(TWICE))
def test_a_key_given_twice_is_refused(tmp_path, case):
    name, text, where, key = TWICE[case]
    path = tmp_path / name
    path.write_text(text)
    expected = f"{where.format(path=path)} gives the key '{key}' twice in one object"
    with pytest.raises(InvalidInputError, match="twice") as err:
        list(files.read_targets(path, ("left", "right")))
    assert expected in str(err.value)
    out = tmp_path / "r.json"
    failed(runner.invoke(app, ["ik", "--input", str(path), "-o", str(out)]), expected)
    assert not out.exists()


def test_a_long_duplicate_key_is_quoted_by_an_excerpt(tmp_path):
    path = tmp_path / "t.json"
    key = json.dumps("k" * 10**5)
    path.write_text('{"targets": [], ' + key + ": 1, " + key + ": 2}")
    with pytest.raises(InvalidInputError, match="twice") as err:
        list(files.read_targets(path, ("left", "right")))
    assert len(str(err.value)) < 300


def test_equal_keys_in_different_objects_are_fine(tmp_path):
    path = tmp_path / "t.json"
    path.write_text(json.dumps({"targets": [TARGET, TARGET]}))
    assert len(list(files.read_targets(path, ("left", "right")))) == 2


# ---------------------------------------------------------------------- found by fuzzing
# (tests/test_fuzz_robot_files.py; issue 30, round two)


@pytest.mark.parametrize(
    "edit, expected",
    [
        ((r'"scapula_roll", "scapula_yaw"', '"' + "x" * 10_000 + '", "scapula_yaw"'), "10,000"),
        ((r"^\[groups.left_arm\]", "[groups." + "g" * 5000 + "]"), "groups: must be at most"),
        ((r"^\[arms.left\]", "[arms." + "l" * 5000 + "]"), "'left' or 'right'; got 'lll"),
    ],
)
def test_a_name_of_thousands_of_characters_is_refused_in_a_bounded_line(tmp_path, edit, expected):
    """The name was quoted whole: a line of 10,166 characters."""
    line = _info_refuses(kengoro_copy(tmp_path, edit), expected)
    assert len(line) < 400


@pytest.mark.parametrize(
    "edit",
    [
        (r'^model = "[^"]+"', r'model = "kengoro\\u0000.xml"'),
        (r'"left_elbow_pitch",', r'"a\\u0000b",'),
    ],
    ids=["model", "joint"],
)
def test_a_nul_character_in_a_name_or_path_is_refused(tmp_path, edit):
    """A model path holding a NUL was "unexpected ValueError: embedded null byte"."""
    _info_refuses(kengoro_copy(tmp_path, edit), "must not hold a NUL character")


def test_a_robot_file_larger_than_the_bound_is_refused_before_it_is_read(tmp_path):
    from bodyimage.io import MAX_ROBOT_FILE_BYTES

    path = tmp_path / "robot.toml"
    with path.open("wb") as f:  # sparse: nothing is written to disk
        f.truncate(MAX_ROBOT_FILE_BYTES + 1)
    _info_refuses(path, "holds more than 4 MiB")
    path.write_bytes(kengoro_copy(tmp_path).read_bytes().ljust(MAX_ROBOT_FILE_BYTES, b"\n"))
    assert runner.invoke(app, ["--robot", str(path), "model", "info", "--json"]).exit_code == 0
