"""Rerun recordings of runs (`--record FILE.rrd`, `bodyimage view --recording FILE`): read back
with Rerun's own reader, served by Rerun's bundled web viewer to headless Chromium, and absent,
with Rerun never imported, from runs without them (docs/architecture.md, "Recordings")."""

from __future__ import annotations

import base64
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.experiments.rerun_recording import entity_paths
from bodyimage.robot.model import RobotModel
from bodyimage.trace import read_trace
from browser import SOFTWARE_WEBGL, RerunWebViewer, rerun_viewer_state, run_in_page
from cli_helpers import failed
from conftest import SMALLEST_RUN
from selfimage_helpers import cache_dir

rerun = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def read_recording(path: Path) -> tuple[set[str], set[str], dict[str, np.ndarray]]:
    """A recording's entity paths, timelines and, per entity, its ``sim_time`` values (s)."""
    entities, timelines, times = set(), set(), {}
    for chunk in RrdReader(path).stream():
        entities.add(chunk.entity_path)
        timelines.update(chunk.timeline_names)
        if "sim_time" in chunk.timeline_names:
            batch = chunk.to_record_batch()
            column = batch.column(batch.schema.names.index("sim_time")).to_numpy()
            seconds = column.astype("timedelta64[ns]").astype(np.int64) / 1e9
            times[chunk.entity_path] = np.concatenate([times.get(chunk.entity_path, []), seconds])
    return entities, timelines, times


@pytest.fixture(scope="module")
def recorded_learning(tmp_path_factory, request) -> tuple[Path, Path]:
    """The smallest learning run of the command line, recorded: (its folder, its recording)."""
    work = tmp_path_factory.mktemp("recorded")
    out, record = work / "run", work / "learning.rrd"
    options = ["--cache", str(cache_dir(request)), "-o", str(out), "--record", str(record)]
    result = CliRunner().invoke(app, [*SMALLEST_RUN, *options])
    assert result.exit_code == 0, result.output
    assert f"wrote {record}" in result.output
    return out, record


def test_a_learning_recording_holds_every_entity_on_the_simulators_clock(
    recorded_learning, robot
):
    out, record = recorded_learning
    entities, timelines, times = read_recording(record)
    assert entity_paths("learning", robot) <= entities, entity_paths("learning", robot) - entities
    assert timelines == {"sim_time"}  # the robot's time only: Rerun's wall clock is off
    # Logged at the plant's times: within the run's trace (one row a posture, at its end).
    trace = read_trace(out / "trace.csv")
    for entity in ("/truth/robot/muscles", "/robot/camera/image", "/robot/tension_N"):
        assert 0 < times[entity].min() <= times[entity].max() <= trace["time_s"].max()
    assert not list(record.parent.glob(".*.tmp"))  # written through a temporary, renamed


def test_a_recorded_run_ends_as_one_without_a_recording(recorded_learning, smallest_learning_run):
    """The recorder reads nothing the run would not and draws no random number."""
    out, _ = recorded_learning
    for name in ("metrics.json", "trace.csv", "teacher_data.npz", "body_image.pt"):
        assert (out / name).read_bytes() == (smallest_learning_run / name).read_bytes(), name


def test_a_steering_recording_holds_the_wheel_the_grip_and_the_camera(tmp_path, request):
    from bodyimage.experiments.demo import demo_configs
    from bodyimage.experiments.rerun_recording import recorders
    from bodyimage.experiments.steering import run_steering
    from bodyimage.report.rerun import RecordingFile
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    robot = RobotModel()
    image, _ = pretrain(robot, PretrainConfig.for_robot(robot), cache_dir(request))
    config = replace(demo_configs(quick=True)[1], ramp_s=0.3, hold_s=0.1)
    plain, _ = run_steering(0, image, config)
    path = tmp_path / "steer.rrd"
    with RecordingFile(path, "steering") as recording:
        watch = recorders(recording, robot, [("", "steering", "steering")])
        recorded, trace = run_steering(0, image, config, observers=watch)
    assert recorded == plain
    entities, timelines, times = read_recording(path)
    assert entity_paths("steering", robot) <= entities, entity_paths("steering", robot) - entities
    assert timelines == {"sim_time"}
    ticks = times["/truth/wheel_angle_deg"]
    assert len(ticks) == len(trace.time_s)  # every control tick, 20 ms apart on the plant's clock
    assert np.allclose(np.diff(ticks), config.control_dt)
    assert len(times["/robot/camera/image"]) == len(trace.camera_time_s)  # every frame
    assert len(RrdReader(path).blueprints()) == 1  # the default layout


