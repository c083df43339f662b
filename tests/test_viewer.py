"""`bodyimage view`: without a display it says so and exits 2; the viewer paces to real time,
pauses, and stops when its window closes (a stand-in for MuJoCo's window)."""

from __future__ import annotations

import time

import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.sim import viewer as viewer_module
from bodyimage.sim.viewer import PlantViewer, ViewerClosed, display_available


def test_view_without_a_display_exits_2():
    result = CliRunner().invoke(
        app, ["view", "--seed", "0"], env={"DISPLAY": None, "WAYLAND_DISPLAY": None}
    )
    assert result.exit_code == 2
    said = " ".join(result.output.split())
    assert "no display" in said and "DISPLAY" in said


@pytest.mark.parametrize(
    ("environ", "platform", "ok"),
    [
        ({}, "linux", False),
        ({"DISPLAY": ":0"}, "linux", True),
        ({"WAYLAND_DISPLAY": "wayland-0"}, "linux", True),
        ({}, "darwin", True),
    ],
)
def test_display_available(environ, platform, ok):
    assert display_available(environ, platform) is ok


class FakePlant:
    def __init__(self):
        from bodyimage.robot.model import RobotModel, default_scene_path

        self.time = 0.0
        self.physics = (RobotModel(default_scene_path()).model, None)


class FakeHandle:
    def __init__(self):
        import types

        self.syncs, self.running = 0, True
        self.cam = types.SimpleNamespace(type=None, fixedcamid=-1)

    def lock(self):
        import contextlib

        return contextlib.nullcontext()

    def is_running(self):
        return self.running

    def sync(self):
        self.syncs += 1

    def close(self):
        self.running = False


@pytest.fixture()
def fake_viewer(monkeypatch):
    import mujoco.viewer

    handle = FakeHandle()
    monkeypatch.setattr(mujoco.viewer, "launch_passive", lambda *a, **k: handle)
    monkeypatch.setattr(viewer_module, "display_available", lambda: True)
    return handle


def test_viewer_paces_to_real_time_and_stops_when_closed(fake_viewer):
    plant = FakePlant()
    view = PlantViewer(plant, speed=2.0)
    start = time.monotonic()
    for _ in range(5):
        plant.time += 0.1  # 0.5 s simulated at twice real time: at least 0.25 s of wall clock
        view.show()
    assert time.monotonic() - start >= 0.24
    assert fake_viewer.syncs == 5
    assert fake_viewer.cam.fixedcamid >= 0  # starts from the scene's outside camera
    view.key_callback(32)  # space
    assert view.paused
    fake_viewer.running = False
    with pytest.raises(ViewerClosed):
        view.show()
