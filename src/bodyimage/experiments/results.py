"""What the experiments return: frozen records with one ``to_json`` each.

``run_steering`` gives a :class:`SteeringResult`, ``run_reaching`` a :class:`ReachingResult`,
``LearningRun.run`` a :class:`LearningResult`, ``run_demo`` a :class:`DemoResult`. Their
``to_json`` is the metrics.json document of the run (schemas ``steer_metrics``,
``reach_metrics``, ``learn_metrics``, ``demo_metrics``; docs/formats.md), and ``from_json`` reads
one back, so that a saved run and a fresh one are used the same way. Angles
in degrees and lengths in mm where the field's name says so; times in s.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from bodyimage.formats import FORMAT_VERSION
from bodyimage.robot.model import RobotModel, robot_or_default
from bodyimage.sim.squeeze import FINGER_SQUEEZE


@dataclass(frozen=True)
class GripLoss:
    """The first hand that came off the wheel.

    Attributes:
        side: which hand.
        at_s: when, s from the protocol's start; negative: during the initial posture, before
            any body image acted.
    """

    side: str
    at_s: float

    @property
    def in_setup(self) -> bool:
        """Whether it came off during the initial posture (no body image took part)."""
        return self.at_s < 0


@dataclass(frozen=True)
class SteeringResult:
    """One run of the steering protocol, measured against the simulator's truth.

    Attributes:
        seed, severity: which simulated robot.
        body_image: ``geometric`` or the learned body image's folder.
        body_image_learned_on: ``{"seed", "severity"}`` of the robot a learned body image was
            learned on (None: the geometric model).
        calibration_error_deg: per joint, where the initial-posture procedure left the robot
            against what the software assumes, deg.
        amplitude_deg, cycles: the protocol.
        grip_lost: the first hand that came off (None: both held).
        wheel_angle_max_deg, wheel_angle_min_deg: the wheel's true extreme angles.
        tracking_rms_deg: true wheel angle against the target while both hands held, RMS
            (None: never both).
        marker_wheel_angle_rms_error_deg: the hub marker's angle against the truth, RMS.
        hand_rim_distance_mm: per hand, ``{"mean", "max"}`` distance from the rim while holding.
        tension_min_N, tension_max_N: the wires' tension range (the minimum after the first
            second).
        tension_saturated: whether a wire hit its tension limit.
        grip_peak_force_N, grip_peak_opening_pull_N: per hand, the largest grip force and pull
            along the hand's opening direction.
        grip_from_vision: per hand, whether the camera saw where it holds the rim.
        grip_squeeze_N: the hands' squeeze setting, N (``sim.squeeze.GRIP_SQUEEZE_RANGE``).
        trace: the run's trace file (relative to metrics.json), when one was written.
    """

    seed: int
    severity: float
    body_image: str
    body_image_learned_on: Mapping[str, Any] | None
    calibration_error_deg: Mapping[str, float]
    amplitude_deg: float
    cycles: int
    grip_lost: GripLoss | None
    wheel_angle_max_deg: float
    wheel_angle_min_deg: float
    tracking_rms_deg: float | None
    marker_wheel_angle_rms_error_deg: float | None
    hand_rim_distance_mm: Mapping[str, Mapping[str, float | None]]
    tension_min_N: float
    tension_max_N: float
    tension_saturated: bool
    grip_peak_force_N: Mapping[str, float]
    grip_peak_opening_pull_N: Mapping[str, float]
    grip_from_vision: Mapping[str, bool]
    grip_squeeze_N: float = FINGER_SQUEEZE
    trace: str | None = None

    @property
    def lost_during_protocol(self) -> bool:
        """Whether a hand came off once the protocol had started (not during the initial
        posture)."""
        return self.grip_lost is not None and not self.grip_lost.in_setup

    @property
    def peak_grip_force(self) -> float:
        """The larger hand's peak grip force, N."""
        return max(self.grip_peak_force_N.values())

    @property
    def peak_opening_pull(self) -> float:
        """The larger hand's peak opening pull, N."""
        return max(self.grip_peak_opening_pull_N.values())

    def calibration_error_rms_deg(self, robot: RobotModel | None = None) -> tuple[float, float]:
        """RMS and largest calibration error (deg) over the muscle-driven joints (the servo
        joints are held by their servos, not calibrated; ``robot`` names them, default
        Kengoro)."""
        robot = robot_or_default(robot)
        servo = set(robot.servo_joint_names)
        errors = [v for k, v in self.calibration_error_deg.items() if k not in servo]
        return float(np.sqrt(np.mean(np.square(errors)))), float(np.max(np.abs(errors)))

    def in_words(self) -> str:
        """Whether (when, which) hand came off, the wheel's range and the grip load."""
        lost = self.grip_lost
        if lost is None:
            words = "no hand came off"
        else:
            when = (
                f"at {lost.at_s:.2f} s"
                if lost.at_s >= 0
                else f"{-lost.at_s:.2f} s before the start"
            )
            words = f"the {lost.side} hand came off {when}"
        return (
            f"{words}, wheel {self.wheel_angle_min_deg:+.1f} to {self.wheel_angle_max_deg:+.1f} "
            f"deg, peak grip force {self.peak_grip_force:.0f} N"
        )

    def with_trace(self, trace: str) -> SteeringResult:
        """The same result, naming the trace file written beside its metrics.json."""
        return replace(self, trace=trace)

    def to_json(self) -> dict[str, Any]:
        """The run's metrics.json (schema ``steer_metrics``): each field under its own name, in
        order, ``grip_lost`` as three keys, ``trace`` last and only when there is one."""
        out: dict[str, Any] = {"format_version": FORMAT_VERSION}
        for name in _STEERING_FIELDS:
            if name == "grip_lost":
                lost = self.grip_lost
                out["grip_lost"] = lost is not None
                out["grip_lost_at_s"] = None if lost is None else lost.at_s
                out["grip_lost_side"] = None if lost is None else lost.side
            elif name != "trace":
                out[name] = _plain(getattr(self, name))
        if self.trace is not None:
            out["trace"] = self.trace
        return out

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> SteeringResult:
        """A result from its metrics.json document."""
        lost = None
        if doc["grip_lost"]:
            lost = GripLoss(doc["grip_lost_side"], float(doc["grip_lost_at_s"]))
        optional = {"grip_squeeze_N": FINGER_SQUEEZE}  # absent from files written before it
        plain = {
            n: _plain(doc.get(n, optional[n]) if n in optional else doc[n])
            for n in _STEERING_FIELDS
            if n not in ("grip_lost", "trace")
        }
        return cls(**plain, grip_lost=lost, trace=doc.get("trace"))


