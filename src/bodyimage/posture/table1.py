"""The paper's Table I: one hand target solved without and with the scapulohumeral rhythm."""

from __future__ import annotations

from typing import Any

import numpy as np

from bodyimage.posture.ik import IKResult
from bodyimage.posture.rhythm import DEFAULT_RHYTHM_RATIO, RhythmIK
from bodyimage.posture.target import HandTarget
from bodyimage.robot.model import RobotModel
from bodyimage.robot.wheel import WheelGeometry

# Table I's columns: scapula roll and yaw, shoulder roll and yaw, elbow.
TABLE1_JOINTS: tuple[str, ...] = (
    "scapula_roll",
    "scapula_yaw",
    "shoulder_roll",
    "shoulder_yaw",
    "elbow_pitch",
)


def table1(
    rhythm: RhythmIK | None = None,
    *,
    side: str = "right",
    wheel: WheelGeometry | None = None,
    ratio: float = DEFAULT_RHYTHM_RATIO,
) -> dict[str, Any]:
    """Table I for the hand target at the wheel's grip point (wheel angle 0), body frame.

    Args:
        rhythm: the rhythm solver (default: a new one with ``ratio``).
        side: which hand (the paper's table is the right hand).
        wheel: wheel geometry (default: :class:`WheelGeometry`).
        ratio: rhythm ratio ``A`` if ``rhythm`` is not given.

    Returns:
        A JSON-ready dict in SI units (rad, m): the target; ``rows``, one per line of the table
        (``label``, the Table I joints, ``hand_error_m``); for each of ``no_scapula`` (step 2)
        and ``with_scapula`` (step 4) the Table I joints, every joint of the arm, the hand
        errors and convergence; ``hand_distance_m`` between the two hand positions; and
        ``finding``: whether each glenohumeral/elbow angle is smaller in magnitude with the
        scapula.
    """
    rhythm = rhythm if rhythm is not None else RhythmIK(ratio=ratio)
    wheel = wheel if wheel is not None else WheelGeometry()
    robot = rhythm.robot
    target = HandTarget.from_pose(side, wheel.grip_point(side), wheel.grip_rotation(side))
    result = rhythm.solve(target)
    stages = {"no_scapula": result.fixed_scapula, "with_scapula": result.final}
    rows = {key: _stage(robot, side, stage) for key, stage in stages.items()}
    hands = {key: robot.site_pose(stage.qpos, f"{side}_hand_grip") for key, stage in stages.items()}
    distance = float(np.linalg.norm(hands["no_scapula"][0] - hands["with_scapula"][0]))
    rot = hands["no_scapula"][1].T @ hands["with_scapula"][1]
    angle = float(np.arccos(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0)))
    less = {
        j: abs(rows["with_scapula"]["table"][j]) < abs(rows["no_scapula"]["table"][j])
        for j in ("shoulder_roll", "shoulder_yaw", "elbow_pitch")
    }
    labels = {"no_scapula": "No scapula", "with_scapula": "With scapula"}
    table_rows = [
        {
            "label": labels[key],
            **rows[key]["table"],
            "hand_error_m": rows[key]["position_error_m"],
            "hand_orientation_error_rad": rows[key]["orientation_error_rad"],
        }
        for key in ("no_scapula", "with_scapula")
    ]
    return {
        "side": side,
        "rhythm_ratio": rhythm.ratio,
        "target": {
            "position": target.position.tolist(),
            "quaternion": target.quaternion.tolist(),
        },
        "rows": table_rows,
        **rows,
        "clipped": list(result.clipped),
        "hand_distance_m": distance,
        "hand_rotation_rad": angle,
        "finding": {"moves_less": less, "same_hand_pose": distance <= 1e-4},
    }


def _stage(robot: RobotModel, side: str, stage: IKResult) -> dict[str, Any]:
    """One stage's entry: the Table I joints, every arm joint (rad), errors, convergence."""
    q = stage.qpos
    return {
        "table": {j: float(q[robot.qpos_index(f"{side}_{j}")[0]]) for j in TABLE1_JOINTS},
        "joints": robot.as_dict(q, robot.arm_joints(side)),
        "converged": stage.converged,
        "position_error_m": stage.position_error,
        "orientation_error_rad": stage.orientation_error,
    }
