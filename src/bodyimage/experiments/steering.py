"""The steering-wheel experiment (paper §V), measured against the simulator's truth.

Initial-posture procedure, hands gripping at 9 and 3 o'clock; per cycle the target wheel angle
goes 0 → +A → 0 → −A → 0 (ramps and holds). At every control tick (50 Hz) the hand targets are
where each hand grips the rim — seen once by the head camera relative to the hub marker — turned
with the wheel to the target angle; the rhythm IK gives θ*, the body image turns θ* into muscle
lengths, and the slack guard keeps every wire taut. The wheel angle is measured from the hub
marker (10 Hz, as in the paper's figure), which also closes a slow integral loop on the target
angle against the wheel's resistance. That is the robot's software, ``loop.steering``
(``WheelSteering``, against the robot interface); this module runs it on the simulated robot
and measures it with the simulator's truth (the wheel angle, the grips), for the metrics only.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.experiments.recording import TraceRecorder
from bodyimage.experiments.results import GripLoss, SteeringResult
from bodyimage.loop import PostureSolver
from bodyimage.loop.steering import (  # noqa: F401  (grip_poses, hand_targets: public here too)
    SteeringLoop,
    WheelSteering,
    grip_poses,
    hand_targets,
)
from bodyimage.loop.targets import (
    PROTOCOL_HOLD_S,
    PROTOCOL_RAMP_S,
    protocol_duration,
    protocol_value,
)
from bodyimage.posture.target import HandTarget
from bodyimage.selfimage.body_image import BodyImage
from bodyimage.sim.oracle import Oracle
from bodyimage.sim.plant import Plant
from bodyimage.sim.severity import DEFAULT_SEVERITY, check_severity
from bodyimage.sim.squeeze import FINGER_SQUEEZE, check_squeeze
from bodyimage.trace import Trace


@dataclass(frozen=True)
class SteeringConfig:
    """Protocol settings.

    Attributes:
        amplitude_deg: wheel-angle amplitude A, deg.
        cycles: number of 0 → +A → 0 → −A → 0 cycles.
        ramp_s: duration of each ramp, s.
        hold_s: duration of each hold, s.
        control_dt: control period (IK, body image, commands), s.
        camera_dt: head-camera period for the hub-marker angle, s.
        width, height: head-camera image size, px.
        angle_gain: integral gain of the outer loop on the marker-measured wheel angle, 1/s
            (0 turns it off). The arms are compliant (end-point stiffness ~1 N/mm through the
            wires) and the wheel resists, so without it the wheel lags the target.
        max_correction_deg: anti-windup limit of that loop's correction, deg.
        severity: the simulated robot's severity (``sim.deform.DEFAULT_SEVERITY``; 0 = ideal).
        grip_squeeze: the hands' squeeze on the rim, N (``sim.squeeze.GRIP_SQUEEZE_RANGE``): an
            operator's setting of the finger motors, not a property of the robot.
    """

    amplitude_deg: float = 10.0
    cycles: int = 1
    ramp_s: float = PROTOCOL_RAMP_S
    hold_s: float = PROTOCOL_HOLD_S
    control_dt: float = 0.02
    camera_dt: float = 0.1
    width: int = 960
    height: int = 720
    angle_gain: float = 2.0
    max_correction_deg: float = 6.0
    severity: float = DEFAULT_SEVERITY
    grip_squeeze: float = FINGER_SQUEEZE

    def __post_init__(self) -> None:
        object.__setattr__(self, "severity", check_severity(self.severity))
        check_squeeze(self.grip_squeeze)  # in the finger motor's range
        if self.cycles < 1:
            raise InvalidInputError(f"cycles must be at least 1; got {self.cycles}.")
        if not 0 < self.amplitude_deg <= 90:
            raise InvalidInputError(f"amplitude must be in (0, 90] deg; got {self.amplitude_deg}.")
        if self.ramp_s <= 0 or self.hold_s < 0 or self.control_dt <= 0 or self.camera_dt <= 0:
            raise InvalidInputError("ramp_s, control_dt, camera_dt must be > 0 and hold_s ≥ 0.")

    @property
    def duration(self) -> float:
        """Total protocol time, s (a hold at 0 first, then the cycles)."""
        return protocol_duration(self.ramp_s, self.hold_s, self.cycles * 4)


def target_angle(t: float, config: SteeringConfig) -> float:
    """Target wheel angle (rad) at protocol time ``t`` (s) (``loop.targets.protocol_value``)."""
    amplitude = np.radians(config.amplitude_deg)
    return protocol_value(t, amplitude, config.ramp_s, config.hold_s, config.cycles * 4)[1]


@dataclass
class SteeringTrace:
    """Time series of one run (deg for angles); ``table`` has every quantity at every control
    tick (docs/formats.md, "Traces"), the lists the wheel angles for the plots."""

    table: Trace = field(default_factory=Trace)
    time_s: list[float] = field(default_factory=list)
    target_deg: list[float] = field(default_factory=list)
    true_deg: list[float] = field(default_factory=list)
    camera_time_s: list[float] = field(default_factory=list)
    measured_deg: list[float | None] = field(default_factory=list)
    true_at_camera_deg: list[float] = field(default_factory=list)


@dataclass
class _Tally:
    """What the protocol measures as it runs (the simulator's truth, for the metrics only)."""

    sides: tuple[str, ...]
    rim_mm: dict[str, list[float]] = field(default_factory=dict)  # hand to rim, while gripping
    peak_force: dict[str, float] = field(default_factory=dict)  # grip force (N)
    peak_pull: dict[str, float] = field(default_factory=dict)  # along the opening direction (N)
    tensions_min: float = np.inf
    tensions_max: float = -np.inf
    saturated: bool = False
    both_gripping: list[bool] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.rim_mm = {s: [] for s in self.sides}
        self.peak_force = dict.fromkeys(self.sides, 0.0)
        self.peak_pull = dict.fromkeys(self.sides, 0.0)

    def add(self, t: float, sensors, grips: dict, oracle: Oracle) -> None:
        """One control tick at protocol time ``t`` (s)."""
        if t > 1.0:  # the first second: the slack guard takes up what the start left slack
            self.tensions_min = min(self.tensions_min, float(sensors.tensions.min()))
        self.tensions_max = max(self.tensions_max, float(sensors.tensions.max()))
        self.saturated |= bool(sensors.saturated.any())
        self.both_gripping.append(all(grips[s]["gripping"] for s in self.sides))
        for s in self.sides:
            if grips[s]["gripping"]:
                self.rim_mm[s].append(1000.0 * oracle.hand_rim_distance(s))
                self.peak_force[s] = max(self.peak_force[s], float(grips[s]["force_N"]))
                self.peak_pull[s] = max(self.peak_pull[s], float(grips[s]["opening_pull_N"]))


def _set_up(seed: int, robot, body_image: BodyImage, config: SteeringConfig):
    """The robot after the initial posture on the mounted wheel, and its steering software
    (whose first frame sets the wheel's zero and where each hand grips)."""
    plant = Plant(
        seed,
        severity=config.severity,
        wheel="mounted",
        robot=robot,
        grip_squeeze=config.grip_squeeze,
    )
    plant.initial_posture()
    settings = SteeringLoop(
        control_dt=config.control_dt,
        camera_every=max(1, int(round(config.camera_dt / config.control_dt))),
        angle_gain=config.angle_gain,
        max_correction=float(np.radians(config.max_correction_deg)),
        width=config.width,
        height=config.height,
    )
    software = WheelSteering(robot, body_image, PostureSolver(robot), settings, plant)
    return plant, software


@dataclass(frozen=True)
class SteeringTick:
    """One control tick of a steering run, for observers (:class:`SteeringObserver`).

    Attributes:
        time_s: the plant's clock after the tick, s.
        target_angle: the protocol's wheel angle φ(t), rad.
        measured_angle: the wheel angle from the hub marker, rad (None: no frame this tick, or
            the marker not seen).
        targets: the hand targets commanded (body frame), per side.
        theta: the target posture θ*, full nominal qpos, rad.
        sensors: the plant's reading after the tick.
        body_image: the body image that commands.
        image: this tick's head-camera frame (RGB; None: no frame this tick).
        detections: its marker detections (``vision.detection.Detections``; None without one).
        oracle: the simulator's truth (grip, wheel, hands): for metrics and views marked as
            truth only.
    """

    time_s: float
    target_angle: float
    measured_angle: float | None
    targets: dict[str, HandTarget]
    theta: np.ndarray
    sensors: object
    body_image: BodyImage
    image: np.ndarray | None
    detections: object
    oracle: Oracle


class SteeringObserver:
    """Public hook into :func:`run_steering` (as :class:`~bodyimage.experiments.learning.
    LearningObserver` is into learning): ``tick`` is called after every control tick. A hook
    that raises stops the run; it must not command the plant."""

    def tick(self, event: SteeringTick) -> None:
        """One control tick ended."""


def run_steering(
    seed: int,
    body_image: BodyImage,
    config: SteeringConfig = SteeringConfig(),
    body_image_name: str = "geometric",
    frame_callback: Callable[[Plant], None] | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    observers: Sequence[SteeringObserver] = (),
) -> tuple[SteeringResult, SteeringTrace]:
    """Run the protocol on seed ``seed`` with ``body_image``; return (result, trace).

    Args:
        seed: which simulated robot.
        body_image: the self-body image that turns θ* into commands; its robot is the nominal
            robot of the run (Kengoro: the plant's).
        config: protocol.
        body_image_name: how the metrics name the body image (``geometric`` or a path).
        frame_callback: called with the plant at every camera tick (for a video).
        progress: called with (ticks done, ticks in all, message).
        observers: :class:`SteeringObserver` hooks, called in order after every tick.
    """
    robot = body_image.robot.require_kengoro("Steering")
    sides = robot.arms
    plant, software = _set_up(seed, robot, body_image, config)
    oracle = Oracle(plant)
    trace, tally = SteeringTrace(), _Tally(sides)
    ticks = int(round(config.duration / config.control_dt))
    record = TraceRecorder(robot, body_image)
    for k in range(ticks):
        t = k * config.control_dt
        phi = target_angle(t, config)
        step = software.tick(plant, k, phi)
        sensors, measured = step.sensors, step.measured_angle
        grips = oracle.grip_state()
        tally.add(t, sensors, grips, oracle)
        trace.time_s.append(plant.time)
        trace.target_deg.append(float(np.degrees(phi)))
        trace.true_deg.append(float(np.degrees(oracle.wheel_angle())))
        if step.image is not None:
            trace.camera_time_s.append(plant.time)
            trace.measured_deg.append(None if measured is None else float(np.degrees(measured)))
            trace.true_at_camera_deg.append(trace.true_deg[-1])
            if frame_callback is not None:
                frame_callback(plant)
        row = _wheel_and_grip_columns(plant.time, trace, measured, grips, sides)
        cmd = step.command
        trace.table.append(
            record.row(row, step.lengths, cmd.servo_angles, sensors, step.theta, oracle)
        )
        seen = (plant.time, phi, measured, step.targets, step.theta, sensors, body_image)
        _notify(observers, *seen, step.image, step.detections, oracle)
        if progress is not None:
            progress(k + 1, ticks, f"target {np.degrees(phi):+.1f} deg")
    grips = oracle.grip_state()
    plant.close()
    t0 = trace.time_s[0] - config.control_dt
    seen_grips = {s: software.grips_at_zero[s] is not None for s in sides}
    calibration = oracle.calibration_error()
    result = _result(
        seed, body_image, body_image_name, config, (calibration, seen_grips), tally, trace,
        grips, t0,
    )  # fmt: skip
    _shift_times(trace, t0)
    return result, trace


def _notify(observers: Sequence[SteeringObserver], *fields) -> None:
    """Tell ``observers`` of a tick: ``fields`` are a :class:`SteeringTick`'s, in order."""
    if observers:
        event = SteeringTick(*fields)
        for observer in observers:
            observer.tick(event)


def _wheel_and_grip_columns(
    time_s: float,
    trace: SteeringTrace,
    measured: float | None,
    grips: dict,
    sides: tuple[str, ...],
) -> dict[str, float | None]:
    """The trace's wheel-angle columns (deg) of the tick just recorded in ``trace`` at plant
    time ``time_s`` (s), with the hub marker's ``measured`` angle (rad, None: not measured this
    tick), and each side's true grip columns (N, N m, mm) from ``grips``."""
    row = {
        "time_s": time_s,
        "wheel_angle_target_deg": trace.target_deg[-1],
        "wheel_angle_measured_deg": None if measured is None else float(np.degrees(measured)),
        "wheel_angle_true_deg": trace.true_deg[-1],
    }
    for side in sides:
        row[f"grip_true.{side}"] = float(grips[side]["gripping"])
        row[f"grip_force_true_N.{side}"] = float(grips[side]["force_N"])
        row[f"grip_torque_true_Nm.{side}"] = float(grips[side]["torque_Nm"])
        row[f"grip_opening_pull_true_N.{side}"] = float(grips[side]["opening_pull_N"])
        row[f"grip_slip_true_mm.{side}"] = 1000.0 * float(grips[side]["slip_m"])
        row[f"grip_rim_distance_true_mm.{side}"] = 1000.0 * float(grips[side]["rim_distance_m"])
    return row


def _shift_times(trace: SteeringTrace, t0: float) -> None:
    """Make the trace's times (s) count from the protocol's start, plant time ``t0``."""
    trace.time_s = [t - t0 for t in trace.time_s]
    trace.camera_time_s = [t - t0 for t in trace.camera_time_s]
    for row in trace.table.rows:
        row["time_s"] -= t0


def _result(
    seed: int,
    body_image: BodyImage,
    body_image_name: str,
    config: SteeringConfig,
    set_up: tuple[dict[str, float], dict[str, bool]],
    tally: _Tally,
    trace: SteeringTrace,
    grips: dict,
    t0: float,
) -> SteeringResult:
    """The run's metrics from what it measured; times from the protocol's start ``t0`` (s).
    ``set_up``: the calibration error (rad, truth) and which hands' grips vision saw."""
    sides = tally.sides
    calibration, seen_grips = set_up
    lost = [(s, grips[s]["lost_at_s"]) for s in sides if grips[s]["lost_at_s"] is not None]
    lost.sort(key=lambda x: x[1])
    grip_mask = np.array(tally.both_gripping)
    err = np.array(trace.true_deg) - np.array(trace.target_deg)
    marker_err = [
        m - tr
        for m, tr in zip(trace.measured_deg, trace.true_at_camera_deg, strict=True)
        if m is not None
    ]
    rim = tally.rim_mm
    return SteeringResult(
        seed=seed,
        severity=config.severity,
        body_image=body_image_name,
        # Which robot the body image was learned on (None: the geometric model).
        body_image_learned_on=body_image.info.get("learned_on"),
        calibration_error_deg={
            k: float(np.degrees(v)) for k, v in calibration.items()
        },
        amplitude_deg=config.amplitude_deg,
        cycles=config.cycles,
        grip_lost=None if not lost else GripLoss(lost[0][0], float(lost[0][1] - t0)),
        grip_squeeze_N=config.grip_squeeze,
        wheel_angle_max_deg=float(np.max(trace.true_deg)),
        wheel_angle_min_deg=float(np.min(trace.true_deg)),
        tracking_rms_deg=float(np.sqrt(np.mean(err[grip_mask] ** 2))) if grip_mask.any() else None,
        marker_wheel_angle_rms_error_deg=float(np.sqrt(np.mean(np.square(marker_err))))
        if marker_err
        else None,
        hand_rim_distance_mm={
            s: {"mean": float(np.mean(rim[s])), "max": float(np.max(rim[s]))}
            if rim[s]
            else {"mean": None, "max": None}
            for s in sides
        },
        tension_min_N=tally.tensions_min,
        tension_max_N=tally.tensions_max,
        tension_saturated=tally.saturated,
        grip_peak_force_N=tally.peak_force,
        # Against the finger's squeeze (sim.hand.FINGER_SQUEEZE, 25 N), which a larger pull
        # overcomes: how close each hand came to being pulled open.
        grip_peak_opening_pull_N=tally.peak_pull,
        grip_from_vision=seen_grips,
    )
