"""The reach task's tracking experiment (``bodyimage steer --task reach``), measured against the
simulator's truth (docs/architecture.md, "Tasks", "Reaching").

The robot takes its initial posture on the reach plant (no object in the hands: the person
places the arms by eye). Each hand's target starts at the hand's nominal pose at keyframe
``initial`` (the posture the encoders were calibrated at) and moves, its orientation kept: per
cycle along the body's y, then along its z (:attr:`ReachingConfig.axes`), each a sweep
0 → +A → 0 → −A → 0 with smooth ramps and holds, as the steering protocol turns the wheel.
At every control tick (50 Hz) the software turns the targets (body frame, known to it) into θ*
by the rhythm IK, the body image turns θ* into muscle lengths and servo angles (over the first
hold the lengths go smoothly from what the units hold to that command), and the slack guard
keeps every wire taut: open loop, sensors only (:class:`ReachSoftware`). The simulator's
hand pose (``sim.oracle.Oracle.hand_pose``) is read for the metrics and the trace only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bodyimage.control.controller import BodyImageController, MuscleCommand
from bodyimage.control.slack import SlackGuard
from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.experiments.recording import TraceRecorder
from bodyimage.experiments.results import ReachingResult
from bodyimage.io import atomic_write_json, relative_path
from bodyimage.loop import PostureSolver
from bodyimage.loop.interface import MuscleSensors, RobotInterface
from bodyimage.loop.targets import (
    PROTOCOL_HOLD_S,
    PROTOCOL_RAMP_S,
    protocol_duration,
    protocol_value,
)
from bodyimage.posture.target import HandTarget
from bodyimage.report.plots import plot_hand_tracking
from bodyimage.robot.model import RobotModel
from bodyimage.selfimage.body_image import BodyImage
from bodyimage.sim.oracle import Oracle
from bodyimage.sim.plant import Plant
from bodyimage.sim.severity import DEFAULT_SEVERITY, check_severity
from bodyimage.trace import TRACE_FILE, Trace, columns
from bodyimage.vision.estimator import JointAngleEstimator, MarkerLayout

#: The plot ``steer --task reach`` writes beside metrics.json.
HAND_ERROR_PLOT = "hand_error.png"
#: The body frame's axes a sweep can go along, and their unit vectors.
AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
#: What the body image can be inverted at (:attr:`ReachingConfig.tensions`).
TENSION_SOURCES = ("planned", "measured")


@dataclass(frozen=True)
class ReachingConfig:
    """Protocol settings.

    Attributes:
        amplitude_mm: how far each hand target moves from the initial hand pose, A, mm.
        axes: the body-frame axes swept in turn in each cycle (``x``, ``y``, ``z``).
        cycles: number of cycles (each: one 0 → +A → 0 → −A → 0 sweep per axis).
        ramp_s: duration of each ramp, s.
        hold_s: duration of each hold, s (also the hold at the initial pose first).
        control_dt: control period (IK, body image, commands), s.
        camera_dt: head-camera period for the hand poses vision measures (relative to the
            marker board; recorded, not used by the control), s (0: no camera).
        width, height: head-camera image size, px.
        severity: the simulated robot's severity (``sim.deform.DEFAULT_SEVERITY``; 0 = ideal).
        tensions: what the body image is inverted at each tick: ``planned`` (the holding
            tensions of the posture, as steering does) or ``measured`` (the load cells' last
            reading, as the learning run's refinements do).
    """

    amplitude_mm: float = 30.0
    axes: tuple[str, ...] = ("y", "z")
    cycles: int = 1
    ramp_s: float = PROTOCOL_RAMP_S
    hold_s: float = PROTOCOL_HOLD_S
    control_dt: float = 0.02
    camera_dt: float = 0.1
    width: int = 960
    height: int = 720
    severity: float = DEFAULT_SEVERITY
    tensions: str = "planned"

    def __post_init__(self) -> None:
        object.__setattr__(self, "severity", check_severity(self.severity))
        object.__setattr__(self, "axes", tuple(self.axes))
        if self.cycles < 1:
            raise InvalidInputError(f"cycles must be at least 1; got {self.cycles}.")
        if not 0 < self.amplitude_mm <= 200:
            raise InvalidInputError(f"amplitude must be in (0, 200] mm; got {self.amplitude_mm}.")
        if not self.axes or any(a not in AXES for a in self.axes):
            raise InvalidInputError(f"axes must be some of x, y, z; got {list(self.axes)}.")
        if self.tensions not in TENSION_SOURCES:
            raise UnknownNameError("tension source", self.tensions, TENSION_SOURCES)
        if self.ramp_s <= 0 or self.hold_s < 0 or self.control_dt <= 0 or self.camera_dt < 0:
            raise InvalidInputError("ramp_s and control_dt must be > 0, hold_s and camera_dt ≥ 0.")

    @property
    def duration(self) -> float:
        """Total protocol time, s (a hold at the initial pose first, then the cycles)."""
        return protocol_duration(self.ramp_s, self.hold_s, self.cycles * len(self.axes) * 4)


def target_offset(t: float, config: ReachingConfig) -> np.ndarray:
    """The hand targets' displacement from the initial hand pose at protocol time ``t`` (s):
    (3,) m, body frame (``loop.targets.protocol_value``, four segments an axis)."""
    segments = config.cycles * len(config.axes) * 4
    n, level = protocol_value(t, 1.0, config.ramp_s, config.hold_s, segments)
    if n < 0:
        return np.zeros(3)
    axis = config.axes[(n // 4) % len(config.axes)]
    return 1e-3 * config.amplitude_mm * level * np.array(AXES[axis])


def initial_hand_poses(robot: RobotModel) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each arm's nominal hand pose at keyframe ``initial``: (position m, rotation), body frame.
    The robot's software knows it from its model: the encoders were calibrated there."""
    q0 = robot.keyframe("initial")
    return {s: robot.site_pose(q0, robot.hand_site(s)) for s in robot.arms}


def reach_targets_at(
    start: dict[str, tuple[np.ndarray, np.ndarray]], t: float, config: ReachingConfig
) -> dict[str, HandTarget]:
    """Every arm's hand target (body frame) at protocol time ``t`` (s): its ``start`` pose moved
    by :func:`target_offset`, the orientation kept."""
    offset = target_offset(t, config)
    return {s: HandTarget.from_pose(s, pos + offset, rot) for s, (pos, rot) in start.items()}


class ReachSoftware:
    """The robot's software of the reach protocol: hand targets → θ* (rhythm IK) → muscle
    lengths and servo angles (body image; the lengths reached from the held ones over the first
    hold) → the slack guard. It reads the robot's sensors only
    (``loop.interface.RobotInterface``), never the simulator's truth.

    Args:
        robot: the nominal robot.
        body_image: the self-body image that turns θ* into commands.
        config: the protocol (its control period).
    """

    def __init__(self, robot: RobotModel, body_image: BodyImage, config: ReachingConfig):
        self.robot, self.config = robot, config
        self.posture = PostureSolver(robot)
        self.controller = BodyImageController(body_image, robot)
        self.guard = SlackGuard(len(robot.muscle_names))
        self.start = initial_hand_poses(robot)
        self.theta = robot.keyframe("initial")
        self.ik_failures = 0
        self.held: np.ndarray | None = None  # the measured lengths at the first tick, m
        self.estimator = JointAngleEstimator(
            robot,
            MarkerLayout.nominal(robot, "reach"),
            config.width,
            config.height,
            self.posture.rhythm,
        )

    def hands_seen(self, robot: RobotInterface) -> dict[str, np.ndarray | None]:
        """Each hand site's position (m, body frame) in a new head-camera frame of ``robot``,
        relative to the marker board (None: a marker it needs was not seen)."""
        frame = robot.camera_image(self.config.width, self.config.height)
        seen = self.estimator.observe(frame).hands
        return {
            side: None if hand.object_relative is None else hand.object_relative[:3, 3].copy()
            for side, hand in seen.items()
        }

    def _blend_in(self, lengths: np.ndarray, t: float, sensors: MuscleSensors) -> np.ndarray:
        """``lengths`` (m), reached from the lengths measured at the first tick in a smooth
        ramp over the first hold (``hold_s``; the target does not move then): the body image's
        first command differs from what the units hold after the initial posture, and a jump
        to it jerks the arm (Tern, seed 1, geometric image: a wire at its 300 N limit and the
        hand error from 99 to 186 mm within 0.1 s)."""
        if self.held is None:
            self.held = np.array(sensors.lengths, dtype=float)
        hold = self.config.hold_s
        frac = 1.0 if hold <= 0 else min(1.0, (t + self.config.control_dt) / hold)
        frac = 0.5 - 0.5 * np.cos(np.pi * frac)
        return self.held + frac * (np.asarray(lengths, dtype=float) - self.held)

    def tick(
        self, robot: RobotInterface, t: float, sensors: MuscleSensors
    ) -> tuple[dict[str, HandTarget], np.ndarray, np.ndarray, MuscleCommand]:
        """One control tick at protocol time ``t`` (s) with the last reading ``sensors``:
        command ``robot`` and let it run one control period. Returns (hand targets, θ* rad,
        commanded lengths m, the body image's command); an unreachable target holds the last
        θ* (counted in :attr:`ik_failures`)."""
        targets = reach_targets_at(self.start, t, self.config)
        theta = self.posture.solve(targets)
        if theta is None:
            self.ik_failures += 1
            theta = self.theta
        self.theta = theta
        measured = sensors.tensions if self.config.tensions == "measured" else None
        cmd = self.controller.command(theta, measured_tensions=measured)
        dt = self.config.control_dt
        lengths = self.guard.lengths(self._blend_in(cmd.lengths, t, sensors), sensors.tensions, dt)
        robot.command_lengths(lengths)
        robot.command_servos(cmd.servo_angles)
        robot.step(dt)
        return targets, theta, lengths, cmd


@dataclass
class ReachingTrace:
    """Time series of one run; ``table`` has every quantity at every control tick
    (docs/formats.md, "Traces"), ``time_s`` and ``hand_error_mm`` (per arm, true hand to its
    target) are for the plots, ``marker_error_mm`` (per arm, vision's hand position against
    the true one, at the camera ticks where it saw the hand) for the metrics."""

    table: Trace = field(default_factory=Trace)
    time_s: list[float] = field(default_factory=list)
    hand_error_mm: dict[str, list[float]] = field(default_factory=dict)
    orientation_error_deg: dict[str, list[float]] = field(default_factory=dict)
    marker_error_mm: dict[str, list[float]] = field(default_factory=dict)


@dataclass
class _ReachTally:
    """What the protocol measures as it runs (the simulator's truth, for the metrics only)."""

    learned: np.ndarray
    joint_error: list[np.ndarray] = field(default_factory=list)  # learned joints, rad
    tensions_min: float = np.inf
    tensions_max: float = -np.inf
    saturated: bool = False

    def add(self, t: float, sensors: MuscleSensors, theta: np.ndarray, q_true: np.ndarray):
        """One control tick at protocol time ``t`` (s)."""
        if t > 1.0:  # the first second: the slack guard takes up what the start left slack
            self.tensions_min = min(self.tensions_min, float(sensors.tensions.min()))
        self.tensions_max = max(self.tensions_max, float(sensors.tensions.max()))
        self.saturated |= bool(sensors.saturated.any())
        self.joint_error.append(q_true[self.learned] - theta[self.learned])


def _hand_columns(
    targets: dict[str, HandTarget],
    rotations: dict[str, np.ndarray],
    seen: dict[str, np.ndarray | None] | None,
    oracle: Oracle,
    trace: ReachingTrace,
) -> dict[str, float | None]:
    """The trace's hand columns of one tick, per arm: target, vision's (``seen``, m; None: no
    frame this tick) and true position m, position error mm, orientation error deg against
    the targets' ``rotations``; the errors also appended to ``trace``'s lists."""
    row: dict[str, float | None] = {}
    for side, target in targets.items():
        pos, rot = oracle.hand_pose(side)
        error = 1000.0 * float(np.linalg.norm(pos - target.position))
        cos = (np.trace(rotations[side].T @ rot) - 1.0) / 2.0
        angle = float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
        trace.hand_error_mm.setdefault(side, []).append(error)
        trace.orientation_error_deg.setdefault(side, []).append(angle)
        trace.marker_error_mm.setdefault(side, [])
        measured = None if seen is None else seen.get(side)
        if measured is not None:
            trace.marker_error_mm[side].append(1000.0 * float(np.linalg.norm(measured - pos)))
        xyz = [f"{side}_{a}" for a in "xyz"]
        row.update(columns("hand_target_m", xyz, target.position))
        if measured is None:
            row.update(dict.fromkeys((f"hand_measured_m.{n}" for n in xyz), None))
        else:
            row.update(columns("hand_measured_m", xyz, measured))
        row.update(columns("hand_true_m", xyz, pos))
        row[f"hand_error_true_mm.{side}"] = error
        row[f"hand_orientation_error_true_deg.{side}"] = angle
    return row


def run_reaching(
    seed: int,
    body_image: BodyImage,
    config: ReachingConfig = ReachingConfig(),
    body_image_name: str = "geometric",
    progress: Callable[[int, int, str], None] | None = None,
) -> tuple[ReachingResult, ReachingTrace]:
    """Run the reach protocol on seed ``seed`` with ``body_image``; return (result, trace).

    Args:
        seed: which simulated robot.
        body_image: the self-body image that turns θ* into commands; its robot is the nominal
            robot of the run (any robot description).
        config: protocol.
        body_image_name: how the metrics name the body image (``geometric`` or a path).
        progress: called with (ticks done, ticks in all, message).
    """
    robot = body_image.robot
    plant = Plant(seed, severity=config.severity, wheel="none", robot=robot, task="reach")
    plant.initial_posture()
    oracle = Oracle(plant)
    software = ReachSoftware(robot, body_image, config)
    trace, tally = ReachingTrace(), _ReachTally(robot.qpos_index(robot.learned_joint_names))
    record = TraceRecorder(robot, body_image)
    ticks = int(round(config.duration / config.control_dt))
    sensors = plant.sensors()
    t0 = plant.time
    rotations = {side: rot for side, (_, rot) in software.start.items()}
    every = 0 if config.camera_dt == 0 else max(1, round(config.camera_dt / config.control_dt))
    for k in range(ticks):
        t = k * config.control_dt
        targets, theta, lengths, cmd = software.tick(plant, t, sensors)
        sensors = plant.sensors()
        seen = software.hands_seen(plant) if every and k % every == 0 else None
        tally.add(t, sensors, theta, oracle.qpos_nominal_order())  # truth: metrics only
        trace.time_s.append(plant.time - t0)
        hands = _hand_columns(targets, rotations, seen, oracle, trace)
        row = {"time_s": plant.time - t0, **hands}
        trace.table.append(record.row(row, lengths, cmd.servo_angles, sensors, theta, oracle))
        if progress is not None:
            offset = 1000.0 * target_offset(t, config)
            progress(k + 1, ticks, f"target {offset[1]:+.0f} y {offset[2]:+.0f} z mm")
    calibration = oracle.calibration_error()
    plant.close()
    return _reach_result(
        seed, body_image, body_image_name, config, calibration, tally, trace, software
    ), trace


def _stats(values: list[float]) -> dict[str, float]:
    """``{"median", "rms", "max"}`` of ``values``."""
    a = np.asarray(values, dtype=float)
    return {
        "median": float(np.median(a)),
        "rms": float(np.sqrt(np.mean(a**2))),
        "max": float(np.max(a)),
    }


def _reach_result(
    seed: int,
    body_image: BodyImage,
    body_image_name: str,
    config: ReachingConfig,
    calibration: dict[str, float],
    tally: _ReachTally,
    trace: ReachingTrace,
    software: ReachSoftware,
) -> ReachingResult:
    """The run's metrics from what it measured."""
    errors = trace.hand_error_mm
    every = [e for side in errors for e in errors[side]]
    joint = np.concatenate(tally.joint_error)
    return ReachingResult(
        robot=body_image.robot.name,
        seed=seed,
        severity=config.severity,
        body_image=body_image_name,
        body_image_learned_on=body_image.info.get("learned_on"),
        calibration_error_deg={k: float(np.degrees(v)) for k, v in calibration.items()},
        amplitude_mm=config.amplitude_mm,
        axes=tuple(config.axes),
        cycles=config.cycles,
        duration_s=config.duration,
        camera_dt=config.camera_dt,
        tensions=config.tensions,
        hand_error_mm=_stats(every),
        hand_error_mm_by_arm={side: _stats(errors[side]) for side in errors},
        hand_orientation_error_deg_by_arm={
            side: _stats(v) for side, v in trace.orientation_error_deg.items()
        },
        joint_error_deg_rms=float(np.degrees(np.sqrt(np.mean(joint**2)))),
        marker_hand_error_mm_by_arm={
            side: _stats(v) if v else None for side, v in trace.marker_error_mm.items()
        },
        ik_failures=software.ik_failures,
        tension_min_N=tally.tensions_min,
        tension_max_N=tally.tensions_max,
        tension_saturated=tally.saturated,
    )


def reach_and_record(
    seed: int,
    image: BodyImage,
    name: str | Path,
    config: ReachingConfig,
    folder: Path,
    progress: Callable[[int, int, str], None] | None = None,
) -> tuple[ReachingResult, ReachingTrace]:
    """One reaching run: metrics.json, trace.csv and hand_error.png in ``folder``. ``name`` is
    ``geometric`` or the body image's folder (recorded relative to ``folder``)."""
    folder = Path(folder)
    if name != "geometric":
        name = relative_path(Path(name), folder)
    result, trace = run_reaching(seed, image, config, str(name), progress)
    result = result.with_trace(TRACE_FILE)
    folder.mkdir(parents=True, exist_ok=True)
    trace.table.write(folder / TRACE_FILE)
    atomic_write_json(folder / "metrics.json", result.to_json())
    which = "geometric" if name == "geometric" else "learned"
    plot_hand_tracking(
        trace.time_s,
        _displacements(trace, "hand_target_m"),
        _displacements(trace, "hand_true_m"),
        trace.hand_error_mm,
        _displacements(trace, "hand_measured_m"),
        folder / HAND_ERROR_PLOT,
        title=f"Reaching, {result.robot}, seed {seed}, {which} body image",
    )
    return result, trace


def _displacements(trace: ReachingTrace, quantity: str) -> dict[str, list[float]]:
    """``quantity``'s (a position column of the trace, m) displacement from its first target
    position along each body-frame axis, mm, per ``{side} {axis}`` (NaN for an empty cell)."""
    rows = trace.table.rows
    out: dict[str, list[float]] = {}
    for side in trace.hand_error_mm:
        for axis in "xyz":
            start = rows[0][f"hand_target_m.{side}_{axis}"]
            cells = [row[f"{quantity}.{side}_{axis}"] for row in rows]
            out[f"{side} {axis}"] = [np.nan if c is None else 1000.0 * (c - start) for c in cells]
    return out
