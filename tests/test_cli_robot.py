"""``--robot FILE`` (docs/robot.md): the second robot through ``model info``, ``model render``,
``ik`` and ``table1``; the commands that run the simulated robot on the wheel refuse it
(``learn`` and ``steer`` run it on the reach task: tests/test_experiments_reaching.py); a
description that is wrong or does not fit its model is refused by name (exit 2, one line, no
traceback)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.formats import validate
from bodyimage.posture.target import fk_targets
from bodyimage.robot.model import RobotModel
from cli_helpers import failed
from robot_files import OTHER_TOML, kengoro_copy, other_copy

runner = CliRunner()
#: FK targets the ``ik`` floor is measured on, and the share that must be reached.
FK_TARGETS = 240
REACHED = 0.99


@pytest.fixture(scope="module")
def other() -> RobotModel:
    return RobotModel.from_file(OTHER_TOML)


@pytest.mark.parametrize("where", ["before", "after"])
def test_model_info_of_the_second_robot(other, where):
    option = ["--robot", str(OTHER_TOML)]
    argv = [*option, "model", "info", "--json"] if where == "before" else [
        "model", "info", "--json", *option
    ]  # fmt: skip
    result = runner.invoke(app, argv)
    assert result.exit_code == 0, result.output
    info = json.loads(result.output)
    validate(info, "model_info")
    assert info["robot"] == {"name": "tern", "description": str(OTHER_TOML)}
    assert [j["name"] for j in info["joints"]] == list(other.joint_names)
    assert [g["name"] for g in info["groups"]] == ["girdle", "shoulder", "elbow"]
    (arm,) = info["arms"]
    assert arm["side"] == "right" and arm["hand_site"] == "grip"
    assert arm["rhythm"] == [
        {"scapula": "girdle_lift", "shoulder": "shoulder_abduct"},
        {"scapula": "girdle_swing", "shoulder": "shoulder_flex"},
    ]
    assert {j["name"]: j["drive"] for j in info["joints"]}["wrist_bend"] == "servo"
    tables = runner.invoke(app, ["--robot", str(OTHER_TOML), "model", "info"])
    assert tables.exit_code == 0, tables.output
    for text in ("girdle_swing", "cap_top", "Arms", "grip"):
        assert text in tables.output


def test_model_render_of_the_second_robot(tmp_path):
    argv = ["--robot", str(OTHER_TOML), "model", "render", "-o", str(tmp_path)]
    result = runner.invoke(app, [*argv, "--width", "160", "--height", "120"])
    assert result.exit_code == 0, result.output
    # Its head camera (no scene, so no outside camera).
    assert sorted(p.name for p in tmp_path.iterdir()) == ["initial_eye.png"]
    image = cv2.imread(str(tmp_path / "initial_eye.png"))
    assert image.shape == (120, 160, 3) and image.std() > 5


def test_ik_reaches_the_second_robots_fk_targets(tmp_path, other):
    """Random reachable postures (girdle at 'initial', every other arm joint uniform in the
    middle 80 % of its range), their hand poses by FK, back through ``bodyimage ik``: at least
    99 % must come back to within 0.1 mm and 0.1 deg, checked by FK again."""
    targets, _ = fk_targets(other, FK_TARGETS, seed=7)
    entries = [
        {"arm": t.side, "position": t.position.tolist(), "quaternion": t.quaternion.tolist()}
        for t in targets
    ]
    path, out = tmp_path / "targets.json", tmp_path / "result.json"
    path.write_text(json.dumps({"format_version": 1, "targets": entries}))
    result = runner.invoke(
        app, ["--robot", str(OTHER_TOML), "ik", "--input", str(path), "-o", str(out)]
    )
    assert result.exit_code == 0, result.output
    written = json.loads(out.read_text())
    validate(written, "ik_result")
    assert written["rhythm_ratio"] == 0.4  # the description's
    reached = 0
    for target, record in zip(targets, written["results"], strict=True):
        assert set(record["joint_angles_rad"]) == set(other.arm_joints("right"))
        q = other.as_qpos(record["joint_angles_rad"])
        pos, rot = other.site_pose(q, "grip")
        error_mm = 1000.0 * np.linalg.norm(pos - target.position)
        cos = (np.trace(target.rotation.T @ rot) - 1.0) / 2.0
        error_deg = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        reached += bool(error_mm <= 0.1 and error_deg <= 0.1)
    assert reached >= REACHED * len(targets), f"{reached} of {len(targets)}"
    # The rhythm moved the girdle for most targets (not only the fixed-girdle step).
    moved = [r for r in written["results"] if r["rhythm_scale"] > 0.0]
    assert len(moved) >= 0.5 * len(targets)


def test_ik_refuses_a_target_for_an_arm_the_robot_lacks(tmp_path):
    path, out = tmp_path / "targets.json", tmp_path / "result.json"
    path.write_text(json.dumps({"targets": [{"arm": "left", "position": [0.3, 0.2, -0.1]}]}))
    argv = ["--robot", str(OTHER_TOML), "ik", "--input", str(path), "-o", str(out)]
    failed(runner.invoke(app, argv), "target 0", "'arm' must be 'right'", "'left'")
    assert not out.exists()


def test_table1_of_the_second_robot(tmp_path):
    out = tmp_path / "table1.json"
    result = runner.invoke(app, ["table1", "--robot", str(OTHER_TOML), "-o", str(out)])
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    assert data["side"] == "right" and data["rhythm_ratio"] == 0.4
    assert data["columns"] == [
        "girdle_lift",
        "girdle_swing",
        "shoulder_abduct",
        "shoulder_flex",
        "elbow_bend",
    ]
    rows = {r["label"]: r["angles_rad"] for r in data["rows"]}
    assert rows["No scapula"]["girdle_lift"] == 0.0  # the girdle held at 'initial'
    assert rows["With scapula"]["girdle_lift"] == pytest.approx(
        0.4 * rows["No scapula"]["shoulder_abduct"], abs=1e-6
    )
    assert data["hand_distance_m"] <= 1e-4
    assert set(data["finding"]["moves_less"]) == {"shoulder_abduct", "shoulder_flex", "elbow_bend"}
    assert "girdle_lift [deg]" in result.output


@pytest.mark.parametrize(
    "command",
    [
        ["demo", "-o", "{tmp}/o"],
        ["view"],
        ["sweep", "-o", "{tmp}/o"],
    ],
)
def test_the_simulated_robot_is_kengoros(tmp_path, command):
    argv = [part.format(tmp=tmp_path) for part in command]
    failed(
        runner.invoke(app, ["--robot", str(OTHER_TOML), *argv], env={"DISPLAY": None}),
        f"`bodyimage {command[0]}`",
        "Kengoro only",
        "docs/robot.md",
        str(OTHER_TOML),
    )
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("command", ["learn", "steer"])
def test_the_wheel_task_is_kengoros(tmp_path, command):
    """Another robot learns and steers on the reach task (its default); asking it for the wheel
    is refused by name before anything is written."""
    result = runner.invoke(
        app, ["--robot", str(OTHER_TOML), command, "--task", "wheel", "-o", str(tmp_path / "o")]
    )
    line = failed(result, "wheel task", "Kengoro", "'tern'", "--task reach")
    assert "Traceback" not in line
    assert not (tmp_path / "o").exists()


def _broken(tmp_path, case: str):
    """A robot file with one thing wrong, and what the error line must name."""
    if case == "missing joint":
        path = other_copy(
            tmp_path,
            (r'"elbow_bend",\n', '"elbow_hinge",\n'),
            (r'\["elbow_bend"\]', '["elbow_hinge"]'),
            (r'"elbow_bend"\]$', '"elbow_hinge"]'),
        )
        return path, ["arms.right.joints", "'elbow_hinge'"]
    if case == "group that does not span":
        path = other_copy(
            tmp_path,
            (
                r'^joints = \["girdle_lift", "girdle_swing"\]$',
                'joints = ["girdle_lift", "girdle_swing", "shoulder_twist"]',
            ),
            (r'"shoulder_flex", "shoulder_twist"\]', '"shoulder_flex"]'),
        )
        return path, ["groups.girdle", "does not span its joints"]
    if case == "muscle of another arm":
        path = kengoro_copy(
            tmp_path,
            (r'^  "left_biceps",$', '  "swapped",'),
            (r'^  "right_biceps",$', '  "left_biceps",'),
            (r'^  "swapped",$', '  "right_biceps",'),
        )
        return path, ["groups.left_arm.muscles", "'right_biceps' is a muscle of arm 'right'"]
    if case == "wrong type":
        return other_copy(tmp_path, (r"^ratio = 0.4$", 'ratio = "fast"')), ["rhythm.ratio"]
    if case == "unknown key":
        path = other_copy(tmp_path, (r'^hand_site = "grip"$', 'hand_site = "grip"\nhand = 1'))
        return path, ["arms.right.hand", "unknown key"]
    if case == "file missing":
        return tmp_path / "nowhere.toml", ["not found"]
    if case == "not TOML":
        path = tmp_path / "robot.toml"
        path.write_text("<mujoco model='oops'/>\n")
        return path, ["is not TOML", "line 1"]
    raise AssertionError(case)


CASES = [
    "missing joint",
    "group that does not span",
    "muscle of another arm",
    "wrong type",
    "unknown key",
    "file missing",
    "not TOML",
]


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize(
    "command", [["model", "info"], ["table1"], ["ik", "--input", "{t}", "-o", "{tmp}/r.json"]]
)
def test_a_bad_robot_file_is_refused_by_name(tmp_path, case, command):
    targets = tmp_path / "targets.json"
    targets.write_text(json.dumps({"targets": [{"arm": "right", "position": [0.3, -0.2, -0.1]}]}))
    path, expected = _broken(tmp_path, case)
    argv = [part.format(tmp=tmp_path, t=targets) for part in command]
    line = failed(runner.invoke(app, ["--robot", str(path), *argv]), str(path), *expected)
    assert "docs/robot.md" in line
    assert not (tmp_path / "r.json").exists()


def test_an_unknown_task_is_refused_naming_every_task(tmp_path):
    from bodyimage.robot.reach import TASKS

    result = runner.invoke(app, ["learn", "--task", "swim", "-o", str(tmp_path / "o")])
    line = failed(result, "unknown task 'swim'")
    assert all(task in line for task in TASKS)
    assert not (tmp_path / "o").exists()
