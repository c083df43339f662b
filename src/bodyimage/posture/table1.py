"""The paper's Table I: one hand target solved without and with the scapulohumeral rhythm."""

from __future__ import annotations

from typing import Any

import numpy as np

from bodyimage.formats import FORMAT_VERSION, tidy
from bodyimage.posture.ik import IKResult
from bodyimage.posture.rhythm import RhythmIK
from bodyimage.posture.target import HandTarget
from bodyimage.robot.model import RobotModel
from bodyimage.robot.wheel import WheelGeometry

#: Kengoro's Table I columns, as the paper has them: scapula roll and yaw, shoulder roll and yaw,
#: elbow (each robot's columns are in its description, ``table1.columns``).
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
    side: str | None = None,
    wheel: WheelGeometry | None = None,
    ratio: float | None = None,
) -> dict[str, Any]:
    """Table I for one hand target, body frame: the robot description's (``table1``; Kengoro's
    is the wheel's grip point at wheel angle 0).

    Args:
        rhythm: the rhythm solver (default: a new one on Kengoro with ``ratio``).
        side: which hand (default: the description's; the paper's table is the right hand).
        wheel: wheel geometry, for a ``wheel`` target (default: :class:`WheelGeometry`).
        ratio: rhythm ratio ``A`` if ``rhythm`` is not given (default: the description's).

    Returns:
        The ``bodyimage table1`` JSON document (schema ``table1``, docs/formats.md), each number's
        unit in its key: ``format_version``; the robot, side and rhythm ratio; the target;
        ``columns`` (the description's column names) and ``column_joints`` (the joint of each);
        ``rows``, one per line of the table (``label``, the columns' ``angles_rad`` and
        ``angles_deg``, the hand errors); for each of ``no_scapula`` (step 2) and
        ``with_scapula`` (step 4) every joint of the arm, the hand errors and convergence;
        ``hand_distance_m`` and ``hand_rotation_rad`` between the two hand poses; and
        ``finding``: whether each column's angle outside the scapula (Kengoro: glenohumeral and
        elbow) is smaller in magnitude with the scapula, and whether the hand pose is the same.
    """
    rhythm = rhythm if rhythm is not None else RhythmIK(ratio=ratio)
    robot = rhythm.robot
    spec = robot.table1
    side = spec.side if side is None else robot.check_side(side)
    columns = {label: robot.arm_joint(side, label) for label in spec.columns}
    target = _target(robot, side, spec.target, wheel)
    result = rhythm.solve(target)
    stages = {"no_scapula": result.fixed_scapula, "with_scapula": result.final}
    angles = {
        key: {label: float(stage.qpos[robot.qpos_index(j)[0]]) for label, j in columns.items()}
        for key, stage in stages.items()
    }
    site = robot.hand_site(side)
    hands = {key: robot.site_pose(stage.qpos, site) for key, stage in stages.items()}
    distance = float(np.linalg.norm(hands["no_scapula"][0] - hands["with_scapula"][0]))
    rot = hands["no_scapula"][1].T @ hands["with_scapula"][1]
    angle = float(np.arccos(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0)))
    scapula = robot.scapula_joints(side)
    less = {
        label: abs(angles["with_scapula"][label]) < abs(angles["no_scapula"][label])
        for label, joint in columns.items()
        if joint not in scapula
    }
    return {
        "format_version": FORMAT_VERSION,
        "robot": robot.name,
        "side": side,
        "rhythm_ratio": rhythm.ratio,
        "target": {
            "position_m": target.position.tolist(),
            "quaternion": None if target.quaternion is None else target.quaternion.tolist(),
        },
        "columns": list(columns),
        "column_joints": columns,
        "rows": _rows(stages, angles),
        **{key: _stage(robot, side, stage) for key, stage in stages.items()},
        "clipped_scapula_joints": list(result.clipped),
        "hand_distance_m": distance,
        "hand_rotation_rad": angle,
        "finding": {"moves_less": less, "same_hand_pose": distance <= 1e-4},
    }


def _rows(stages: dict[str, Any], angles: dict[str, dict[str, float]]) -> list[dict[str, Any]]:
    """The table's lines: each stage's column angles (rad and deg) and hand errors."""
    labels = {"no_scapula": "No scapula", "with_scapula": "With scapula"}
    return [
        {
            "label": labels[key],
            "angles_rad": angles[key],
            "angles_deg": {
                label: tidy(np.degrees(a), places=9) for label, a in angles[key].items()
            },
            "hand_error_m": stage.position_error,
            "hand_error_mm": stage.position_error * 1e3,
            "hand_orientation_error_rad": stage.orientation_error,
        }
        for key, stage in stages.items()
    ]


def _target(robot: RobotModel, side: str, spec, wheel: WheelGeometry | None) -> HandTarget:
    """Table I's hand target (body frame) from the description's ``table1.target``."""
    if spec == "wheel":
        wheel = wheel if wheel is not None else WheelGeometry()
        return HandTarget.from_pose(side, wheel.grip_point(side), wheel.grip_rotation(side))
    if spec == "initial":
        pos, rot = robot.site_pose(robot.keyframe("initial"), robot.hand_site(side))
        return HandTarget.from_pose(side, pos, rot)
    position, quaternion = spec
    return HandTarget(side, position, quaternion)


def _stage(robot: RobotModel, side: str, stage: IKResult) -> dict[str, Any]:
    """One stage's entry: every arm joint (rad), the hand's errors, convergence."""
    return {
        "joint_angles_rad": robot.as_dict(stage.qpos, robot.arm_joints(side)),
        "converged": stage.converged,
        "position_error_m": stage.position_error,
        "orientation_error_rad": stage.orientation_error,
    }
