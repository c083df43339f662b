"""Steering the wheel as the robot's own software does it (paper §V), against
:class:`~bodyimage.loop.interface.RobotInterface` only.

Once the hands hold the rim, the head camera's first frame gives the wheel's zero (the hub
marker) and where each hand grips, relative to the hub. Every control tick the hand targets are
those grips turned with the wheel to the target angle, the rhythm IK gives θ*, the body image
turns θ* into muscle lengths and servo angles, and the slack guard keeps every wire taut. At
every camera tick the wheel angle measured from the hub marker closes a slow integral loop on
the target angle against the wheel's resistance. The experiments wrap it with the truth's
metrics and traces (``experiments/steering.py``; docs/architecture.md, "The robot's software
and its interface").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bodyimage.control.controller import BodyImageController, MuscleCommand
from bodyimage.control.slack import SlackGuard
from bodyimage.loop.interface import MuscleSensors, RobotInterface
from bodyimage.loop.motion import PostureSolver
from bodyimage.posture.target import HandTarget
from bodyimage.robot.model import RobotModel
from bodyimage.robot.wheel import WheelGeometry
from bodyimage.selfimage.body_image import BodyImage
from bodyimage.transforms import invert, transform
from bodyimage.vision.estimator import JointAngleEstimator, MarkerLayout
from bodyimage.vision.wheel_angle import WheelAngleMeter


def grip_poses(
    estimate, wheel: WheelGeometry, sides: tuple[str, ...] = ("left", "right")
) -> dict[str, np.ndarray | None]:
    """Where each hand grips, as T_wheel←grip at wheel angle 0, from the object-relative estimate.

    The person placed the hands near, not exactly on, the nominal grip points; targets that keep
    each hand where it holds the rim avoid pulling it along the rim at the start. None where the
    hand was not seen (the nominal grip point is used then).
    """
    centre, rot = wheel.pose(0.0)
    body_to_wheel = invert(transform(rot, centre))
    out: dict[str, np.ndarray | None] = {}
    for side in sides:
        hand = estimate.hands[side].hand_in_body
        out[side] = None if hand is None else body_to_wheel @ hand
    return out


def hand_targets(
    wheel: WheelGeometry, grips: dict[str, np.ndarray | None], angle: float
) -> dict[str, HandTarget]:
    """Hand targets (body frame) with the wheel turned to ``angle`` (rad), one per side of
    ``grips``."""
    centre, rot = wheel.pose(angle)
    wheel_pose = transform(rot, centre)
    out = {}
    for side in grips:
        grip = grips.get(side)
        if grip is None:
            pos, r = wheel.grip_point(side, angle), wheel.grip_rotation(side, angle)
        else:
            pose = wheel_pose @ grip
            pos, r = pose[:3, 3], pose[:3, :3]
        out[side] = HandTarget.from_pose(side, pos, r)
    return out


@dataclass(frozen=True)
class SteeringLoop:
    """How the software steers (paper §V).

    Attributes:
        control_dt: control period (IK, body image, commands), s.
        camera_every: control ticks between two head-camera frames of the hub marker.
        angle_gain: integral gain of the loop on the measured wheel angle, 1/s (0: off).
        max_correction: anti-windup limit of that loop's correction, rad.
        width, height: head-camera image size, px.
    """

    control_dt: float
    camera_every: int
    angle_gain: float
    max_correction: float
    width: int
    height: int


@dataclass(frozen=True)
class SteeringStep:
    """What one control tick did and saw.

    Attributes:
        targets: the hand targets commanded (body frame), per side.
        theta: θ*, full nominal qpos, rad (the last one where the IK failed).
        command: the body image's command for θ*.
        lengths: the muscle lengths commanded after the slack guard, m.
        sensors: the robot's reading after the tick.
        measured_angle: the wheel angle from the hub marker, rad (None: no frame this tick, or
            the marker not seen).
        image: this tick's head-camera frame (None: no frame this tick).
        detections: its marker detections (None without one).
    """

    targets: dict[str, HandTarget]
    theta: np.ndarray
    command: MuscleCommand
    lengths: np.ndarray
    sensors: MuscleSensors
    measured_angle: float | None
    image: np.ndarray | None
    detections: object


class WheelSteering:
    """The steering software on a robot whose hands hold the wheel.

    Args:
        robot: the nominal robot (Kengoro: the wheel task's).
        body_image: the self-body image that turns θ* into commands.
        posture: the rhythm IK.
        settings: control and camera periods, the angle loop's gain and limit, frame size.
        rob: the robot, its hands on the rim: the first frame sets the wheel's zero and the
            grips, and its sensors are read once.
    """

    def __init__(
        self,
        robot: RobotModel,
        body_image: BodyImage,
        posture: PostureSolver,
        settings: SteeringLoop,
        rob: RobotInterface,
    ):
        self.robot, self.posture, self.settings = robot, posture, settings
        self.wheel = WheelGeometry()
        layout = MarkerLayout.nominal(robot)
        self.estimator = JointAngleEstimator(
            robot, layout, settings.width, settings.height, posture.rhythm
        )
        self.meter = WheelAngleMeter(
            layout.object_marker_id,
            (invert(self.estimator.camera_in_body_nominal) @ layout.object_in_body)[:3, :3],
        )
        first = self.estimator.estimate(rob.camera_image(settings.width, settings.height))
        self.meter.set_zero(first.detections)
        self.grips_at_zero = grip_poses(first, wheel=self.wheel, sides=robot.arms)
        self.controller = BodyImageController(body_image, robot)
        self.guard = SlackGuard(len(robot.muscle_names))
        self.theta = robot.keyframe("initial")
        self.correction = 0.0
        self.sensors = rob.sensors()

    def tick(self, rob: RobotInterface, k: int, target_angle: float) -> SteeringStep:
        """Control tick ``k``: command the posture for the wheel at ``target_angle`` (rad) plus
        the angle loop's correction, run one control period, and at a camera tick measure the
        wheel and update the correction."""
        s = self.settings
        targets = hand_targets(self.wheel, self.grips_at_zero, target_angle + self.correction)
        theta = self.posture.solve(targets)
        self.theta = self.theta if theta is None else theta
        cmd = self.controller.command(self.theta)
        lengths = self.guard.lengths(cmd.lengths, self.sensors.tensions, s.control_dt)
        rob.command_lengths(lengths)
        rob.command_servos(cmd.servo_angles)
        rob.step(s.control_dt)
        self.sensors = rob.sensors()
        measured, image, det = None, None, None
        if k % s.camera_every == 0:
            image = rob.camera_image(s.width, s.height)
            det = self.estimator.detector.detect(image)
            measured = self.meter.angle(det)
            if measured is not None and s.angle_gain > 0:
                dt = s.camera_every * s.control_dt
                self.correction += s.angle_gain * (target_angle - measured) * dt
                self.correction = float(
                    np.clip(self.correction, -s.max_correction, s.max_correction)
                )
        return SteeringStep(
            targets, self.theta, cmd, lengths, self.sensors, measured, image, det
        )
