"""One rhythm-IK result as a record of the ``ik`` output format (docs/formats.md), with why a
target failed: out of reach, joint limits, or not converged."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bodyimage.posture.rhythm import RhythmIK, RhythmResult
from bodyimage.posture.target import HandTarget

#: Why a target was not reached (``failure`` of a result record; None when it was).
FAILURES = ("out_of_reach", "joint_limits", "not_converged")
#: A joint within this of a bound counts as at its limit, rad.
LIMIT_TOLERANCE = 1e-6


def joints_at_limit(rhythm: RhythmIK, result: RhythmResult, stage: str = "final") -> list[str]:
    """The arm's joints whose angle in ``stage`` (``final`` or ``fixed_scapula``, step 2's
    posture) lies at a bound of its range."""
    robot = rhythm.robot
    names = robot.arm_joints(result.side)
    q = getattr(result, stage).qpos[robot.qpos_index(names)]
    lim = robot.joint_limits(names)
    at = (q <= lim[:, 0] + LIMIT_TOLERANCE) | (q >= lim[:, 1] - LIMIT_TOLERANCE)
    return [n for n, a in zip(names, at, strict=True) if a]


def _blocking(rhythm: RhythmIK, result: RhythmResult) -> list[str]:
    """The joints step 2 moves (not the held scapula) at a bound in its closest posture."""
    held = rhythm.robot.scapula_joints(result.side)
    return [j for j in joints_at_limit(rhythm, result, "fixed_scapula") if j not in held]


def failure_reason(rhythm: RhythmIK, target: HandTarget, result: RhythmResult) -> str | None:
    """None if ``result`` converged; else ``out_of_reach`` (no posture of the arm, with the
    scapula where the procedure put it, reaches the target: exact chain geometry; in the coupled
    procedure with its coupled scapula joints free), ``joint_limits`` (the closest posture found
    has joints the IK moves, not the held scapula, at their limits) or ``not_converged``."""
    if result.converged:
        return None
    scapula = list(rhythm.held_joints(target.side))
    if rhythm.ik.out_of_reach(target, result.qpos, frozen=scapula):
        return "out_of_reach"
    free_at_limit = [j for j in joints_at_limit(rhythm, result) if j not in scapula]
    return "joint_limits" if free_at_limit else "not_converged"


def result_record(
    rhythm: RhythmIK, index: int, target: HandTarget, result: RhythmResult, time_s: float
) -> dict[str, Any]:
    """The ``ik`` output's record of target ``index`` (schema ``ik_result``)."""
    robot = rhythm.robot
    arm = robot.arm_joints(target.side)
    final = robot.as_dict(result.final.qpos, arm)
    fixed = robot.as_dict(result.fixed_scapula.qpos, arm)
    ori = result.final.orientation_error
    clipped = list(result.clipped)
    paper = result.procedure == "paper" and result.scapula
    step2 = result.fixed_scapula_converged
    return {
        "index": index,
        "arm": target.side,
        "converged": result.converged,
        "failure": failure_reason(rhythm, target, result),
        "position_error_m": result.final.position_error,
        "position_error_mm": 1000.0 * result.final.position_error,
        "orientation_error_rad": ori,
        "orientation_error_deg": None if ori is None else math.degrees(ori),
        "joint_angles_rad": final,
        "joint_angles_deg": {k: float(np.degrees(v)) for k, v in final.items()},
        "fixed_scapula_joint_angles_rad": fixed,
        "fixed_scapula_converged": step2 if paper else None,
        "fixed_scapula_joints_at_limit": _blocking(rhythm, result) if paper and not step2 else [],
        "joints_at_limit": joints_at_limit(rhythm, result),
        "clipped_scapula_joints": clipped,
        "rhythm_scale": result.rhythm_scale,
        "time_s": time_s,
        # Format 0's names, kept for old readers (radians).
        "joints": final,
        "stages": {"fixed_scapula": fixed, "final": final},
        "clipped": clipped,
    }
