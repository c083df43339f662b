"""Servo offsets of the body image: the forearm and wrist joints as vision sees them.

The forearm and wrist are servo-driven and not learned by the group networks (paper §IV-B).
Their encoders track the commands to a few hundredths of a degree, yet the joint angles that
vision estimates for them differ from the commands systematically (about a degree in wrist
pitch on some robots). The likely cause: the rhythm IK of the estimate (the same IK as posture
generation) has no free scapula pitch, so it explains at the wrist the part of the hand
orientation that the real shoulder complex gets wrong. That part of the difference between
target and reached hand pose never reaches the group networks. ``ServoCalibration`` feeds it
back as an offset on each servo command, ``offset ← offset − g clip(θ̂ − θ*)`` with θ̂ the
estimate and θ* the target posture: a running mean (g = 1/n) that keeps adapting with
g ≥ 1/window. At the fixed point the estimated
servo angles equal the targets', as the group joints do once learned.

Robustly: no single sample has full weight (g ≤ 1/min_samples), and each residual is clipped
to ±(median + 4 × 1.4826 MAD) of the recent residuals' magnitudes (at least ``clip_floor``),
so that one wrong estimate moves an offset by a bounded amount.
"""

from __future__ import annotations

import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.selfimage.body_image import BodyImage


class ServoCalibration:
    """Online update of ``body_image.servo_offsets`` from vision estimates.

    Args:
        body_image: its ``servo_offsets`` are updated in place.
        window: the gain never falls below 1/window (samples per side).
        counts: samples seen per side so far (to resume).
    """

    def __init__(
        self,
        body_image: BodyImage,
        window: int = 50,
        counts: dict[str, int] | None = None,
        min_samples: int = 5,
        clip_floor: float = np.radians(0.5),
        history: dict[str, list] | None = None,
    ):
        if window < 1 or min_samples < 1:
            raise InvalidInputError(
                f"window and min_samples must be at least 1; got {window}, {min_samples}."
            )
        self.body_image = body_image
        self.window = int(window)
        self.min_samples = int(min_samples)
        self.clip_floor = float(clip_floor)
        robot = body_image.robot
        self.counts = {side: int((counts or {}).get(side, 0)) for side in robot.arms}
        #: Recent residual magnitudes per side (rad), for the clip; part of the state.
        self.history = {side: list((history or {}).get(side, [])) for side in robot.arms}
        joints = body_image.servo_joints
        self._index = {
            side: (
                np.array([joints.index(j) for j in robot.servo_joints(side)]),
                robot.qpos_index(robot.servo_joints(side)),
            )
            for side in robot.arms
        }

    def observe(self, side: str, estimate: np.ndarray, target: np.ndarray) -> None:
        """One accepted estimate of ``side``: full qpos estimated (rad) and θ* commanded (rad)."""
        own, qi = self._index[self.body_image.robot.check_side(side)]
        if not len(qi):  # an arm without servos (MyoArm's): nothing to calibrate
            return
        residual = np.asarray(estimate, dtype=float)[qi] - np.asarray(target, dtype=float)[qi]
        if not np.all(np.isfinite(residual)):
            raise InvalidInputError(f"Servo calibration of the {side} arm got non-finite angles.")
        recent = np.abs(np.asarray(self.history[side]).reshape(-1, len(qi)))
        clip = np.full(len(qi), np.inf)
        if len(recent) >= self.min_samples:
            med = np.median(recent, axis=0)
            mad = np.median(np.abs(recent - med), axis=0)
            clip = np.maximum(med + 4.0 * 1.4826 * mad, self.clip_floor)
        self.history[side].append(residual.tolist())
        del self.history[side][: -self.window]
        self.counts[side] += 1
        gain = max(1.0 / max(self.counts[side], self.min_samples), 1.0 / self.window)
        self.body_image.servo_offsets[own] -= gain * np.clip(residual, -clip, clip)
