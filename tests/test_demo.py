"""End to end: `bodyimage demo --quick` writes the report, plots, video and metrics."""

import importlib.util
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.experiments.results import DemoResult
from bodyimage.formats import validate
from bodyimage.trace import read_trace, vector
from browser import CHECK_MEDIA, run_in_page
from selfimage_helpers import cache_dir

STEER_KEYS = {
    "seed",
    "severity",
    "calibration_error_deg",
    "body_image_learned_on",
    "body_image",
    "amplitude_deg",
    "cycles",
    "grip_lost",
    "grip_lost_at_s",
    "grip_lost_side",
    "wheel_angle_max_deg",
    "wheel_angle_min_deg",
    "tracking_rms_deg",
    "marker_wheel_angle_rms_error_deg",
    "hand_rim_distance_mm",
    "tension_min_N",
    "tension_max_N",
}


@pytest.fixture(scope="module")
def demo(tmp_path_factory, request):
    """One quick demo for the module's tests, recorded (beside its folder, demo.rrd): (its
    output folder, the command's result)."""
    out = tmp_path_factory.mktemp("demo") / "demo"
    options = ["-o", str(out), "--cache", str(cache_dir(request))]
    if importlib.util.find_spec("rerun") is not None:  # the rerun extra (`make` installs it)
        options += ["--record", str(RECORDING)]
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(out.parent)  # the recording's path relative to the working folder
        result = CliRunner().invoke(app, ["demo", "--quick", "--seed", "0", *options])
    return out, result


#: The demo's recording, beside its output folder (the working folder of :func:`demo`).
RECORDING = Path("demo.rrd")


def test_quick_demo_end_to_end(demo):
    out, result = demo
    tmp_path = out.parent
    assert result.exit_code == 0, result.output
    metrics = json.loads((out / "metrics.json").read_text())
    validate(metrics, "demo_metrics")
    assert set(metrics) == {"format_version", "before", "learning", "after"}
    # No absolute path in any output: the learned body image is named relative to after/.
    assert metrics["after"]["body_image"] == "../learning"
    for path in out.rglob("*"):
        if path.suffix in (".json", ".html", ".csv"):
            assert str(tmp_path) not in path.read_text(), path
    for run in ("before", "after"):
        trace = read_trace(out / run / metrics[run]["trace"])
        assert np.all(np.diff(trace["time_s"]) > 0)
        measured = trace["wheel_angle_measured_deg"]
        seen = np.isfinite(measured)
        assert 0 < seen.sum() < len(measured)  # the hub marker at the camera ticks only
        assert np.abs(measured[seen] - trace["wheel_angle_true_deg"][seen]).max() < 2.0
        assert set(np.unique(trace["grip_true.left"])) <= {0.0, 1.0}
        for side in ("left", "right"):  # the grip's load, within what a held hand holds
            holding = trace[f"grip_true.{side}"] > 0.5
            assert holding.any()
            assert trace[f"grip_rim_distance_true_mm.{side}"][holding].max() < 20.0
            assert 0.0 <= trace[f"grip_torque_true_Nm.{side}"][holding].min()
            assert trace[f"grip_opening_pull_true_N.{side}"][holding].max() < 25.0
            assert np.all(trace[f"grip_slip_true_mm.{side}"][holding] >= 0.0)
        _, estimated = vector(trace, "joint_estimated_rad")
        _, true = vector(trace, "joint_true_rad")
        learned = np.isfinite(estimated[0])
        assert learned.sum() == 14  # the muscle-driven joints: the body image's estimate
        assert np.degrees(np.abs(estimated - true)[:, learned]).max() < 30
    for run in ("before", "after"):
        m = metrics[run]
        assert STEER_KEYS <= set(m), STEER_KEYS - set(m)
        assert m["amplitude_deg"] == 10.0 and m["cycles"] == 1
        assert m["grip_squeeze_N"] == 25.0  # the default setting, recorded
        assert set(m["hand_rim_distance_mm"]) == {"left", "right"}
        # The wheel was turned both ways in either run (the hands hold in this quick form).
        assert m["wheel_angle_max_deg"] > 3 and m["wheel_angle_min_deg"] < -3
        assert m["marker_wheel_angle_rms_error_deg"] < 1.0
    assert metrics["before"]["body_image"] == "geometric"
    # Every metrics.json records the robot's severity; a learned image records where it was learned.
    assert metrics["before"]["severity"] == metrics["after"]["severity"] == 1.0
    assert metrics["learning"]["severity"] == 1.0
    # One calibration for all experiments of a seed: the learning plant's is the steering one's.
    calibration = metrics["before"]["calibration_error_deg"]
    assert metrics["learning"]["calibration_error_deg"] == calibration
    assert metrics["before"]["body_image_learned_on"] is None
    assert metrics["after"]["body_image_learned_on"]["seed"] == 0
    assert metrics["after"]["body_image_learned_on"]["severity"] == 1.0
    assert metrics["before"]["calibration_error_deg"] == metrics["after"]["calibration_error_deg"]
    assert metrics["learning"]["rounds"]
    # The typed result reads the saved document back whole, and each run's file is its part.
    result = DemoResult.from_json(metrics)
    assert result.to_json() == metrics
    assert json.loads((out / "before" / "metrics.json").read_text()) == metrics["before"]
    assert result.after.trace == "trace.csv" and result.learning.final is not None
    pngs = ("before/wheel_angle.png", "after/wheel_angle.png", "learning/learning_curve.png")
    for png in (*pngs, "identify_grasp.png"):
        img = cv2.imread(str(out / png))
        assert img is not None and img.std() > 5, png
    video = cv2.VideoCapture(str(out / "steering.mp4"))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) > 20
    page = (out / "report.html").read_text()
    for text in (
        "before/wheel_angle.png",
        "after/wheel_angle.png",
        "learning/learning_curve.png",
        "steering.mp4",
        "Table I",
        "a hand came off the wheel",
        "hand error: target to reached hand, median",
        "the camera cannot see the scapula",
        "identify_grasp.png",
        "picture holds: squeeze × severity (not this run)",
    ):
        assert text in page, text
    # Human names only: no raw metric key, no unit pasted onto a key.
    for raw in (
        "grip_lost",
        "hand_rim_distance_mm",
        "_rad [deg]",
        "tension_max_N",
        "format_version",
    ):
        assert raw not in page, raw


