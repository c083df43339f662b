"""The project's main job, end to end: the paper's experiment on one simulated robot.

Pretrain the body image on the geometric model; steer with it (the paper: the hands come off);
learn the self-body image online from vision with the wheel removed; steer again with the learned
image; write ``report.html`` with the metrics side by side, the wheel-angle plots, the learning
curve and Table I, and a video of both runs from an outside camera.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import replace
from pathlib import Path

import numpy as np

from bodyimage.experiments.learning import LearningConfig, LearningRun
from bodyimage.experiments.results import DemoResult, SteeringResult
from bodyimage.experiments.steering import (
    SteeringConfig,
    SteeringObserver,
    SteeringTrace,
    run_steering,
)
from bodyimage.io import atomic_write_bytes, atomic_write_json, relative_path
from bodyimage.posture.ik import HandIK
from bodyimage.posture.rhythm import RhythmIK
from bodyimage.posture.table1 import table1
from bodyimage.report.html import write_report
from bodyimage.report.plots import plot_wheel_angle
from bodyimage.report.video import VideoRecorder
from bodyimage.robot.model import RobotModel, robot_or_default
from bodyimage.selfimage.body_image import BodyImage
from bodyimage.selfimage.pretrain import PretrainConfig, pretrain
from bodyimage.sim.severity import DEFAULT_SEVERITY
from bodyimage.sim.squeeze import FINGER_SQUEEZE
from bodyimage.trace import TRACE_FILE

VIDEO_SIZE = (640, 480)
#: What the learning curve's two lines mean (docs/experiments.md, "What these numbers say").
LEARNING_CURVE_NOTE = (
    "The hand error (distance from each hand target to where the hand got, median over "
    "evaluation targets) falls as the body image learns. The joint error (the robot's true "
    "muscle-driven joint angles against the targets θ*, RMS) does not: the teacher, vision, "
    "sees the hand only, and the scapula angles it reports are the rhythm's, not the robot's "
    "(the camera cannot see the scapula), so learning corrects the hand through other joints."
)

Progress = Callable[[str, int, int, str], None]


def demo_configs(
    quick: bool, severity: float = DEFAULT_SEVERITY, grip_squeeze: float = FINGER_SQUEEZE
) -> tuple[LearningConfig, SteeringConfig]:
    """Learning and steering settings of the full demo, or of its quick form (for tests), for
    a robot of ``severity`` whose hands squeeze the rim with ``grip_squeeze`` N."""
    learning = LearningConfig(severity=severity, grip_squeeze=grip_squeeze)
    steering = SteeringConfig(severity=severity, grip_squeeze=grip_squeeze)
    if quick:
        learning = replace(
            learning, postures=24, postures_per_round=12, eval_postures=6, width=640, height=480
        )
        steering = replace(steering, ramp_s=0.6, hold_s=0.3, width=640, height=480)
    return learning, steering


def steer_and_record(
    seed: int,
    image: BodyImage,
    name: str | Path,
    config: SteeringConfig,
    folder: Path,
    video: VideoRecorder | None,
    progress: Callable[[int, int, str], None] | None = None,
    observers: Sequence[SteeringObserver] = (),
) -> tuple[SteeringResult, SteeringTrace]:
    """One steering run: metrics.json, trace.csv and wheel_angle.png in ``folder``, frames into
    ``video``. ``name`` is ``geometric`` or the body image's folder (recorded relative to
    ``folder``); ``observers``: the run's :class:`SteeringObserver` hooks (a recorder)."""
    callback = None
    if video is not None:
        which = "geometric" if name == "geometric" else "learned"
        start: list[float] = []

        def callback(plant) -> None:
            start.append(start[0] if start else plant.time)
            caption = (
                f"seed {seed}, severity {config.severity:g}, {which} body image, "
                f"t = {plant.time - start[0]:4.1f} s"
            )
            video.add(plant.observer_image(*VIDEO_SIZE), caption)

    folder = Path(folder)
    if name != "geometric":
        name = relative_path(Path(name), folder)
    result, trace = run_steering(seed, image, config, name, callback, progress, observers)
    result = result.with_trace(TRACE_FILE)
    folder.mkdir(parents=True, exist_ok=True)
    trace.table.write(folder / TRACE_FILE)
    atomic_write_json(folder / "metrics.json", result.to_json())
    lost = result.grip_lost
    plot_wheel_angle(
        trace.camera_time_s,
        _at(trace, trace.target_deg),
        _at(trace, trace.true_deg),
        trace.measured_deg,
        folder / "wheel_angle.png",
        title=f"Steering, seed {seed}, {'geometric' if name == 'geometric' else 'learned'} "
        "body image",
        grip_lost=[] if lost is None else [(lost.side, lost.at_s)],
    )
    return result, trace


