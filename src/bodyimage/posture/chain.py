"""One arm as the IK sees it: its joints, their limits, the hand site and the chain's geometry."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np

from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.robot.model import RobotModel


@dataclass(frozen=True)
class MaskPlan:
    """The arrays of one free-joint mask of an arm: arm-length flags, full-length (nv) bounds.

    Attributes:
        free: the arm joints that move (bool, arm order).
        frozen: the arm joints that do not (bool, arm order).
        all_free: whether every arm joint moves.
        frozen_runs: dof ranges ``[a, b)`` of the arm's frozen joints.
        frozen_array: the same as an (runs, 2) integer array (for the compiled iteration).
        lo_free: lower bounds (rad) of the free joints, −inf at every other dof (nv,).
        hi_free: upper bounds (rad) of the free joints, +inf at every other dof (nv,).
    """

    free: np.ndarray
    frozen: np.ndarray
    all_free: bool
    frozen_runs: tuple[tuple[int, int], ...]
    frozen_array: np.ndarray
    lo_free: np.ndarray
    hi_free: np.ndarray


class ReachBounds(NamedTuple):
    """Distance bounds of a serial chain of hinges, from the first free joint to the wrist.

    Attributes:
        joint: MuJoCo id of the first free joint, whose anchor stays where the start puts it.
        minimum: least distance (m) of the last joint's anchor from that anchor.
        maximum: greatest distance (m), all segments in line.
    """

    joint: int
    minimum: float
    maximum: float


class ArmChain:
    """The joints of one arm, in chain order, and the hand site the IK moves.

    Args:
        robot: the robot model; the chain lives on its kinematic skeleton
            (:attr:`RobotModel.kinematic_skeleton`).
        side: ``left`` or ``right``.
        qpos: posture (nq,) at which the chain's fixed geometry (segment lengths, wrist centre
            in the hand frame) is measured, in rad; any posture gives the same up to rounding.

    Attributes:
        side: the arm.
        names: the arm's joint names, scapula to wrist.
        qadr: their qpos (and dof) addresses, contiguous.
        qslice: the same as a slice of qpos.
        lo, hi: joint ranges (rad), arm order.
        site: MuJoCo id of the arm's hand site (Kengoro: ``{side}_hand_grip``).
        site_body: id of the site's body.
        site_rotated: whether the site is rotated on its body (else its orientation is the
            body's).
        segments: distances (m) between consecutive joint anchors, or None when the reach
            test does not apply (see :meth:`reach_bounds`).
        wrist_in_site: the last joint's anchor in the site frame (m), when ``segments`` is set.
    """

    def __init__(self, robot: RobotModel, side: str, qpos: np.ndarray):
        model = robot.kinematic_skeleton
        if model.nq != model.nv:
            raise InvalidInputError("HandIK needs one dof per joint (hinge or slide joints).")
        self.model = model
        self.side = side
        self.names = tuple(robot.arm_joints(side))
        self.qadr = robot.qpos_index(self.names)
        n = len(self.qadr)
        if not np.array_equal(self.qadr, np.arange(self.qadr[0], self.qadr[0] + n)):
            raise InvalidInputError(f"The {side} arm's joints must be contiguous in qpos.")
        self.qslice = slice(int(self.qadr[0]), int(self.qadr[0]) + n)
        self.nv = int(model.nv)
        self._all_joints = tuple(robot.joint_names)
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, robot.hand_site(side))
        self.site_body = int(model.site_bodyid[self.site])
        self.site_rotated = not np.allclose(model.site_quat[self.site], [1, 0, 0, 0], atol=0.0)
        lim = robot.joint_limits(self.names)
        self.lo, self.hi = lim[:, 0].copy(), lim[:, 1].copy()
        self.home = robot.keyframe("home")[self.qadr]
        self.joint_ids = [model.jnt_qposadr.tolist().index(int(a)) for a in self.qadr]
        self.segments: np.ndarray | None = None
        self.wrist_in_site = np.zeros(3)
        self.wrist_distance = 0.0
        self._measure(qpos)
        self._plans: dict[bytes, MaskPlan] = {}
        self._masks: dict[tuple[str, ...], np.ndarray] = {}
        self._reach: dict[bytes, ReachBounds | None] = {}

    def __len__(self) -> int:
        return len(self.names)

    def _measure(self, qpos: np.ndarray) -> None:
        """Segment lengths and the wrist centre in the site frame, if the arm is a hinge chain.

        The reach test applies only if the joints on the path from the root to the site's body
        are exactly the arm's joints, in chain order, and all are hinges.
        """
        model = self.model
        body, path = self.site_body, []
        while body > 0:
            first, count = int(model.body_jntadr[body]), int(model.body_jntnum[body])
            path[:0] = list(range(first, first + count))
            body = int(model.body_parentid[body])
        hinge = mujoco.mjtJoint.mjJNT_HINGE
        if path != self.joint_ids or any(model.jnt_type[j] != hinge for j in path):
            return
        data = mujoco.MjData(model)
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        anchors = data.xanchor[self.joint_ids]
        self.segments = np.linalg.norm(np.diff(anchors, axis=0), axis=1)
        # The last anchor in the site frame: fixed, since no joint lies between them.
        rel = anchors[-1] - data.site_xpos[self.site]
        self.wrist_in_site = data.site_xmat[self.site].reshape(3, 3).T @ rel
        self.wrist_distance = float(np.linalg.norm(self.wrist_in_site))

    def free_mask(self, frozen: Iterable[str] = ()) -> np.ndarray:
        """1.0 for each arm joint that may move, 0.0 for the ``frozen`` ones (read-only, cached).

        Raises:
            InvalidInputError: a frozen joint of the robot that is not in this arm.
            UnknownNameError: a frozen name that is no joint of the robot.
        """
        key = tuple(frozen)
        mask = self._masks.get(key)
        if mask is None:
            mask = np.ones(len(self.names))
            for name in key:
                if name not in self.names:
                    if name in self._all_joints:
                        raise InvalidInputError(
                            f"Frozen joint {name!r} is not a joint of the {self.side} arm; the "
                            "other arm never moves in a one-arm solve."
                        )
                    raise UnknownNameError("joint", name, self._all_joints)
                mask[self.names.index(name)] = 0.0
            mask.flags.writeable = False
            self._masks[key] = mask
        return mask

    def mask_plan(self, mask: np.ndarray) -> MaskPlan:
        """The arrays of a free-joint mask of this arm (cached)."""
        key = mask.tobytes()
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = self._plan(mask > 0)
        return plan

    def _plan(self, free: np.ndarray) -> MaskPlan:
        runs: list[list[int]] = []
        first = self.qslice.start
        for k, f in enumerate(free.tolist()):
            if f:
                continue
            if runs and runs[-1][1] == first + k:
                runs[-1][1] += 1
            else:
                runs.append([first + k, first + k + 1])
        lo_free = np.full(self.nv, -np.inf)
        hi_free = np.full(self.nv, np.inf)
        lo_free[self.qslice] = np.where(free, self.lo, -np.inf)
        hi_free[self.qslice] = np.where(free, self.hi, np.inf)
        return MaskPlan(
            free=free,
            frozen=~free,
            all_free=bool(free.all()),
            frozen_runs=tuple((a, b) for a, b in runs),
            frozen_array=np.array(runs, dtype=np.int64).reshape(-1, 2),
            lo_free=lo_free,
            hi_free=hi_free,
        )

    def reach_bounds(self, mask: np.ndarray) -> ReachBounds | None:
        """Reach of the chain from its first free joint (see :meth:`out_of_reach`), or None.

        None when the arm is no serial chain of hinges or no joint is free. Cached per mask.
        """
        key = mask.tobytes()
        if key not in self._reach:
            free = np.flatnonzero(mask > 0)
            bounds = None
            if self.segments is not None and free.size:
                seg = self.segments[free[0] :]
                total = float(seg.sum())
                longest = float(seg.max()) if seg.size else 0.0
                minimum = max(0.0, 2.0 * longest - total)
                bounds = ReachBounds(self.joint_ids[free[0]], minimum, total)
            self._reach[key] = bounds
        return self._reach[key]

    def out_of_reach(
        self,
        data: mujoco.MjData,
        start: np.ndarray,
        mask: np.ndarray,
        position: np.ndarray,
        quaternion: np.ndarray | None,
        tolerances: tuple[float, float, float],
    ) -> bool:
        """Whether no posture that moves only ``mask``'s free joints from ``start`` reaches
        the world-frame target (``position`` in m, ``quaternion`` ``[w, x, y, z]`` or None).

        Exact geometry of the serial chain of hinges: the anchor ``A`` of the first free joint
        stays where ``start`` puts it, the distance between consecutive joint anchors never
        changes, and the anchor ``H`` of the last joint (the wrist centre) is rigid in the site
        frame, at ``h`` there. By the triangle inequality ``|H − A|`` lies in
        ``[minimum, maximum]`` of :meth:`reach_bounds` for every posture. A result within the
        tolerances has ``H`` within ``tol_p + tol_o·|h|`` of the ``H`` the target pose implies
        (``|h| + tol_p`` of the target position for a position-only target), so a target
        farther than that (plus ``slack`` for rounding) from the reachable shell cannot
        converge from any start. ``tolerances`` is ``(tol_p (m), tol_o (rad), slack (m))``.
        Runs the kinematics of ``start`` in ``data`` (on this chain's model).
        """
        bounds = self.reach_bounds(mask)
        if bounds is None:
            return False
        tol_p, tol_o, rounding = tolerances
        data.qpos[:] = start
        mujoco.mj_kinematics(self.model, data)
        anchor = data.xanchor[bounds.joint]
        if quaternion is not None:
            wrist = np.zeros(3)
            mujoco.mju_rotVecQuat(wrist, self.wrist_in_site, quaternion)
            wrist += position
            slack = tol_p + tol_o * self.wrist_distance
        else:
            wrist = position
            slack = tol_p + self.wrist_distance
        dist = float(np.linalg.norm(wrist - anchor))
        slack += rounding
        return dist > bounds.maximum + slack or dist < bounds.minimum - slack