def test_demo_report_plays_in_chromium(demo):
    out, result = demo
    assert result.exit_code == 0, result.output
    seen = run_in_page((out / "report.html").as_uri(), CHECK_MEDIA)
    assert len(seen["images"]) == 4 and all(i["decoded"] for i in seen["images"]), seen
    (video,) = seen["videos"]
    assert video["error"] is None and video["played"] is True, video
    frames = int(cv2.VideoCapture(str(out / "steering.mp4")).get(cv2.CAP_PROP_FRAME_COUNT))
    assert video["duration"] == pytest.approx(frames / 10, abs=0.2)  # 10 frames a second
    assert video["ended"] and video["currentTime"] == pytest.approx(video["duration"], abs=0.05)
    table1 = json.loads((out / "table1.json").read_text())
    assert table1["rows"]


def test_a_second_demo_reuses_the_folder(demo):
    """What the demo wrote is what `bodyimage demo` takes for a previous demo's output, so that
    `make demo` runs again without --overwrite (and nothing else is taken for one)."""
    from bodyimage.experiments.demo import DEMO_OUTPUTS, holds_a_demo

    out, result = demo
    assert result.exit_code == 0, result.output
    assert {p.name for p in out.iterdir()} == DEMO_OUTPUTS
    assert holds_a_demo(out)


def test_the_demo_records_its_three_runs_and_its_report_links_the_recording(demo, robot):
    """`demo --record` logs the three runs into one recording, each under its prefix and each
    on its own plant's clock; the report links the file (relative to the report)."""
    rerun = pytest.importorskip("rerun")
    from bodyimage.experiments.demo import RECORDING_PARTS
    from bodyimage.experiments.rerun_recording import entity_paths

    out, result = demo
    assert result.exit_code == 0, result.output
    entities, timelines = set(), set()
    for chunk in rerun.chunk.RrdReader(out.parent / RECORDING).stream():
        entities.add(chunk.entity_path)
        timelines.update(chunk.timeline_names)
    assert timelines == {"sim_time"}
    for prefix, kind, _ in RECORDING_PARTS:
        expected = entity_paths(kind, robot, prefix)
        assert expected <= entities, expected - entities
    page = (out / "report.html").read_text()
    assert "href='../demo.rrd'" in page and "bodyimage view --recording" in page


def test_the_phase_diagram_the_report_ships_is_the_docs_one():
    """One figure in three places (studies/identify_grasp.py writes them all): the package's copy,
    which the demo's report shows, is the docs' (README, site) and the recorded result's."""
    from bodyimage.experiments.demo import PHASE_DIAGRAM

    root = Path(__file__).resolve().parents[1]
    shipped = PHASE_DIAGRAM.read_bytes()
    assert shipped == (root / "docs" / "identify_grasp.png").read_bytes()
    assert shipped == (root / "benchmarks" / "results" / "identify_grasp.png").read_bytes()
