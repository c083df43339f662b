"""Hand targets around the object: the wheel's grip points, turned, offset and tilted at random.

The object's pose is known (``robot.wheel.WheelGeometry``, body frame), so the robot's software
can make its own targets: learning postures, evaluation postures, a reach task's goals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bodyimage.posture.target import HandTarget
from bodyimage.robot.wheel import WheelGeometry
from bodyimage.transforms import rotation_about


@dataclass(frozen=True)
class TargetSpread:
    """How far targets lie from the rim's grip points.

    Attributes:
        wheel_range_deg: the wheel turned within ±this, deg.
        offset_m: largest position offset from the grip point, m (a box, per axis).
        tilt_deg: largest extra rotation of the grip orientation, deg.
    """

    wheel_range_deg: float = 30.0
    offset_m: float = 0.025
    tilt_deg: float = 8.0


def _small_rotation(rng: np.random.Generator, max_angle: float) -> np.ndarray:
    axis = rng.normal(size=3)
    return rotation_about(axis / np.linalg.norm(axis), rng.uniform(-max_angle, max_angle))


def wheel_targets(
    rng: np.random.Generator,
    n: int,
    spread: TargetSpread = TargetSpread(),
    wheel: WheelGeometry | None = None,
    sides: tuple[str, ...] = ("left", "right"),
) -> list[dict[str, HandTarget]]:
    """``n`` sets of hand targets (one per side in ``sides``) around the grip points of the
    wheel turned to random angles (body frame)."""
    wheel = wheel or WheelGeometry()
    out = []
    for _ in range(n):
        angle = np.radians(rng.uniform(-spread.wheel_range_deg, spread.wheel_range_deg))
        pair = {}
        for side in sides:
            pos = wheel.grip_point(side, angle) + rng.uniform(-spread.offset_m, spread.offset_m, 3)
            rot = _small_rotation(rng, np.radians(spread.tilt_deg)) @ wheel.grip_rotation(
                side, angle
            )
            pair[side] = HandTarget.from_pose(side, pos, rot)
        out.append(pair)
    return out