def _at(trace: SteeringTrace, series: list[float]) -> list[float]:
    """``series`` (sampled at every control tick) at the camera ticks."""
    return list(np.interp(trace.camera_time_s, trace.time_s, series))


#: What ``bodyimage demo`` writes in its output folder (:func:`run_demo`); table1.json comes first,
#: before anything else is written there.
DEMO_OUTPUTS = frozenset(
    {
        "table1.json", "steering.mp4", "before", "learning", "after", "metrics.json",
        "report.html", "identify_grasp.png",
    }
)  # fmt: skip


def holds_a_demo(folder: Path) -> bool:
    """Whether ``folder`` holds a previous demo's output and nothing else (the temporary files
    of a run that was killed aside, and its Rerun recordings, ``.rrd``), which the demo replaces
    without ``--overwrite``."""
    try:
        with os.scandir(folder) as entries:
            names = {entry.name for entry in entries}
    except (OSError, ValueError):
        return False
    temporary = {n for n in names if n.startswith(".") and n.endswith((".tmp", ".partial.mp4"))}
    recordings = {n for n in names if n.endswith(".rrd")}
    return "table1.json" in names and names - temporary - recordings <= DEMO_OUTPUTS


def run_demo(
    seed: int,
    output: str | Path,
    quick: bool = False,
    cache_dir: str | Path | None = None,
    progress: Progress | None = None,
    severity: float = DEFAULT_SEVERITY,
    robot: RobotModel | None = None,
    grip_squeeze: float = FINGER_SQUEEZE,
    record: str | Path | None = None,
) -> DemoResult:
    """Run the whole demo; returns its result (also metrics.json).
    ``robot``: the nominal robot (default Kengoro, the only one the plant is built for);
    ``grip_squeeze``: the hands' squeeze on the rim, N (``sim.squeeze.GRIP_SQUEEZE_RANGE``);
    ``record``: a Rerun recording (``.rrd``) of the three runs, under the entity paths of
    :data:`RECORDING_PARTS` (``experiments.rerun_recording``), linked from the report."""
    learning_cfg, steering_cfg = demo_configs(quick, severity, grip_squeeze)  # checks first
    robot = robot_or_default(robot).require_kengoro("The demo")
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda stage, done, total, msg: None)

    say("pretraining on the geometric model", 0, 1, "")
    geometric, _ = pretrain(robot, PretrainConfig.for_robot(robot), cache_dir)
    say("pretraining on the geometric model", 1, 1, "done")
    t1 = table1(RhythmIK(HandIK(robot)))
    atomic_write_json(out / "table1.json", t1)

    video = VideoRecorder(out / "steering.mp4", fps=1.0 / steering_cfg.camera_dt, size=VIDEO_SIZE)
    with ExitStack() as stack:
        stack.enter_context(video)
        watch = _recorders(stack, record, robot, f"bodyimage demo, seed {seed}")
        before, _ = steer_and_record(
            seed,
            geometric,
            "geometric",
            steering_cfg,
            out / "before",
            video,
            lambda d, n, m: say("steering, geometric body image", d, n, m),
            watch[:1],
        )
        learning = LearningRun(
            seed,
            out / "learning",
            learning_cfg,
            cache_dir=cache_dir,
            progress=lambda d, n, m: say("learning from vision", d, n, m),
            robot=robot,
            observers=watch[1:2],
        ).run()
        learned = BodyImage.load(out / "learning", robot)
        after, _ = steer_and_record(
            seed,
            learned,
            out / "learning",
            steering_cfg,
            out / "after",
            video,
            lambda d, n, m: say("steering, learned body image", d, n, m),
            watch[2:],
        )
    result = DemoResult(before, learning, after)
    atomic_write_json(out / "metrics.json", result.to_json())
    link = None if record is None else relative_path(Path(record), out)
    _write_demo_report(out, seed, severity, quick, result, learning_cfg, steering_cfg, t1, link)
    return result


