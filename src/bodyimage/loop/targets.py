"""Hand targets of the tasks (docs/architecture.md, "Tasks"), made by the robot's software.

- The wheel: its grip points, turned, offset and tilted at random. The object's pose is known
  (``robot.wheel.WheelGeometry``, body frame).
- Reach: hand poses of postures drawn around keyframe ``initial`` (the task's average posture)
  with the scapula on the rhythm, so that a rhythm-consistent posture reaches each.
- The protocol of a run (the paper's steering, a reach task's tracking): 0 → +A → 0 → −A → 0,
  smooth ramps and holds (:func:`protocol_value`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bodyimage.posture.target import HandTarget
from bodyimage.robot.model import RobotModel
from bodyimage.robot.wheel import WheelGeometry
from bodyimage.transforms import rotation_about

#: The paper's protocol (§V): ramps of 2 s and holds of 1 s, s.
PROTOCOL_RAMP_S = 2.0
PROTOCOL_HOLD_S = 1.0


def protocol_duration(ramp_s: float, hold_s: float, segments: int) -> float:
    """The protocol's length, s: the first hold, then ``segments`` ramps with their holds."""
    return hold_s + segments * (ramp_s + hold_s)


def protocol_value(
    t: float, amplitude: float, ramp_s: float, hold_s: float, segments: int
) -> tuple[int, float]:
    """The paper's protocol at time ``t`` (s): after a hold, ``segments`` ramps (each ``ramp_s``
    then a hold of ``hold_s``) through 0 → +A → 0 → −A → 0 → …, each ramp a half cosine (zero
    velocity at both ends). Returns (the segment it is in, -1 before or after them; the value,
    in ``amplitude``'s unit)."""
    t = t - hold_s
    seg = ramp_s + hold_s
    if t <= 0 or t >= segments * seg:
        return -1, 0.0
    n, tau = divmod(t, seg)
    n = int(n)
    start, end = ((0.0, amplitude), (amplitude, 0.0), (0.0, -amplitude), (-amplitude, 0.0))[n % 4]
    frac = min(tau / ramp_s, 1.0)
    frac = 0.5 - 0.5 * np.cos(np.pi * frac)
    return n, float(start + (end - start) * frac)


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


def reach_targets(
    robot: RobotModel, rng: np.random.Generator, n: int, range_deg: float = 15.0
) -> list[dict[str, HandTarget]]:
    """``n`` sets of hand targets (one per arm) for the reach task (body frame).

    Each is the hand pose of a posture around keyframe ``initial``: every joint of the arm that
    is not the scapula's uniform within ±``range_deg`` of ``initial`` (within the joint's
    limits), each scapula joint at the rhythm ratio times its shoulder partner (the posture the
    rhythm IK itself makes), a scapula joint without a partner at ``initial``.
    """
    q0, lim = robot.keyframe("initial"), robot.joint_limits()
    half = np.radians(range_deg)
    out = []
    for _ in range(n):
        q = q0.copy()
        for side in robot.arms:
            scapula = set(robot.scapula_joints(side))
            free = robot.qpos_index([j for j in robot.arm_joints(side) if j not in scapula])
            q[free] = np.clip(q0[free] + rng.uniform(-half, half, len(free)), *lim[free].T)
            for blade, shoulder in robot.rhythm_pairs(side):
                i, k = robot.qpos_index([blade, shoulder])
                q[i] = np.clip(robot.rhythm_ratio * q[k], *lim[i])
        out.append(
            {
                s: HandTarget.from_pose(s, *robot.site_pose(q, robot.hand_site(s)))
                for s in robot.arms
            }
        )
    return out