#: The fields of a steering result, in the order of its metrics.json.
_STEERING_FIELDS = tuple(f.name for f in fields(SteeringResult))


@dataclass(frozen=True)
class ReachingResult:
    """One run of the reach task's tracking protocol (``steer --task reach``), measured against
    the simulator's truth.

    Attributes:
        robot: the robot description's name.
        seed, severity: which simulated robot.
        body_image: ``geometric`` or the learned body image's folder.
        body_image_learned_on: ``{"seed", "severity", ...}`` of the robot a learned body image
            was learned on (None: the geometric model).
        calibration_error_deg: per joint, where the initial-posture procedure left the robot
            against what the software assumes, deg.
        amplitude_mm, axes, cycles: the protocol (the targets' sweep, mm, along the body-frame
            axes in turn).
        duration_s: the protocol's length, s.
        camera_dt: the head camera's period, s (0: no camera).
        tensions: what the body image was inverted at, ``planned`` or ``measured``.
        hand_error_mm: the true hand site's distance from its target over every control tick and
            arm: ``{"median", "rms", "max"}``, mm.
        hand_error_mm_by_arm: the same per arm.
        hand_orientation_error_deg_by_arm: per arm, the true hand's rotation from its target's
            orientation, ``{"median", "rms", "max"}``, deg.
        joint_error_deg_rms: the muscle-driven joints' true angles against θ*, RMS, deg.
        marker_hand_error_mm_by_arm: per arm, the hand position vision measured (relative to
            the marker board, at the camera ticks) against the true one, ``{"median", "rms",
            "max"}``, mm (None: never seen, or no camera).
        ik_failures: control ticks whose targets the rhythm IK did not reach (the last θ* held).
        tension_min_N, tension_max_N: the wires' tension range (the minimum after the first
            second).
        tension_saturated: whether a wire hit its tension limit.
        trace: the run's trace file (relative to metrics.json), when one was written.
    """

    robot: str
    seed: int
    severity: float
    body_image: str
    body_image_learned_on: Mapping[str, Any] | None
    calibration_error_deg: Mapping[str, float]
    amplitude_mm: float
    axes: tuple[str, ...]
    cycles: int
    duration_s: float
    camera_dt: float
    tensions: str
    hand_error_mm: Mapping[str, float]
    hand_error_mm_by_arm: Mapping[str, Mapping[str, float]]
    hand_orientation_error_deg_by_arm: Mapping[str, Mapping[str, float]]
    joint_error_deg_rms: float
    marker_hand_error_mm_by_arm: Mapping[str, Mapping[str, float] | None]
    ik_failures: int
    tension_min_N: float
    tension_max_N: float
    tension_saturated: bool
    trace: str | None = None

    def with_trace(self, trace: str) -> ReachingResult:
        """The same result, naming the trace file written beside its metrics.json."""
        return replace(self, trace=trace)

    def in_words(self) -> str:
        """The hand's tracking error, in one line."""
        e = self.hand_error_mm
        return (
            f"hand error {e['median']:.1f} mm median, {e['rms']:.1f} mm RMS, {e['max']:.1f} mm "
            f"max; joint error {self.joint_error_deg_rms:.2f} deg RMS"
        )

    def to_json(self) -> dict[str, Any]:
        """The run's metrics.json (schema ``reach_metrics``): ``format_version`` and
        ``task`` first, then each field under its own name, in order, ``trace`` only when there
        is one."""
        out: dict[str, Any] = {"format_version": FORMAT_VERSION, "task": "reach"}
        for name in _REACHING_FIELDS:
            if name != "trace":
                out[name] = _plain(getattr(self, name))
        if self.trace is not None:
            out["trace"] = self.trace
        return out

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> ReachingResult:
        """A result from its metrics.json document."""
        plain = {n: _plain(doc[n]) for n in _REACHING_FIELDS if n != "trace"}
        plain["axes"] = tuple(plain["axes"])
        return cls(**plain, trace=doc.get("trace"))