#: The demo's three runs in its recording, in order: (entity path prefix, kind, title).
RECORDING_PARTS = (
    ("steering_geometric/", "steering", "steering, geometric body image"),
    ("learning/", "learning", "learning from vision"),
    ("steering_learned/", "steering", "steering, learned body image"),
)


def _recorders(stack: ExitStack, record: str | Path | None, robot: RobotModel, name: str) -> list:
    """One recorder per run of the demo (:data:`RECORDING_PARTS`) into the recording
    ``record``, opened on ``stack``; none without a recording (Rerun is not imported)."""
    if record is None:
        return []
    from bodyimage.experiments.rerun_recording import recorders
    from bodyimage.report.rerun import RecordingFile

    recording = stack.enter_context(RecordingFile(record, name))
    return recorders(recording, robot, RECORDING_PARTS)


#: The identification's phase diagram, shipped with the package (``studies/identify_grasp.py``
#: writes it and its copies).
PHASE_DIAGRAM = Path(__file__).resolve().parents[1] / "report" / "assets" / "identify_grasp.png"
PHASE_DIAGRAM_NOTE = (
    "The share of robots that lost the wheel, with the geometric and with the learned body "
    "image, over the hands' squeeze and the severity, on ten identification robots "
    "(studies/identify_grasp.py, docs/experiments.md). The paper saw the hands come off with "
    "the geometric image: that happens at about 8 N (marked), where the learned image loses "
    "the wheel too; the demo's default is 25 N (--grip-squeeze)."
)


def _phase_diagram(out: Path) -> str:
    """Copy the phase diagram beside the report; its path relative to the report."""
    atomic_write_bytes(out / PHASE_DIAGRAM.name, PHASE_DIAGRAM.read_bytes())
    return PHASE_DIAGRAM.name


def _write_demo_report(
    out: Path,
    seed: int,
    severity: float,
    quick: bool,
    result: DemoResult,
    learning_cfg: LearningConfig,
    steering_cfg: SteeringConfig,
    t1: dict,
    recording: str | None = None,
) -> None:
    """``report.html`` in ``out``: the summary in words, both runs' metrics, the wheel-angle
    plots, the learning curve, Table I ``t1``, the video and the link to the Rerun recording
    (``recording``, relative to ``out``; None: none), all from the demo's files."""
    before, learning, after = result.before, result.learning, result.after
    summary = (
        f"Seed {seed}, severity {severity:g}. Geometric body image: {before.in_words()}. "
        f"Learned body image ({learning_cfg.postures} postures, hand error "
        f"{learning.geometric.hand_error_mm_median:.1f} -> "
        f"{learning.final.hand_error_mm_median:.1f} mm): {after.in_words()}. "
        f"Target ±{steering_cfg.amplitude_deg:g} deg."
    )
    write_report(
        out / "report.html",
        f"bodyimage demo, seed {seed}" + (" (quick)" if quick else ""),
        summary,
        {"geometric body image": before.to_json(), "learned body image": after.to_json()},
        {
            "Wheel angle with the geometric body image": "before/wheel_angle.png",
            "Wheel angle with the learned body image": "after/wheel_angle.png",
            "Learning curve": ("learning/learning_curve.png", LEARNING_CURVE_NOTE),
            "Where the paper's picture holds: squeeze × severity (not this run)": (
                _phase_diagram(out),
                PHASE_DIAGRAM_NOTE,
            ),
        },
        table1=t1,
        videos={
            "Both runs from an outside camera (geometric body image, then learned)": (
                "steering.mp4"
            )
        },
        links={
            "The three runs in 3-D (a Rerun recording)": (
                recording,
                "Open it with `bodyimage view --recording FILE` (or Rerun's viewer): the robot, "
                "its muscles coloured by tension, the wheel, the markers, the head camera's "
                "frames, the hands' poses and the time series, on the simulator's clock.",
            )
        }
        if recording
        else None,
        tables={
            "Learning (evaluation targets the learning never sees)": (
                {
                    "before learning (geometric)": learning.geometric.to_json(),
                    "after learning": learning.final.to_json(),
                },
                LEARNING_CURVE_NOTE,
            )
        },
    )
