"""An ikpy chain of one arm, generated from the MJCF model, for the posture benchmark's ikpy peer.

The chain runs from the body frame (the description's ``body_frame`` body, Kengoro: ``torso``:
the frame of :class:`bodyimage.posture.HandTarget`) to the arm's hand site. The joints on that
path that the chain does not move (the scapula joints) are held at keyframe ``initial`` and
folded into the fixed transforms; every other arm joint becomes one revolute
``ikpy.link.URDFLink``, in chain order, with the joint's range as its bounds; a last fixed link
carries the hand site.

The transforms follow MuJoCo's ``mj_kinematics``: a body is placed by ``body_pos`` and
``body_quat`` in its parent's frame, and each hinge of the body, in order, turns the body's frame
about the joint axis through the joint anchor ``jnt_pos`` by ``qpos - qpos0``. A revolute link's
origin is then everything fixed since the previous joint (including its anchor offset), up to
this joint's anchor; the rotation about the axis of the ``qpos0`` reference is folded into the
origin too (rotations about one axis commute). Joints other than hinges are refused.

:func:`fk_agreement` checks a chain against MuJoCo's forward kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from ikpy.chain import Chain
from ikpy.link import OriginLink, URDFLink
from ikpy.utils.geometry import rotation_matrix_to_rpy

from bodyimage.exceptions import ModelError
from bodyimage.robot.model import RobotModel
from bodyimage.transforms import rotation_about, transform

_JOINT_KINDS = {0: "a free joint", 1: "a ball joint", 2: "a slide joint", 3: "a hinge"}


def _transform(pos: np.ndarray, quat: np.ndarray | None = None) -> np.ndarray:
    """4x4 homogeneous transform of a translation and a MuJoCo quaternion ``[w, x, y, z]``."""
    if quat is None:
        return transform(np.eye(3), pos)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=float))
    return transform(mat.reshape(3, 3), pos)


def _hinge(axis: np.ndarray, angle: float) -> np.ndarray:
    """The rotation of a hinge about its unit ``axis`` by ``angle`` (rad), as a 4x4 transform."""
    return transform(rotation_about(np.asarray(axis, dtype=float), float(angle)), np.zeros(3))


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) of the rotation between two rotation matrices; precise near zero (unlike the
    arccos of the trace): ``||a - b||_F = 2 sqrt(2) sin(angle / 2)``."""
    d = float(np.linalg.norm(np.asarray(a) - np.asarray(b)))
    return 2.0 * float(np.arcsin(min(d / (2.0 * np.sqrt(2.0)), 1.0)))


