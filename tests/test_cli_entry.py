"""The command's entry points: ``--version`` and ``python -m bodyimage``."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from typer.testing import CliRunner

import bodyimage
from bodyimage.cli import app
from bodyimage.report.render import offscreen_backend


def test_version_option_prints_the_package_version():
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.output.strip() == f"bodyimage {bodyimage.__version__}"


def test_python_dash_m_runs_the_command():
    done = subprocess.run(
        [sys.executable, "-m", "bodyimage", "--help"], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert "learn" in done.stdout and "steer" in done.stdout and "demo" in done.stdout


def test_importing_bodyimage_sets_no_gl_backend():
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    code = (
        "import os, bodyimage, bodyimage.sim.plant, bodyimage.report.render, bodyimage.cli;"
        "print(os.environ.get('MUJOCO_GL'))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "None"


@pytest.mark.parametrize(
    ("environ", "platform", "backend"),
    [
        ({}, "linux", "egl"),
        ({"DISPLAY": ":0"}, "linux", None),
        ({"WAYLAND_DISPLAY": "wayland-0"}, "linux", None),
        ({"MUJOCO_GL": "osmesa"}, "linux", None),
        ({}, "darwin", None),
        ({}, "win32", None),
    ],
)
def test_the_command_picks_egl_only_on_linux_without_a_display(environ, platform, backend):
    assert offscreen_backend(environ, platform) == backend


def test_the_command_renders_without_a_display_or_a_backend_chosen(tmp_path):
    """MuJoCo picks its GL backend when it is first imported: the command must choose one before
    anything imports mujoco (importing bodyimage.cli does not)."""
    env = {
        k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")
    }
    code = "import sys, bodyimage.cli; print('mujoco' in sys.modules)"
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env
    )
    assert done.returncode == 0 and done.stdout.strip() == "False", (done.stdout, done.stderr)
    if sys.platform != "linux":
        return
    args = ["model", "render", "-o", str(tmp_path), "--width", "64", "--height", "48"]
    command = [sys.executable, "-m", "bodyimage", *args]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "initial_head_camera.png").stat().st_size > 100


def test_the_command_sets_egl_when_unset_without_a_display():
    env = {
        k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")
    }
    code = (
        "import os, sys; from bodyimage.cli import app; sys.argv = ['bodyimage', 'model', 'info'];"
        "\ntry:\n    app()\nexcept SystemExit:\n    pass\nprint(os.environ.get('MUJOCO_GL'))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == ("egl" if sys.platform == "linux" else "None")
