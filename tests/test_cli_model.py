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