@dataclass(frozen=True)
class ArmChain:
    """An ikpy chain and how its joint vector maps to the model's qpos.

    Attributes:
        chain: the ikpy chain: origin link (the base body's frame), one revolute link per moving
            joint, a fixed link to the hand site.
        joints: the moving joints, in chain order.
        qpos_index: their qpos addresses.
        hold_qpos: the full qpos at which the other joints on the path are held (folded).
        base_body, hand_site: MuJoCo ids of the base body and the hand site.
    """

    chain: Chain
    joints: tuple[str, ...]
    qpos_index: np.ndarray
    hold_qpos: np.ndarray
    base_body: int
    hand_site: int

    def chain_vector(self, qpos: np.ndarray) -> np.ndarray:
        """ikpy's joint vector (one entry per link, 0 for the fixed ones) of a full qpos."""
        out = np.zeros(len(self.chain.links))
        out[1 : 1 + len(self.joints)] = np.asarray(qpos)[self.qpos_index]
        return out

    def qpos(self, vector: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """A full qpos: ``base`` (default: the held qpos), the chain's joints from ``vector``."""
        q = np.array(self.hold_qpos if base is None else base, dtype=float)
        q[self.qpos_index] = np.asarray(vector)[1 : 1 + len(self.joints)]
        return q

    def pose(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hand-site pose in the base body's frame by the chain: (position m, rotation 3x3)."""
        frame = self.chain.forward_kinematics(self.chain_vector(qpos))
        return frame[:3, 3].copy(), frame[:3, :3].copy()


def build_chain(
    model: mujoco.MjModel,
    base_body: str,
    joints: tuple[str, ...] | list[str],
    hand_site: str,
    hold_qpos: np.ndarray,
    name: str = "arm",
) -> ArmChain:
    """The ikpy chain from ``base_body``'s frame to ``hand_site``, moving ``joints``.

    Every other joint on the path is held at its ``hold_qpos`` value and folded into the fixed
    transforms.

    Raises:
        ModelError: a name is unknown; the site is not below the base body; a joint on the path
            is not a hinge; ``joints`` are not all on the path, in chain order.
    """

    def ident(obj: mujoco.mjtObj, what: str, label: str) -> int:
        i = mujoco.mj_name2id(model, obj, label)
        if i < 0:
            raise ModelError(f"ikpy chain: the model has no {what} {label!r}")
        return i

    base = ident(mujoco.mjtObj.mjOBJ_BODY, "body", base_body)
    site = ident(mujoco.mjtObj.mjOBJ_SITE, "site", hand_site)
    moving = [ident(mujoco.mjtObj.mjOBJ_JOINT, "joint", j) for j in joints]
    hold = np.asarray(hold_qpos, dtype=float)
    if hold.shape != (model.nq,):
        raise ModelError(f"ikpy chain: hold_qpos must have shape ({model.nq},); got {hold.shape}")

    path = []  # bodies from just below the base down to the site's body
    body = int(model.site_bodyid[site])
    while body != base:
        if body == 0:
            raise ModelError(f"ikpy chain: site {hand_site!r} is not below body {base_body!r}")
        path.append(body)
        body = int(model.body_parentid[body])
    path.reverse()

    links: list = [OriginLink()]
    found: list[int] = []
    pending = np.eye(4)  # fixed transform since the last revolute link
    for body in path:
        pending = pending @ _transform(model.body_pos[body], model.body_quat[body])
        for j in range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body]):
            jname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint {j}"
            if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                kind = _JOINT_KINDS.get(int(model.jnt_type[j]), f"of type {model.jnt_type[j]}")
                raise ModelError(
                    f"ikpy chain: joint {jname!r} between {base_body!r} and {hand_site!r} is "
                    f"{kind}, not a hinge; the chain has revolute links only"
                )
            adr = int(model.jnt_qposadr[j])
            anchor, axis = model.jnt_pos[j], model.jnt_axis[j]
            if j in moving:
                origin = pending @ _transform(anchor) @ _hinge(axis, -model.qpos0[adr])
                lo, hi = model.jnt_range[j] if model.jnt_limited[j] else (-np.inf, np.inf)
                links.append(
                    URDFLink(
                        name=jname,
                        origin_translation=origin[:3, 3],
                        origin_orientation=rotation_matrix_to_rpy(origin[:3, :3]),
                        rotation=np.asarray(axis, dtype=float),
                        bounds=(float(lo), float(hi)),
                    )
                )
                found.append(j)
                pending = _transform(-anchor)
            else:  # held: fold its rotation at hold_qpos into the fixed transform
                pending = (
                    pending
                    @ _transform(anchor)
                    @ _hinge(axis, hold[adr] - model.qpos0[adr])
                    @ _transform(-anchor)
                )
    if found != moving:
        raise ModelError(
            f"ikpy chain: the joints {list(joints)} must all lie between {base_body!r} and "
            f"{hand_site!r}, in chain order"
        )
    pending = pending @ _transform(model.site_pos[site], model.site_quat[site])
    links.append(
        URDFLink(
            name=hand_site,
            origin_translation=pending[:3, 3],
            origin_orientation=rotation_matrix_to_rpy(pending[:3, :3]),
            joint_type="fixed",
        )
    )
    mask = [False] + [True] * len(moving) + [False]
    return ArmChain(
        chain=Chain(links, active_links_mask=mask, name=name),
        joints=tuple(joints),
        qpos_index=np.array([model.jnt_qposadr[j] for j in moving], dtype=int),
        hold_qpos=hold.copy(),
        base_body=base,
        hand_site=site,
    )


def arm_chain(robot: RobotModel, side: str) -> ArmChain:
    """The chain of one arm: body frame to hand site, the scapula held at keyframe ``initial``,
    the other arm joints moving."""
    scapula = robot.scapula_joints(side)
    return build_chain(
        robot.model,
        robot.body_frame,
        tuple(j for j in robot.arm_joints(side) if j not in scapula),
        robot.hand_site(side),
        robot.keyframe("initial"),
        name=f"{side}_arm",
    )


def fk_agreement(
    model: mujoco.MjModel, arm: ArmChain, n: int = 100, seed: int = 0
) -> tuple[float, float]:
    """Largest (position m, rotation rad) difference between the chain's hand-site pose and
    MuJoCo's (``mj_kinematics``, in the base body's frame) over ``n`` random configurations: the
    chain's joints uniform within their ranges, every other joint at the held qpos."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    bounds = np.array([link.bounds for link in arm.chain.links[1 : 1 + len(arm.joints)]])
    bounds = np.where(np.isfinite(bounds), bounds, np.sign(bounds) * np.pi)
    worst_pos = worst_rot = 0.0
    for _ in range(n):
        q = arm.qpos(np.r_[0.0, rng.uniform(bounds[:, 0], bounds[:, 1]), 0.0])
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        r_wb = data.xmat[arm.base_body].reshape(3, 3)
        pos = r_wb.T @ (data.site_xpos[arm.hand_site] - data.xpos[arm.base_body])
        rot = r_wb.T @ data.site_xmat[arm.hand_site].reshape(3, 3)
        ik_pos, ik_rot = arm.pose(q)
        worst_pos = max(worst_pos, float(np.linalg.norm(ik_pos - pos)))
        worst_rot = max(worst_rot, rotation_angle(ik_rot, rot))
    return worst_pos, worst_rot