#: The fields of a reaching result, in the order of its metrics.json.
_REACHING_FIELDS = tuple(f.name for f in fields(ReachingResult))


@dataclass(frozen=True)
class Evaluation:
    """The body image on the learning run's evaluation targets (postures it never learns from).

    Attributes:
        hand_error_mm_median: distance from each hand target to where the hand got, median, mm.
        joint_error_deg_rms: the robot's true muscle-driven joint angles against the targets
            θ*, RMS, deg.
        arm_joint_error_moving_hand_deg_rms: the part of the arms' joint error that moves the
            hand, RMS, deg.
        arm_joint_error_null_space_deg_rms: the part in the shoulder complex's null space
            (postures that leave the hand where it is), RMS, deg.
    """

    hand_error_mm_median: float
    joint_error_deg_rms: float
    arm_joint_error_moving_hand_deg_rms: float
    arm_joint_error_null_space_deg_rms: float

    def to_json(self) -> dict[str, float]:
        return {
            "hand_error_mm_median": self.hand_error_mm_median,
            "joint_error_deg_rms": self.joint_error_deg_rms,
            "arm_joint_error_moving_hand_deg_rms": self.arm_joint_error_moving_hand_deg_rms,
            "arm_joint_error_null_space_deg_rms": self.arm_joint_error_null_space_deg_rms,
        }

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Evaluation:
        return cls(
            doc["hand_error_mm_median"],
            doc["joint_error_deg_rms"],
            doc["arm_joint_error_moving_hand_deg_rms"],
            doc["arm_joint_error_null_space_deg_rms"],
        )


