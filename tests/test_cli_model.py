"""The `bodyimage model` commands as a user runs them."""

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from bodyimage.cli import app

runner = CliRunner()


@pytest.mark.parametrize("args", [[], ["model"], ["model", "info"], ["model", "render"]])
def test_every_command_has_help(args):
    result = runner.invoke(app, [*args, "--help"])
    assert result.exit_code == 0, result.output
    assert "Usage" in result.output


def test_model_info_lists_joints_muscles_groups_and_masses():
    result = runner.invoke(app, ["model", "info"], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    for text in (
        "left_scapula_roll",
        "right_wrist_pitch",
        "left_trapezius_lower_2",
        "right_supraspinatus",
        "left_arm",
        "right_scapula",
        "mass (kg)",
    ):
        assert text in result.output


@pytest.mark.parametrize("columns", ["40", "80"])
def test_model_info_shows_full_names_at_any_width(columns):
    from bodyimage.robot.model import RobotModel

    result = runner.invoke(app, ["model", "info"], env={"COLUMNS": columns})
    assert result.exit_code == 0, result.output
    assert "…" not in result.output
    robot = RobotModel()
    lines = result.output.splitlines()
    for name in (*robot.joint_names, *robot.muscle_names):
        assert any(f" {name} " in line for line in lines), name
    # Each joint's row keeps its numbers: min, max, home, initial and the drive.
    row = next(line for line in lines if " left_scapula_pitch " in line)
    assert "-20" in row and "25" in row and "muscles" in row


def test_model_info_json():
    import json

    from bodyimage.formats import validate
    from bodyimage.robot.model import RobotModel

    result = runner.invoke(app, ["model", "info", "--json"])
    assert result.exit_code == 0, result.output
    info = json.loads(result.output)
    validate(info, "model_info")
    robot = RobotModel()
    assert [j["name"] for j in info["joints"]] == list(robot.joint_names)
    assert info["total_mass_kg"] == pytest.approx(robot.total_mass)
    wrist = next(j for j in info["joints"] if j["name"] == "left_wrist_pitch")
    assert wrist["drive"] == "servo" and wrist["min_deg"] < 0 < wrist["max_deg"]
    muscles = [m for g in info["groups"] for m in g["muscles"]]
    assert sorted(muscles) == sorted(robot.muscle_names)


def test_model_info_shows_the_robot_its_frames_and_tensions():
    """Issue 30: the tables left out what the JSON has (name, body frame, camera, tensions)."""
    from bodyimage.robot.model import RobotModel

    robot = RobotModel()
    result = runner.invoke(app, ["model", "info"], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()

    def row(label):
        found = [line for line in lines if f" {label} " in line]
        assert found, (label, result.output[:2000])
        return found[0]

    assert robot.name in row("robot")
    assert str(robot.description.source) in row("description")
    assert robot.body_frame in row("body frame")
    assert robot.head_camera in row("head camera")
    assert "ratio A = 0.3704" in row("rhythm")
    low, high = robot.working_tensions
    assert f"{low:g}" in row("working tensions (N)") and f"{high:g}" in row("working tensions (N)")
    low, high = robot.holding_tensions
    assert f"{low:g}" in row("holding tensions (N)") and f"{high:g}" in row("holding tensions (N)")
    assert "37.50" in row("total mass (kg)")


def test_model_info_json_has_no_binary_noise():
    """Degrees converted from radians are written to 1e-9 deg, masses and inertias to 12
    significant digits: 30 degrees is 30.0, not 29.999999999999996."""
    import json

    from bodyimage.formats import validate

    result = runner.invoke(app, ["model", "info", "--json"])
    assert result.exit_code == 0, result.output
    assert "99999999" not in result.output and "00000000" not in result.output
    info = json.loads(result.output)
    validate(info, "model_info")
    roll = next(j for j in info["joints"] if j["name"] == "left_scapula_roll")
    assert roll["max_deg"] == 30.0
    assert info["total_mass_kg"] == 37.5
    for joint in info["joints"]:
        for key in ("min_deg", "max_deg", "home_deg", "initial_deg"):
            assert joint[key] == round(joint[key], 9), (joint["name"], key)
    for body in info["bodies"]:
        for value in (body["mass_kg"], *body["inertia_diag_kg_m2"]):
            assert value == float(f"{value:.12g}"), body["name"]


def test_model_info_reports_a_missing_model_file(tmp_path):
    result = runner.invoke(app, ["model", "info", "--model", str(tmp_path / "nope.xml")])
    assert result.exit_code == 2
    assert "not found" in result.output


def test_model_render_writes_both_views(tmp_path):
    result = runner.invoke(
        app, ["model", "render", "-o", str(tmp_path), "--width", "320", "--height", "240"]
    )
    assert result.exit_code == 0, result.output
    for cam in ("head_camera", "outside"):
        img = cv2.imread(str(tmp_path / f"initial_{cam}.png"))
        assert img is not None and img.shape == (240, 320, 3)
        assert img.std() > 10  # a real picture, not a blank frame
    # The head camera looks down at the hands: the bone-white forearms fill part of its view.
    head = cv2.imread(str(tmp_path / "initial_head_camera.png"))
    assert np.mean(head.min(axis=2) > 180) > 0.02


def test_model_render_rejects_an_unknown_keyframe(tmp_path):
    result = runner.invoke(app, ["model", "render", "-o", str(tmp_path), "--keyframe", "nap"])
    assert result.exit_code == 2
    assert "keyframe 'nap'" in result.output
