"""Where a person puts the robot's arms at the start of the initial-posture procedure (§IV-A).

The person puts the hands on the wheel at 9 and 3 o'clock in the task's average posture (keyframe
``initial``). The hands end up on the rim, a few mm from the nominal grip points, but the
redundant rest of the posture (how far the scapula is raised, how the elbow hangs) is only
judged by eye: each joint is off by a few degrees (a person judging a robot's scapula by eye
under its cover does no better than ~3°, and on an elbow that hangs free ~2°; 3° per joint, one
sigma), then the arm closes onto the rim. Modelled as q_place = the joint angles nearest to
``initial`` + N(0, 3°) that put ``{side}_hand_grip`` on a point N(0, 3 mm) along the rim and
N(0, 1.5 mm) across it from the nominal grip point (a hand closed on a 30 mm tube sits within a
few mm of where it was meant to). Every spread scales with the severity; the across-rim offset
stays within the hand's channel (ACROSS_RIM_CLIP).
"""

from __future__ import annotations

import mujoco
import numpy as np

from bodyimage.robot.model import RobotModel
from bodyimage.robot.wheel import WheelGeometry

JOINT_STD = np.radians(3.0)  # rad, per joint
ALONG_RIM_STD = 0.003  # m
ACROSS_RIM_STD = 0.0015  # m
#: Across the rim the person seats the tube in the palm: the hand's channel bounds the error at
#: any severity (the fingers find a tube up to ~5 mm off the grip site).
ACROSS_RIM_CLIP = 0.003  # m


def placement_posture(
    robot: RobotModel,
    rng: np.random.Generator | None,
    geometry: WheelGeometry | None = None,
    iterations: int = 30,
    severity: float = 1.0,
    on_wheel: bool = True,
) -> np.ndarray:
    """The posture the person places, as a nominal qpos (rad).

    Args:
        robot: nominal robot (its kinematics are the actual robot's: bones are rigid).
        rng: the person's errors; None places exactly at keyframe ``initial``.
        severity: scale of the person's errors (0 places exactly).
        geometry: the wheel.
        iterations: damped least-squares iterations per arm.
        on_wheel: the hands close on the rim (the wheel task); False: the arms stay where the
            person's errors put them (the reach task, which has no rim to close on).
    """
    q0 = robot.keyframe("initial")
    if rng is None or severity == 0.0:
        return q0
    g = geometry or WheelGeometry()
    m = robot.model
    d = mujoco.MjData(m)
    lim = robot.joint_limits()
    q = q0.copy()
    clip = ACROSS_RIM_CLIP
    for side in robot.arms:
        idx = robot.qpos_index(robot.arm_joints(side))
        dq0 = severity * rng.normal(0.0, JOINT_STD, len(idx))
        q[idx] = np.clip(q0[idx] + dq0, lim[idx, 0], lim[idx, 1])
        if not on_wheel:
            continue
        _, rot = g.pose(0.0)
        radial = g.grip_point(side) - g.centre
        radial /= np.linalg.norm(radial)
        axial = rot[:, 2]
        tangent = np.cross(axial, radial)
        target = (
            g.grip_point(side)
            + tangent * severity * rng.normal(0.0, ALONG_RIM_STD)
            + radial * np.clip(severity * rng.normal(0.0, ACROSS_RIM_STD), -clip, clip)
            + axial * np.clip(severity * rng.normal(0.0, ACROSS_RIM_STD), -clip, clip)
        )
        sid = robot.site_id(robot.hand_site(side))
        jac = np.zeros((3, m.nv))
        for _ in range(iterations):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            pos, _ = robot.in_body_frame(d, d.site_xpos[sid], np.eye(3))
            err = target - pos
            if np.linalg.norm(err) < 1e-6:
                break
            mujoco.mj_jacSite(m, d, jac, None, sid)
            r_wb = d.xmat[robot.body_id(robot.body_frame)].reshape(3, 3)
            j = (r_wb.T @ jac)[:, idx]
            dq = j.T @ np.linalg.solve(j @ j.T + 1e-6 * np.eye(3), err)
            q[idx] = np.clip(q[idx] + dq, lim[idx, 0], lim[idx, 1])
    return q
