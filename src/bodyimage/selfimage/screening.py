"""Screening of teacher samples: every estimate is checked against what the robot believes.

Vision's own checks (a marker seen, a plausible pose, a converged IK) do not catch an estimate
that is consistently wrong: a shifted image or a mis-detected marker gives a hand pose that
passes them all. Before a sample is used, each arm's estimated joint angles θ̂ are compared

- with what the robot believes its posture is: the body image's prediction from the measured
  muscle lengths and tensions for the learned joints, the servo commands for the servo joints
  (they track them to hundredths of a degree), and
- with the commanded posture θ* (all arm joints).

An estimate is rejected only when it disagrees with both. Each reference can be wrong by
itself where the estimate is right: the body image is off where it has not learned yet (the very
postures it must learn: an estimate that agrees with the command there is the correction learning
exists for), and the robot misses its command where the body image is off or a muscle saturates
(an estimate that agrees with what the robot senses is then right). A wrong estimate, a
mis-detected marker or a frame that slipped through, disagrees with both. Accepted estimates that
disagreed with one reference are counted per reference (``disagreed_with_one``). (Rejecting on
either check alone, in 300 clean postures of robot 0 the screening threw away 22 estimates whose
hands were as accurate as the accepted ones, 2.4–4.1 mm from the true hand against 3.3 mm median,
13 of them within 20 postures where the body image had not learned the left arm yet:
``studies/screening_probe.py --seed 0`` at 176d13f, before this rule.)

The residual of each check is the largest absolute difference over the arm's joints (rad). It
is compared with a threshold that adapts to the running residuals, robustly: the median plus
``k`` times the scaled median absolute deviation (1.4826 MAD, the standard deviation for
Gaussian data) of the last ``window`` residuals, rejected ones included (so the threshold cannot
collapse onto the accepted ones), never below ``floor``; until ``min_samples`` residuals have
been seen, ``prior`` (an error no posture of a working robot shows, against either reference).
Only inputs the robot has are used (docs/architecture.md, "The truth boundary").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bodyimage.robot.model import RobotModel
from bodyimage.selfimage.body_image import BodyImage

#: The screening's references, in the order they are checked.
CHECKS = ("body_image", "command")
#: Reasons a sample is rejected: no estimate, or one that disagrees with both references.
REASONS = ("vision", "body_image_and_command")
#: MAD to standard deviation for Gaussian data.
MAD_SCALE = 1.4826


@dataclass
class RobustThreshold:
    """``median + k · 1.4826 MAD`` of the last ``window`` values (rad), at least ``floor``;
    ``prior`` until ``min_samples`` values have been seen."""

    k: float = 4.0
    floor: float = np.radians(1.5)
    prior: float = np.radians(12.0)
    window: int = 60
    min_samples: int = 10
    values: list[float] = field(default_factory=list)

    def limit(self) -> float:
        """The current threshold, rad."""
        if len(self.values) < self.min_samples:
            return self.prior
        v = np.asarray(self.values)
        med = float(np.median(v))
        mad = float(np.median(np.abs(v - med)))
        return max(self.floor, med + self.k * MAD_SCALE * mad)

    def add(self, value: float) -> None:
        self.values.append(float(value))
        del self.values[: -self.window]


class TeacherScreen:
    """Accepts or rejects each arm's estimate; counts the rejections per reason.

    Args:
        body_image: the current body image (its prediction is the first reference).
        robot: the nominal robot (names).
        state: what :meth:`state` returned, to resume.
    """

    def __init__(self, body_image: BodyImage, robot: RobotModel, state: dict | None = None):
        self.body_image = body_image
        self.robot = robot
        self._arm = {side: robot.qpos_index(robot.arm_joints(side)) for side in robot.arms}
        state = state or {}
        self.thresholds = {
            check: RobustThreshold(values=list(state.get("residuals", {}).get(check, [])))
            for check in CHECKS
        }
        self.rejected = {r: int(state.get("rejected", {}).get(r, 0)) for r in REASONS}
        self.disagreed_with_one = {
            c: int(state.get("disagreed_with_one", {}).get(c, 0)) for c in CHECKS
        }
        self.accepted = int(state.get("accepted", 0))

    def check(
        self,
        side: str,
        estimate: np.ndarray | None,
        commanded: np.ndarray,
        lengths: np.ndarray,
        tensions: np.ndarray,
    ) -> str | None:
        """None if ``side``'s estimate is accepted, else the reason (one of :data:`REASONS`).

        Args:
            side: the arm.
            estimate: estimated full qpos (rad), None if vision gave no estimate.
            commanded: the commanded posture θ*, full qpos (rad).
            lengths, tensions: the measured muscle lengths (m) and tensions (N).
        """
        if estimate is None:
            return self._reject("vision")
        believed = self.body_image.joint_angles_qpos(lengths, tensions, base=commanded)
        ai = self._arm[side]
        residuals = {
            "body_image": float(np.max(np.abs(estimate[ai] - believed[ai]))),
            "command": float(np.max(np.abs(estimate[ai] - commanded[ai]))),
        }
        disagrees = []
        for check, residual in residuals.items():
            limit = self.thresholds[check].limit()
            self.thresholds[check].add(residual)
            if not residual <= limit:
                disagrees.append(check)
        if len(disagrees) == len(CHECKS):
            return self._reject("body_image_and_command")
        for check in disagrees:
            self.disagreed_with_one[check] += 1
        self.accepted += 1
        return None

    def _reject(self, reason: str) -> str:
        self.rejected[reason] += 1
        return reason

    def state(self) -> dict:
        """Counts and running residuals, JSON-able (to checkpoint and report)."""
        return {
            "accepted": self.accepted,
            "rejected": dict(self.rejected),
            "disagreed_with_one": dict(self.disagreed_with_one),
            "residuals": {c: list(t.values) for c, t in self.thresholds.items()},
        }

    def summary(self) -> dict:
        """Counts and current thresholds, for metrics.json (deg)."""
        return {
            "accepted": self.accepted,
            "rejected": dict(self.rejected),
            "disagreed_with_one": dict(self.disagreed_with_one),
            "threshold_deg": {c: float(np.degrees(t.limit())) for c, t in self.thresholds.items()},
        }
