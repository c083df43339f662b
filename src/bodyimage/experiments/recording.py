"""The robot's columns of a run's trace (docs/formats.md, "Traces"), one row per sample."""

from __future__ import annotations

import numpy as np

from bodyimage.loop.interface import MuscleSensors
from bodyimage.robot.model import RobotModel
from bodyimage.selfimage.body_image import BodyImage
from bodyimage.sim.oracle import Oracle
from bodyimage.trace import columns


class TraceRecorder:
    """One trace row of the robot's quantities (docs/formats.md, "Traces"): commanded and
    measured muscle lengths, sensed tensions, servo commands, and the target (θ*), estimated
    (self-body image from the sensors) and true joint angles.

    Args:
        robot: the nominal model (names).
        body_image: the body image whose estimate of the learned joints is recorded (None: no
            estimate columns).
    """

    def __init__(self, robot: RobotModel, body_image: BodyImage | None):
        self.robot = robot
        self.body_image = body_image
        self.servos = list(robot.servo_joint_names)
        self.learned = list(robot.learned_joint_names)
        self._learned_idx = robot.qpos_index(self.learned)

    def row(
        self,
        row: dict[str, float | None],
        lengths: np.ndarray,
        servo_angles: np.ndarray,
        sensors: MuscleSensors,
        theta: np.ndarray,
        oracle: Oracle,
        estimate: np.ndarray | None = None,
    ) -> dict[str, float | None]:
        """``row`` extended by the robot's columns.

        Args:
            row: the run's own columns (time first).
            lengths: the muscle lengths commanded, m.
            servo_angles: the servo angles commanded, rad.
            sensors: the plant's reading after the step (``MuscleSensors``).
            theta: the target joint angles θ*, full nominal qpos, rad.
            oracle: the plant's truth (true joint angles: metrics only).
            estimate: estimated joint angles (full qpos, NaN = none); default the body
                image's from the sensed lengths and tensions.
        """
        names = self.robot.muscle_names
        joints = self.robot.joint_names
        if estimate is None and self.body_image is not None:
            estimate = np.full(len(joints), np.nan)
            q = self.body_image.joint_angles_qpos(sensors.lengths, sensors.tensions)
            estimate[self._learned_idx] = q[self._learned_idx]
        out = dict(row)
        out.update(columns("length_commanded_m", names, lengths))
        out.update(columns("length_measured_m", names, sensors.lengths))
        out.update(columns("tension_N", names, sensors.tensions))
        out.update(columns("servo_commanded_rad", self.servos, servo_angles))
        out.update(columns("joint_target_rad", joints, theta))
        if estimate is not None:
            out.update(columns("joint_estimated_rad", joints, estimate))
        out.update(columns("joint_true_rad", joints, oracle.qpos_nominal_order()))
        return out
