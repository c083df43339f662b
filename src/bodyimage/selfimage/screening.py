"""Screening of teacher samples: every estimate is checked against what the robot believes.

Vision's own checks (a marker seen, a plausible pose, a converged IK) do not catch an estimate
that is consistently wrong: a shifted image or a mis-detected marker gives a hand pose that
passes them all. Before a sample is used, each arm's estimated joint angles θ̂ are compared

- with the body image's prediction from the measured muscle lengths and tensions (the learned
  joints): what the robot believes its posture is, from its own sensors, and
- with the commanded posture θ* (all arm joints, the servo joints too: they track their
  commands to hundredths of a degree).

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

#: Reasons a sample is rejected, in the order they are checked.
REASONS = ("vision", "body_image", "command")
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
        self._learned = {
            side: robot.qpos_index(
                [j for g in robot.groups.values() if g.side == side for j in g.joints]
            )
            for side in robot.arms
        }
        self._arm = {side: robot.qpos_index(robot.arm_joints(side)) for side in robot.arms}
        state = state or {}
        self.thresholds = {
            check: RobustThreshold(values=list(state.get("residuals", {}).get(check, [])))
            for check in ("body_image", "command")
        }
        self.rejected = {r: int(state.get("rejected", {}).get(r, 0)) for r in REASONS}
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
        predicted = self.body_image.joint_angles_qpos(lengths, tensions)
        li, ai = self._learned[side], self._arm[side]
        residuals = {
            "body_image": float(np.max(np.abs(estimate[li] - predicted[li]))),
            "command": float(np.max(np.abs(estimate[ai] - commanded[ai]))),
        }
        reason = None
        for check, residual in residuals.items():
            limit = self.thresholds[check].limit()
            self.thresholds[check].add(residual)
            if reason is None and not residual <= limit:
                reason = check
        if reason is not None:
            return self._reject(reason)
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
            "residuals": {c: list(t.values) for c, t in self.thresholds.items()},
        }

    def summary(self) -> dict:
        """Counts and current thresholds, for metrics.json (deg)."""
        return {
            "accepted": self.accepted,
            "rejected": dict(self.rejected),
            "threshold_deg": {c: float(np.degrees(t.limit())) for c, t in self.thresholds.items()},
        }