def test_the_web_viewer_loads_the_recording(recorded_learning, tmp_path, robot):
    """Rerun's bundled web viewer (the SDK's own program) serves the recording to headless
    Chromium, which starts it without a crash and holds every entity."""
    _, record = recorded_learning
    console: list = []
    with RerunWebViewer(record) as viewer:
        seen = run_in_page(
            viewer.url,
            rerun_viewer_state(),
            timeout=200,
            flags=SOFTWARE_WEBGL,
            screenshot=tmp_path / "viewer.png",
            console=console,
        )
    errors = [text for level, text in console if level in ("error", "exception")]
    assert seen["started"] and seen["canvas"] and not seen["panicked"], (seen["panic"], errors)
    assert not errors, errors
    loaded = tmp_path / "loaded.rrd"
    loaded.write_bytes(base64.b64decode(seen["recording"]))
    entities, _, _ = read_recording(loaded)
    assert entity_paths("learning", robot) <= entities, entity_paths("learning", robot) - entities
    assert (tmp_path / "viewer.png").stat().st_size > 20_000  # a drawn page, not a blank one


def _python(script: str, timeout: float) -> subprocess.CompletedProcess:
    """``script`` run by this Python in a process of its own (its output captured as text)."""
    return subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=timeout, check=False
    )


def test_runs_without_a_recording_never_import_rerun(tmp_path, request):
    """A learning run of the command line, in a process of its own: Rerun is not loaded."""
    script = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from bodyimage.cli import app\n"
        f"r = CliRunner().invoke(app, {[*SMALLEST_RUN, '--cache', str(cache_dir(request))]!r}"
        f" + ['-o', {str(tmp_path / 'run')!r}])\n"
        "assert r.exit_code == 0, r.output\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rerun', 'rerun_bindings')))\n"
    )
    done = _python(script, timeout=600)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"
    assert (tmp_path / "run" / "metrics.json").is_file()


def test_record_without_rerun_names_the_extra(tmp_path):
    """Where the Rerun SDK is missing, --record is refused in one line before any work."""
    script = (
        "import sys\n"
        "sys.modules['rerun'] = None  # as if not installed: importing it raises ImportError\n"
        "from typer.testing import CliRunner\n"
        "from bodyimage.cli import app\n"
        f"r = CliRunner().invoke(app, ['learn', '-o', {str(tmp_path / 'run')!r}, "
        f"'--record', {str(tmp_path / 'run.rrd')!r}])\n"
        "print(r.exit_code)\n"
        "print(r.stderr)\n"
    )
    done = _python(script, timeout=300)
    status, line = done.stdout.strip().splitlines()[:2]
    assert status == "2", done.stdout
    assert "pip install 'bodyimage[rerun]'" in line and "Traceback" not in done.stdout
    assert not (tmp_path / "run").exists() and not (tmp_path / "run.rrd").exists()


def test_record_refuses_a_bad_path_before_any_work(tmp_path):
    runner = CliRunner()
    for command in ("learn", "steer", "demo"):
        out = tmp_path / command
        result = runner.invoke(app, [command, "-o", str(out), "--record", str(tmp_path / "a.txt")])
        failed(result, "a.txt", "must end in .rrd")
        old = tmp_path / "old.rrd"
        old.write_bytes(b"RRF2")
        result = runner.invoke(app, [command, "-o", str(out), "--record", str(old)])
        failed(result, "old.rrd", "exists")
        assert not out.exists()


