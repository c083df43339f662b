"""True versus apparent posture: which part of a joint error moves the hand.

The shoulder complex is redundant: an arm of 10 joints (3 scapula, 3 glenohumeral, elbow, 3
servo) places a 6-D hand pose, so joint errors in the hand Jacobian's null space leave the hand
where it is. A body image taught by a hand-pose estimate can only learn the part of the error
that moves the hand. :func:`split_joint_error` splits an error into those two parts at the
target posture (first order, on the nominal model), for the learning metrics.

Task-space weights: hand position in m, orientation in rad times :data:`ORIENTATION_LENGTH`
(an orientation error of 1 rad counts like 0.1 m of position: the hand's size).
"""

from __future__ import annotations

import mujoco
import numpy as np

from bodyimage.robot.model import RobotModel

ORIENTATION_LENGTH = 0.1  # m per rad


class JointErrorSplit:
    """Splits arm joint errors into the part that moves the hand and the null-space part.

    Args:
        robot: the nominal robot (its kinematics are the actual robot's: bones are rigid).
    """

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.model = robot.model
        self.data = mujoco.MjData(self.model)
        self._arm = {s: robot.qpos_index(robot.arm_joints(s)) for s in robot.arms}
        joint_id = {
            s: [
                mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j)
                for j in robot.arm_joints(s)
            ]
            for s in robot.arms
        }
        self._dof = {s: self.model.jnt_dofadr[ids] for s, ids in joint_id.items()}
        self._site = {s: robot.site_id(robot.hand_site(s)) for s in robot.arms}

    def split(
        self, theta: np.ndarray, error: np.ndarray, side: str
    ) -> tuple[np.ndarray, np.ndarray]:
        """(moves the hand, null space), each (n_arm,) rad, of ``error`` (n_arm,) rad on
        ``side``'s arm joints (``robot.arm_joints`` order) at posture ``theta`` (nq,) rad."""
        m, d = self.model, self.data
        d.qpos[:] = theta
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, self._site[side])
        dof = self._dof[side]
        jac = np.vstack([jp[:, dof], ORIENTATION_LENGTH * jr[:, dof]])
        moving = np.linalg.pinv(jac) @ (jac @ error)
        return moving, error - moving
