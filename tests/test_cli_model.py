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