def test_a_failed_run_leaves_no_recording(tmp_path):
    from bodyimage.report.rerun import RecordingFile

    path = tmp_path / "new" / "run.rrd"
    with pytest.raises(RuntimeError), RecordingFile(path) as recording:
        recording.set_time(1.5)
        recording.stream.log("x", rerun.Scalars(1.0))
        raise RuntimeError("the run failed")
    assert not path.exists() and not (tmp_path / "new").exists()  # nor the folder made for it
    old = tmp_path / "old.rrd"
    with RecordingFile(old) as recording:
        recording.stream.log("x", rerun.Scalars(1.0))
    before = old.read_bytes()
    with pytest.raises(RuntimeError), RecordingFile(old):
        raise RuntimeError("the run failed")
    assert old.read_bytes() == before and not list(tmp_path.glob(".*.tmp"))


def test_view_recording_refuses_what_it_cannot_open(tmp_path, monkeypatch):
    runner = CliRunner()
    failed(runner.invoke(app, ["view", "--recording", str(tmp_path / "none.rrd")]), "none.rrd")
    bad = tmp_path / "bad.rrd"
    bad.write_text("not a recording")
    failed(runner.invoke(app, ["view", "--recording", str(bad)]), "not a Rerun recording")
    good = tmp_path / "good.rrd"
    good.write_bytes(b"RRF2" + bytes(60))
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    failed(runner.invoke(app, ["view", "--recording", str(good)]), "no display", "--web-viewer")


def test_the_viewer_command_is_the_sdks_own_program():
    """`bodyimage view --recording` runs the `rerun` program of the Rerun SDK's package."""
    from bodyimage.report.rerun import rerun_viewer_command

    command = rerun_viewer_command(Path("x.rrd"))
    assert command[1:] == ["-m", "rerun_cli", "x.rrd"]
    done = subprocess.run(
        [*command[:3], "--version"], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 0 and rerun.__version__.split("+")[0] in done.stdout


def test_the_formats_page_lists_every_entity():
    page = (ROOT / "docs" / "formats.md").read_text()
    from bodyimage.experiments.rerun_recording import LEARNING_ENTITIES, STEERING_ENTITIES

    for name in {*LEARNING_ENTITIES, *STEERING_ENTITIES, "truth/events"}:
        assert f"`{name}`" in page, name


def test_the_readme_shows_a_recording_and_stays_short():
    import cv2

    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 250
    assert "](docs/recording.png)" in readme and "--record" in readme
    picture = cv2.imread(str(ROOT / "docs" / "recording.png"))
    assert picture is not None and picture.shape[1] >= 1200 and picture.std() > 20


def test_the_oracle_draws_the_scene_as_the_simulator_has_it():
    """The scene a recording draws is the simulator's: each muscle's drawn path is as long as
    MuJoCo's tendon (to 0.1 mm), each marker's square has the marker's side, the rim its
    radius."""
    from bodyimage.robot.markers import HAND_MARKER_SIZE, HUB_MARKER_SIZE
    from bodyimage.sim.oracle import Oracle
    from bodyimage.sim.plant import Plant

    plant = Plant(0, wheel="mounted")
    plant.step(0.01)
    oracle = Oracle(plant)
    paths = oracle.muscle_paths()
    drawn = [np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in paths]
    # Kengoro's muscles are straight; drawn and MuJoCo's lengths agree to 0.02 mm here.
    assert np.allclose(drawn, oracle.path_lengths(), rtol=0, atol=1e-4)
    for name in oracle.marker_names():
        corners = oracle.marker_corners(name)
        sides = np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1)
        size = HUB_MARKER_SIZE if name == "object" else HAND_MARKER_SIZE
        assert np.allclose(sides, size), name
    rim = oracle.rim()
    assert np.allclose(np.linalg.norm(rim - rim[:-1].mean(axis=0), axis=1), 0.185, atol=1e-3)
    assert oracle.bones().shape[1:] == (2, 3)
    plant.close()


def test_record_refuses_the_reach_task(tmp_path):
    """The recorder draws the wheel task's scene: a reach task's run is refused before any work."""
    other = str(ROOT / "tests" / "data" / "other_robot" / "other.toml")
    for command in ("learn", "steer"):
        out = tmp_path / command
        argv = ["--robot", other, command, "-o", str(out), "--record", str(tmp_path / "r.rrd")]
        failed(CliRunner().invoke(app, argv), "--record records the wheel task")
        assert not out.exists()
