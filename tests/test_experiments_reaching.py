"""The reach task's tracking experiment (``steer --task reach``, docs/architecture.md, "Tasks",
"Reaching") on the second robot, Tern: the target's sweep, the command line end to end, the
refusal of the wheel's options, and the truth boundary (the commands never depend on the
simulator's truth)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.experiments.reaching import (
    HAND_ERROR_PLOT,
    ReachingConfig,
    ReachSoftware,
    reach_targets_at,
    run_reaching,
    target_offset,
)
from bodyimage.experiments.results import ReachingResult
from bodyimage.formats import validate
from bodyimage.robot.model import RobotModel
from bodyimage.selfimage.pretrain import PretrainConfig, pretrain
from bodyimage.trace import read_trace
from cli_helpers import failed
from robot_files import OTHER_TOML
from selfimage_helpers import cache_dir
from test_loop import FakeRobot

runner = CliRunner()
#: A short protocol (5 s): every segment of the sweep, in seconds of simulated time.
SHORT = {"ramp_s": 0.4, "hold_s": 0.2}


@pytest.fixture(scope="module")
def tern() -> RobotModel:
    return RobotModel.from_file(OTHER_TOML)


@pytest.fixture(scope="module")
def geometric(tern, request):
    """Tern's geometric body image, the one ``steer --body-image geometric`` uses (cached)."""
    return pretrain(tern, PretrainConfig.for_robot(tern), cache_dir(request))[0]


