"""Hand targets: a pose of one arm's hand site in the body frame (Kengoro: ``{side}_hand_grip``
in the ``torso`` frame)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.formats import excerpt
from bodyimage.robot.model import SIDES, RobotModel

#: The farthest a hand target may lie from the body frame's origin, m. A humanoid's hand is
#: within its arm's reach of its shoulder, under 1 m (Kengoro's arm is about 0.6 m long, its
#: shoulders 0.2 m from the chest's origin), so no target that means anything comes near 10 m;
#: refusing beyond it keeps every number the IK computes from a target finite (a position of
#: 1e308 m made the hand's error overflow to infinity) and catches millimetres given for metres.
#: Checked on the targets a person gives (:meth:`HandTarget.from_dict`, the ``ik`` files).
MAX_REACH_M = 10.0
#: Below this norm a quaternion is taken for zero (no rotation can be read from it).
MIN_QUATERNION_NORM = 1e-9


def _vector(value: Any, length: int, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except OverflowError as exc:  # an integer beyond the largest float
        raise InvalidInputError(
            f"{what} holds a number too large for a float (above about 1.8e308)."
        ) from exc
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"{what} must be a list of {length} numbers; got {excerpt(value)}."
        ) from exc
    if arr.shape != (length,):
        raise InvalidInputError(f"{what} must have {length} numbers; got shape {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{what} contains NaN or infinite values: {excerpt(arr.tolist())}.")
    return arr


def _position(value: Any) -> np.ndarray:
    """A position (m) of at most :data:`MAX_REACH_M` from the origin, as an array."""
    arr = _vector(value, 3, "position")
    distance = math.hypot(*arr.tolist())  # no overflow, whatever the entries
    if distance > MAX_REACH_M:
        raise InvalidInputError(
            f"position {excerpt(arr.tolist())} is {distance:.3g} m from the body frame's origin; "
            f"a hand target lies within {MAX_REACH_M:g} m of it (a humanoid's reach is under "
            "1 m; positions are in metres)."
        )
    return arr


def _unit_quaternion(value: Any) -> np.ndarray:
    """``value`` (4 numbers) divided by its norm, computed without overflow: a quaternion with an
    entry beyond ±1e150, whose square overflows (``[1e308, 1e308, 0, 0]`` gave the norm inf and
    the quaternion zeros), is first divided by its largest magnitude; the others are normalised
    as ever, to the last bit (a norm below :data:`MIN_QUATERNION_NORM` is refused as zero)."""
    quat = _vector(value, 4, "quaternion")
    scale = float(np.max(np.abs(quat)))
    if scale >= 1e150:
        quat = quat / scale  # the largest entry is ±1: the norm is 1 to 2
    norm = float(np.linalg.norm(quat))
    if norm < MIN_QUATERNION_NORM:
        raise InvalidInputError("quaternion has zero norm; give [w, x, y, z] of a rotation.")
    return quat / norm


@dataclass(frozen=True)
class HandTarget:
    """Target pose of one hand's grip site, in the body frame.

    Attributes:
        side: ``left`` or ``right``: which arm (arms are named by their side, docs/robot.md),
            and so which hand site (Kengoro: ``{side}_hand_grip``).
        position: hand-site position in the body frame (m), shape (3,). A target read from a
            file (:meth:`from_dict`) lies within :data:`MAX_REACH_M` of the origin; one made in
            code may lie anywhere (a pose vision estimated far off is the IK's "not reached",
            not an error).
        quaternion: hand-site orientation in the body frame, ``[w, x, y, z]``, unit norm
            (normalised on construction), or None for a position-only target.
    """

    side: str
    position: np.ndarray
    quaternion: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.side not in SIDES:
            raise InvalidInputError(f"arm must be one of {list(SIDES)}; got {excerpt(self.side)}.")
        object.__setattr__(self, "position", _vector(self.position, 3, "position"))
        if self.quaternion is not None:
            object.__setattr__(self, "quaternion", _unit_quaternion(self.quaternion))

    @classmethod
    def from_pose(cls, side: str, position: np.ndarray, rotation: np.ndarray | None) -> HandTarget:
        """A target from a position (m) and a 3x3 rotation matrix (body frame), or None."""
        if rotation is None:
            return cls(side, position)
        rot = np.asarray(rotation, dtype=float)
        if rot.shape != (3, 3) or not np.all(np.isfinite(rot)):
            raise InvalidInputError(f"rotation must be a finite 3x3 matrix; got shape {rot.shape}.")
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rot.ravel())
        return cls(side, position, quat)

    @classmethod
    def from_dict(
        cls,
        obj: Any,
        index: int | None = None,
        arms: tuple[str, ...] = SIDES,
        where: str | None = None,
    ) -> HandTarget:
        """Parse ``{"arm", "position", "quaternion"?}``; errors name the target and field. The
        position lies within :data:`MAX_REACH_M` of the body frame's origin.

        ``arms`` are the arms a target may name (the robot's; default either side). ``where``
        starts every error message (default ``target {index}``; a file's reader gives its name
        and the target's index or line). Bad values are quoted by an excerpt
        (:func:`bodyimage.formats.excerpt`)."""
        if where is None:
            where = "target" if index is None else f"target {index}"
        if not isinstance(obj, Mapping):
            raise InvalidInputError(f"{where}: must be an object with 'arm' and 'position'.")
        unknown = sorted(str(k) for k in set(obj) - {"arm", "position", "quaternion"})
        if unknown:
            shown = ", ".join(excerpt(k) for k in unknown[:3])
            more = f" and {len(unknown) - 3} more" if len(unknown) > 3 else ""
            raise InvalidInputError(f"{where}: unknown field(s) {shown}{more}.")
        for key in ("arm", "position"):
            if key not in obj:
                raise InvalidInputError(f"{where}: field '{key}' is missing.")
        arm = obj["arm"]
        if not isinstance(arm, str) or arm not in arms:
            allowed = " or ".join(repr(a) for a in arms)
            raise InvalidInputError(f"{where}: field 'arm' must be {allowed}; got {excerpt(arm)}.")
        try:
            position = _position(_plain(obj["position"]))
        except InvalidInputError as exc:
            raise InvalidInputError(f"{where}: field 'position': {exc}") from exc
        quat = obj.get("quaternion")
        if quat is not None:
            try:
                quat = _vector(_plain(quat), 4, "quaternion")
                return cls(arm, position, quat)
            except InvalidInputError as exc:
                raise InvalidInputError(f"{where}: field 'quaternion': {exc}") from exc
        return cls(arm, position)

    @property
    def rotation(self) -> np.ndarray | None:
        """Target orientation as a 3x3 rotation matrix (body frame), or None."""
        if self.quaternion is None:
            return None
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, self.quaternion)
        return mat.reshape(3, 3)


def _plain(value: Any) -> Any:
    """Reject non-numeric JSON entries (strings, booleans, nested lists) before NumPy sees them."""
    if isinstance(value, list | tuple):
        for v in value:
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise InvalidInputError(f"entries must be numbers; got {excerpt(v)}.")
            if isinstance(v, float) and not math.isfinite(v):
                raise InvalidInputError(f"entries must be finite; got {v!r}.")
    return value


def fk_targets(
    robot: RobotModel, n: int, seed: int, orientation: bool = True
) -> tuple[list[HandTarget], np.ndarray]:
    """Reachable targets by FK of random configurations, the arms in turn (issue 3's test set).

    The scapula stays at keyframe ``initial``; every other arm joint is uniform in the middle 80%
    of its range.

    Returns:
        (targets, the full qpos (n, nq) each was made from).
    """
    rng = np.random.default_rng(seed)
    base = robot.keyframe("initial")
    targets, qs = [], []
    for i in range(n):
        side = robot.arms[i % len(robot.arms)]
        scapula = robot.scapula_joints(side)
        names = tuple(j for j in robot.arm_joints(side) if j not in scapula)
        lim = robot.joint_limits(names)
        width = lim[:, 1] - lim[:, 0]
        q = base.copy()
        q[robot.qpos_index(names)] = rng.uniform(lim[:, 0] + 0.1 * width, lim[:, 1] - 0.1 * width)
        pos, rot = robot.site_pose(q, robot.hand_site(side))
        targets.append(HandTarget.from_pose(side, pos, rot if orientation else None))
        qs.append(q)
    return targets, np.array(qs)
