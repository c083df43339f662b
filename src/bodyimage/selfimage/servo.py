"""Servo offsets of the body image: the forearm and wrist joints as vision sees them.

The forearm and wrist are servo-driven and not learned by the group networks (paper §IV-B).
Their encoders track the commands to a few hundredths of a degree, yet the joint angles that
vision estimates for them differ from the commands systematically, by up to ~1° in wrist pitch
(measured on seed 2). The likely cause: the rhythm IK of the estimate (the same IK as posture
generation) has no free scapula pitch, so it explains at the wrist the part of the hand
orientation that the real shoulder complex gets wrong. That part of the difference between
target and reached hand pose never reaches the group networks. ``ServoCalibration`` feeds it
back as an offset on each servo command, ``offset ← offset − g (θ̂ − θ*)`` with θ̂ the
estimate and θ* the target posture: a running mean (g = 1/n) that keeps adapting with
g ≥ 1/window. At the fixed point the estimated
servo angles equal the targets', as the group joints do once learned.
"""

from __future__ import annotations

import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.model import SIDES, check_side
from bodyimage.selfimage.body_image import BodyImage


class ServoCalibration:
    """Online update of ``body_image.servo_offsets`` from vision estimates.

    Args:
        body_image: its ``servo_offsets`` are updated in place.
        window: the gain never falls below 1/window (samples per side).
        counts: samples seen per side so far (to resume).
    """

    def __init__(
        self, body_image: BodyImage, window: int = 50, counts: dict[str, int] | None = None
    ):
        if window < 1:
            raise InvalidInputError(f"window must be at least 1; got {window}.")
        self.body_image = body_image
        self.window = int(window)
        self.counts = {side: int((counts or {}).get(side, 0)) for side in SIDES}
        robot = body_image.robot
        joints = body_image.servo_joints
        self._index = {
            side: (
                np.array([joints.index(j) for j in robot.servo_joints(side)]),
                robot.qpos_index(robot.servo_joints(side)),
            )
            for side in SIDES
        }

    def observe(self, side: str, estimate: np.ndarray, target: np.ndarray) -> None:
        """One accepted estimate of ``side``: full qpos estimated (rad) and θ* commanded (rad)."""
        check_side(side)
        own, qi = self._index[side]
        residual = np.asarray(estimate, dtype=float)[qi] - np.asarray(target, dtype=float)[qi]
        if not np.all(np.isfinite(residual)):
            raise InvalidInputError(f"Servo calibration of the {side} arm got non-finite angles.")
        self.counts[side] += 1
        gain = max(1.0 / self.counts[side], 1.0 / self.window)
        self.body_image.servo_offsets[own] -= gain * residual