def test_the_target_sweeps_each_axis_and_comes_back():
    cfg = ReachingConfig(amplitude_mm=20, cycles=1, ramp_s=1.0, hold_s=0.5)
    seg = cfg.ramp_s + cfg.hold_s
    at = lambda t: 1000.0 * target_offset(t, cfg)  # noqa: E731
    assert cfg.duration == pytest.approx(0.5 + 8 * seg)
    np.testing.assert_allclose(at(0.0), 0.0)
    np.testing.assert_allclose(at(cfg.hold_s + seg - 0.1), [0.0, 20.0, 0.0])  # +A along y
    np.testing.assert_allclose(at(cfg.hold_s + 3 * seg - 0.1), [0.0, -20.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(at(cfg.hold_s + 5 * seg - 0.1), [0.0, 0.0, 20.0], atol=1e-9)
    np.testing.assert_allclose(at(cfg.hold_s + 7 * seg - 0.1), [0.0, 0.0, -20.0], atol=1e-9)
    np.testing.assert_allclose(at(cfg.duration + 1.0), 0.0)
    path = np.array([at(t) for t in np.arange(0.0, cfg.duration, 0.01)])
    assert np.abs(np.diff(path, axis=0)).max() < 0.5  # smooth ramps, mm per 10 ms


def test_the_targets_move_the_initial_hand_pose(tern):
    cfg = ReachingConfig(**SHORT)
    q0 = tern.keyframe("initial")
    pos, rot = tern.site_pose(q0, tern.hand_site("right"))
    start = {"right": (pos, rot)}
    t = cfg.hold_s + cfg.ramp_s  # holding +A along y
    (target,) = reach_targets_at(start, t, cfg).values()
    np.testing.assert_allclose(target.position - pos, [0.0, 0.03, 0.0], atol=1e-12)
    assert target.side == "right" and target.quaternion is not None


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"cycles": 0}, "cycles"),
        ({"amplitude_mm": 0}, "amplitude"),
        ({"amplitude_mm": 500}, "amplitude"),
        ({"axes": ("y", "w")}, "axes"),
        ({"axes": ()}, "axes"),
        ({"ramp_s": 0}, "ramp_s"),
        ({"camera_dt": -0.1}, "camera_dt"),
        ({"severity": 9}, "Severity"),
    ],
)
def test_bad_protocols(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        ReachingConfig(**kwargs)


def test_an_unknown_tension_source_is_refused():
    with pytest.raises(UnknownNameError, match="measured, planned"):
        ReachingConfig(tensions="guessed")


def test_the_software_commands_through_the_interface_only(tern, geometric):
    """The control tick runs on a robot of NumPy alone (the interface's methods and no other):
    it reads no simulator."""
    fake = FakeRobot(tern.model.ntendon)
    software = ReachSoftware(tern, geometric, ReachingConfig(**SHORT))
    sensors = fake.sensors()
    for k in range(3):
        targets, theta, lengths, cmd = software.tick(fake, 0.5 + 0.02 * k, sensors)
        sensors = fake.sensors()
    assert fake.calls[1:] == ["lengths", "servos", "step 0.0200", "sensors"] * 3
    assert set(targets) == {"right"} and software.ik_failures == 0
    assert lengths.shape == (tern.model.ntendon,) and cmd.servo_angles.shape == (2,)


def test_the_commands_do_not_depend_on_the_truth(tern, geometric, monkeypatch):
    """The same run with an oracle that lies (a hand 1 m off, joints 0.3 rad off) commands the
    same muscle lengths and servo angles bit for bit, and vision sees the same hands: the
    truth reaches the metrics only."""
    from bodyimage.sim.oracle import Oracle

    cfg = ReachingConfig(
        amplitude_mm=20, axes=("z",), ramp_s=0.3, hold_s=0.1, width=480, height=360
    )
    honest, honest_trace = run_reaching(3, geometric, cfg)
    hand, qpos = Oracle.hand_pose, Oracle.qpos_nominal_order
    monkeypatch.setattr(Oracle, "hand_pose", lambda o, s: (hand(o, s)[0] + 1.0, hand(o, s)[1]))
    monkeypatch.setattr(Oracle, "qpos_nominal_order", lambda o: qpos(o) + 0.3)
    lied, lied_trace = run_reaching(3, geometric, cfg)
    commanded = [
        n
        for n in honest_trace.table.names
        if n.startswith(
            ("length_commanded_m.", "servo_commanded_rad.", "joint_target_rad.", "hand_measured_m.")
        )
    ]
    for a, b in zip(honest_trace.table.rows, lied_trace.table.rows, strict=True):
        assert [a[n] for n in commanded] == [b[n] for n in commanded]
    assert lied.hand_error_mm["median"] > honest.hand_error_mm["median"] + 500.0


def test_steer_reach_on_tern_writes_its_files_and_metrics(
    tmp_path, geometric, monkeypatch, request
):
    """``--robot tern.toml steer --task reach`` end to end (a short protocol): metrics.json in
    its schema, trace.csv with the hand's columns at every tick, the hand-error plot, and the
    one-line summary."""
    import bodyimage.cli as cli

    config = cli._steer_config
    monkeypatch.setattr(cli, "_steer_config", lambda *a: replace(config(*a), **SHORT))
    out = tmp_path / "reach"
    argv = ["--robot", str(OTHER_TOML), "steer", "--task", "reach", "--seed", "2"]
    argv += ["--amplitude-mm", "25", "--cache", str(cache_dir(request)), "-o", str(out)]
    result = runner.invoke(app, argv)
    assert result.exit_code == 0, result.output
    assert "hand error" in result.output and "mm median" in result.output
    assert {p.name for p in out.iterdir()} == {"metrics.json", "trace.csv", HAND_ERROR_PLOT}
    doc = json.loads((out / "metrics.json").read_text())
    validate(doc, "reach_metrics")
    assert ReachingResult.from_json(doc).to_json() == doc
    assert (doc["task"], doc["robot"], doc["body_image"], doc["trace"]) == (
        "reach",
        "tern",
        "geometric",
        "trace.csv",
    )
    assert doc["amplitude_mm"] == 25.0 and doc["axes"] == ["y", "z"] and doc["ik_failures"] == 0
    assert set(doc["hand_error_mm_by_arm"]) == {"right"}
    assert 0.0 < doc["hand_error_mm"]["median"] <= doc["hand_error_mm"]["max"]
    trace = read_trace(out / "trace.csv")
    ticks = int(round(doc["duration_s"] / 0.02))
    assert len(trace["time_s"]) == ticks
    np.testing.assert_allclose(trace["time_s"][[0, -1]], [0.02, doc["duration_s"]], atol=1e-9)
    # Vision measured the hand at every fifth tick (10 Hz), to a few mm of the truth.
    seen = ~np.isnan(trace["hand_measured_m.right_x"])
    assert seen[::5].all() and not seen[1::5].any()
    assert doc["camera_dt"] == 0.1 and doc["marker_hand_error_mm_by_arm"]["right"]["median"] < 10.0
    error = trace["hand_error_true_mm.right"]
    assert np.median(error) == pytest.approx(doc["hand_error_mm"]["median"], rel=1e-6)
    assert np.ptp(trace["hand_target_m.right_z"]) == pytest.approx(0.05, abs=1e-6)  # ±25 mm


@pytest.mark.parametrize(
    "robot, argv, named",
    [
        ("tern", ["--amplitude-deg", "5"], "--amplitude-deg"),
        ("tern", ["--grip-squeeze", "10"], "--grip-squeeze"),
        ("kengoro", ["--task", "reach", "--amplitude-deg", "5"], "--amplitude-deg"),
        ("kengoro", ["--amplitude-mm", "20"], "--amplitude-mm"),
    ],
)
def test_the_other_tasks_options_are_refused_first(tmp_path, robot, argv, named):
    out = tmp_path / "o"
    where = ["--robot", str(OTHER_TOML)] if robot == "tern" else []
    result = runner.invoke(app, [*where, "steer", *argv, "-o", str(out)])
    task = "reach task" if named == "--amplitude-mm" else "wheel task"
    failed(result, named, task)
    assert not out.exists()


@pytest.mark.parametrize("amplitude", ["0", "500", "nan"])
def test_an_amplitude_the_protocol_cannot_take_is_refused_first(tmp_path, amplitude):
    out = tmp_path / "o"
    argv = ["--robot", str(OTHER_TOML), "steer", "--amplitude-mm", amplitude, "-o", str(out)]
    failed(runner.invoke(app, argv), "amplitude", "mm")
    assert not out.exists()