@dataclass(frozen=True)
class LearningResult:
    """A learning run: the body image before and after, round by round, and what it rejected.

    Attributes:
        seed, severity: which simulated robot.
        postures: postures learned from.
        relative_to: what the teacher's hand poses are relative to (``object`` or ``camera``).
        rounds: per round, the postures seen so far, accepted samples, rejected arms per reason
            and the :class:`Evaluation` fields.
        warnings: what the run warned about (postures without a usable estimate), each with
            its ``message``.
        geometric: the geometric body image's evaluation (before learning).
        final: the learned body image's (after the last round; None before the first).
        calibration_error_deg: per joint, where the initial-posture procedure left the robot.
        trace: the trace file, relative to metrics.json.
        teacher_screening: accepted and rejected teacher samples per reason, thresholds.
        frames: the camera frames' ledger (clean, corrupted, rejected; docs/formats.md).
        teacher_hand_error_mm: the teacher's hand error over the used estimates (truth):
            ``median`` (mm) and ``samples``.
    """

    seed: int
    severity: float
    postures: int
    relative_to: str
    rounds: tuple[Mapping[str, Any], ...]
    warnings: tuple[Mapping[str, Any], ...]
    geometric: Evaluation
    final: Evaluation | None
    calibration_error_deg: Mapping[str, float]
    trace: str | None = None
    teacher_screening: Mapping[str, Any] | None = None
    frames: Mapping[str, Any] | None = None
    teacher_hand_error_mm: Mapping[str, Any] | None = None

    def to_json(self) -> dict[str, Any]:
        """The run's metrics.json (schema ``learn_metrics``)."""
        out: dict[str, Any] = {
            "format_version": FORMAT_VERSION,
            "seed": self.seed,
            "severity": self.severity,
            "postures": self.postures,
            "relative_to": self.relative_to,
            "rounds": [_plain(r) for r in self.rounds],
            "warnings": [_plain(w) for w in self.warnings],
            "geometric": self.geometric.to_json(),
            "final": None if self.final is None else self.final.to_json(),
            "calibration_error_deg": dict(self.calibration_error_deg),
        }
        for key in ("trace", "teacher_screening", "frames", "teacher_hand_error_mm"):
            value = getattr(self, key)
            if value is not None:
                out[key] = _plain(value)
        return out

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> LearningResult:
        """A result from its metrics.json document."""
        return cls(
            seed=doc["seed"],
            severity=doc["severity"],
            postures=doc["postures"],
            relative_to=doc["relative_to"],
            rounds=tuple(_plain(r) for r in doc["rounds"]),
            warnings=tuple(_plain(w) for w in doc["warnings"]),
            geometric=Evaluation.from_json(doc["geometric"]),
            final=None if doc.get("final") is None else Evaluation.from_json(doc["final"]),
            calibration_error_deg=dict(doc["calibration_error_deg"]),
            trace=doc.get("trace"),
            teacher_screening=_plain(doc.get("teacher_screening")),
            frames=_plain(doc.get("frames")),
            teacher_hand_error_mm=_plain(doc.get("teacher_hand_error_mm")),
        )


@dataclass(frozen=True)
class DemoResult:
    """The demo: steering with the geometric body image, learning, steering with the learned."""

    before: SteeringResult
    learning: LearningResult
    after: SteeringResult

    def to_json(self) -> dict[str, Any]:
        """The demo's metrics.json (schema ``demo_metrics``)."""
        return {
            "format_version": FORMAT_VERSION,
            "before": self.before.to_json(),
            "learning": self.learning.to_json(),
            "after": self.after.to_json(),
        }

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> DemoResult:
        return cls(
            SteeringResult.from_json(doc["before"]),
            LearningResult.from_json(doc["learning"]),
            SteeringResult.from_json(doc["after"]),
        )


def _plain(value: Any) -> Any:
    """Mappings as dicts, sequences as lists, all the way down (a JSON-ready copy)."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value
