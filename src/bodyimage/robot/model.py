"""RobotModel: the nominal (geometric) robot model and what follows from it alone.

A MuJoCo model plus its robot description (:mod:`bodyimage.robot.description`,
docs/robot.md): which joints form each arm, the scapula joints and their rhythm partners, the
muscle groups, the body frame, the head camera, the servo joints and the tension limits. The
default is Kengoro (``kengoro.xml`` with ``kengoro.toml``). Frames: x forward, y left, z up;
the body frame is the description's ``body_frame`` body (Kengoro: ``torso``).
"""

from __future__ import annotations

import filecmp
from dataclasses import replace
from functools import cache, cached_property
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from bodyimage.exceptions import InvalidInputError, ModelError, UnknownNameError
from bodyimage.robot.couplings import (
    JointCoupling,
    apply_couplings,
    joint_couplings,
    other_equalities,
)
from bodyimage.robot.description import (
    ARM_NAMES,
    DOC,
    ArmDescription,
    MuscleGroup,
    RobotDescription,
    Table1Description,
    arm_joint,
    kengoro_description,
    load_description,
)
from bodyimage.robot.tendons import moment_arms_at, positively_spans

__all__ = [
    "SIDES",
    "MuscleGroup",
    "RobotModel",
    "check_side",
    "default_model_path",
    "default_scene_path",
]

#: The names an arm can have: the side of the body it is on (docs/robot.md, "Arms").
SIDES: tuple[str, ...] = ARM_NAMES
#: A moment arm below this (m) counts as none: a muscle that does not cross the joint.
MOMENT_ARM_ZERO = 1e-9


def default_model_path() -> Path:
    """Path of the packaged nominal model ``kengoro.xml``."""
    return Path(str(resources.files("bodyimage.robot").joinpath("kengoro.xml")))


def default_scene_path() -> Path:
    """Path of the packaged scene (robot, floor, light, seat)."""
    return Path(str(resources.files("bodyimage.robot").joinpath("scene.xml")))


def check_side(side: str) -> str:
    """Return ``side`` if it can name an arm (``left`` or ``right``); raise otherwise."""
    if side not in SIDES:
        raise UnknownNameError("side", side, SIDES)
    return side


class RobotModel:
    """The nominal robot: a MuJoCo model plus its robot description (docs/robot.md).

    Args:
        path: MJCF file; defaults to the description's model.
        model: an already compiled model (for example a scene); takes precedence over ``path``.
        description: the robot description; defaults to Kengoro's.

    Raises:
        ModelError: the model file is missing or does not load, or the model and the
            description do not fit together (the message names the description's entry).
    """

    def __init__(
        self,
        path: str | Path | None = None,
        model: mujoco.MjModel | None = None,
        *,
        description: RobotDescription | None = None,
    ):
        self.description = description if description is not None else kengoro_description()
        if model is None:
            path = Path(path) if path is not None else self.description.model
            if not path.is_file():
                raise ModelError(f"Robot model file not found: {path}")
            try:
                model = mujoco.MjModel.from_xml_path(str(path))
            except ValueError as exc:
                raise ModelError(f"Could not load robot model {path}: {exc}") from exc
        self.path = path
        self.model = model
        self._arms = {arm.side: arm for arm in self.description.arms}
        self._groups = {g.name: g for g in self.description.groups}
        self._check()

    @classmethod
    def from_file(cls, path: str | Path) -> RobotModel:
        """The robot of a description file (TOML, docs/robot.md) and the model it names."""
        return cls(description=load_description(path))

    # ----------------------------------------------------------------------------- names
    def _names(self, obj: mujoco.mjtObj, count: int) -> tuple[str, ...]:
        return tuple(mujoco.mj_id2name(self.model, obj, i) or "" for i in range(count))

    @cached_property
    def joint_names(self) -> tuple[str, ...]:
        """All joint names in qpos order."""
        return self._names(mujoco.mjtObj.mjOBJ_JOINT, self.model.njnt)

    @cached_property
    def muscle_names(self) -> tuple[str, ...]:
        """All muscle (spatial tendon) names, in tendon order."""
        return self._names(mujoco.mjtObj.mjOBJ_TENDON, self.model.ntendon)

    @cached_property
    def site_names(self) -> tuple[str, ...]:
        return self._names(mujoco.mjtObj.mjOBJ_SITE, self.model.nsite)

    @cached_property
    def body_names(self) -> tuple[str, ...]:
        return self._names(mujoco.mjtObj.mjOBJ_BODY, self.model.nbody)

    @cached_property
    def keyframe_names(self) -> tuple[str, ...]:
        return self._names(mujoco.mjtObj.mjOBJ_KEY, self.model.nkey)

    @property
    def name(self) -> str:
        """The robot's name (its description's)."""
        return self.description.name

    @property
    def body_frame(self) -> str:
        """The body whose frame is the body frame (Kengoro: ``torso``)."""
        return self.description.body_frame

    @property
    def head_camera(self) -> str:
        """The camera vision looks through (Kengoro: ``head_camera``)."""
        return self.description.head_camera

    @property
    def arms(self) -> tuple[str, ...]:
        """The arms' names (their sides), in the description's order."""
        return tuple(self._arms)

    @property
    def groups(self) -> dict[str, MuscleGroup]:
        """The muscle groups, in the description's order (Kengoro: ``{side}_scapula`` and
        ``{side}_arm``)."""
        return self._groups

    def group(self, name: str) -> MuscleGroup:
        if name not in self._groups:
            raise UnknownNameError("muscle group", name, self._groups)
        return self._groups[name]

    def arm(self, side: str) -> ArmDescription:
        """The description of the arm on ``side``."""
        arm = self._arms.get(side)
        if arm is None:
            raise UnknownNameError("side", side, self._arms)
        return arm

    def check_side(self, side: str) -> str:
        """Return ``side`` if the robot has an arm there; raise otherwise."""
        return self.arm(side).side

    def arm_joints(self, side: str) -> tuple[str, ...]:
        """The joints of one arm, from the body outward, in chain order."""
        return self.arm(side).joints

    def arm_joint(self, side: str, name: str) -> str:
        """The joint of ``side``'s arm that ``name`` means: ``name`` itself, or ``{side}_{name}``
        (so that Kengoro's ``scapula_roll`` names the scapula roll of either arm)."""
        joint = arm_joint(self.arm(side), name)
        if joint is None:
            raise UnknownNameError(f"joint of the {side} arm", name, self.arm_joints(side))
        return joint

    def scapula_joints(self, side: str) -> tuple[str, ...]:
        """The scapula (shoulder girdle) joints of one arm."""
        return self.arm(side).scapula

    def servo_joints(self, side: str) -> tuple[str, ...]:
        """Joints of one arm driven by position servos (not learned)."""
        return self.arm(side).servos

    def hand_site(self, side: str) -> str:
        """The site of one arm's hand that the IK moves (Kengoro: ``{side}_hand_grip``)."""
        return self.arm(side).hand_site

    def rhythm_pairs(self, side: str) -> tuple[tuple[str, str], ...]:
        """(scapula joint, shoulder joint) pairs of the scapulohumeral rhythm of one arm: the
        description's, or with ``rhythm = "model"`` each coupled scapula joint and its partner
        (:meth:`rhythm_couplings`)."""
        if self.arm(side).rhythm_model:
            return tuple((c.joint, c.partner) for c in self.rhythm_couplings(side))  # type: ignore[misc]
        return self.arm(side).rhythm

    def rhythm_couplings(self, side: str) -> tuple[JointCoupling, ...]:
        """With ``rhythm = "model"``: the model's couplings of the arm's scapula joints to a
        joint outside the scapula, in the scapula's order (the rhythm); else empty."""
        if not self.arm(side).rhythm_model:
            return ()
        scapula = self.scapula_joints(side)
        deps = self._dependents
        return tuple(
            deps[j] for j in scapula if j in deps and deps[j].partner not in (None, *scapula)
        )

    def couplings(self, side: str) -> tuple[JointCoupling, ...]:
        """The model's joint equalities whose dependent joint is one of ``side``'s arm joints,
        in chain order (docs/robot.md, "Coupled joints"): the IK computes those joints from
        their partners."""
        return tuple(self._dependents[j] for j in self.arm_joints(side) if j in self._dependents)

    @property
    def has_couplings(self) -> bool:
        """Whether any arm joint is coupled by a joint equality of the model."""
        return bool(self._dependents)

    def coupled_limits(self, side: str) -> np.ndarray:
        """The arm's joint ranges (n, 2), rad, chain order, each partner's narrowed to the
        angles that keep every joint coupled to it within its range (one interval each)."""
        names = self.arm_joints(side)
        lim = self.joint_limits(names)
        for c in self.couplings(side):
            if c.partner is None:
                continue
            k = names.index(c.partner)
            lo, hi = self.joint_limits([c.joint])[0]
            try:
                lim[k] = c.preimage(float(lo), float(hi), (float(lim[k, 0]), float(lim[k, 1])))
            except InvalidInputError as exc:
                raise self._fail(f"arms.{side}.joints", str(exc)) from None
        return lim

    def satisfy_couplings(self, qpos: np.ndarray) -> np.ndarray:
        """``qpos`` (nq,) or (N, nq), rad, with every coupled arm joint set from its partner
        (in place; returned): the posture on the model's joint equalities."""
        index = {n: i for i, n in enumerate(self.joint_names)}
        return apply_couplings(qpos, tuple(self._dependents.values()), index)

    @property
    def rhythm_ratio(self) -> float:
        """The rhythm ratio ``A`` of the description."""
        return self.description.rhythm_ratio

    @property
    def servo_joint_names(self) -> tuple[str, ...]:
        """Every arm's servo joints, arm after arm (the order of servo commands)."""
        return tuple(j for side in self.arms for j in self.servo_joints(side))

    @property
    def learned_joint_names(self) -> tuple[str, ...]:
        """Every group's joints, group after group (the joints the body image learns)."""
        return tuple(j for g in self._groups.values() for j in g.joints)

    @property
    def working_tensions(self) -> tuple[float, float]:
        """(low, high) N: the tensions the muscles carry in normal use."""
        return self.description.working_tensions

    @property
    def holding_tensions(self) -> tuple[float, float]:
        """(minimum, maximum) N of the holding-tension QP."""
        return self.description.holding_tensions

    @property
    def table1(self) -> Table1Description:
        """What the paper's Table I shows for this robot."""
        return self.description.table1

    @property
    def scene_path(self) -> Path | None:
        """The description's scene (the model in its surroundings), or its model file."""
        return self.description.scene or (Path(self.path) if self.path is not None else None)

    @cached_property
    def is_kengoro(self) -> bool:
        """Whether this is the packaged Kengoro (its model file and description): the robot of
        the wheel task and of the simulator's Kengoro-only parts (docs/robot.md, "What needs
        Kengoro")."""
        kengoro = kengoro_description()
        files = {"model": kengoro.model, "scene": kengoro.scene}  # compared by content
        if replace(self.description, **files) != kengoro or self.path is None:
            return False
        mine = Path(self.path)
        return mine.is_file() and filecmp.cmp(mine, kengoro.model, shallow=False)

    def require_kengoro(self, what: str = "The simulated robot") -> RobotModel:
        """This robot if it is the packaged Kengoro; else a clear error that ``what`` (a
        sentence's subject: the simulated robot, or what runs it) is built for Kengoro only
        (docs/robot.md, "What needs Kengoro")."""
        if not self.is_kengoro:
            raise ModelError(
                f"{what} is built for Kengoro only (docs/robot.md, 'What needs Kengoro'); "
                f"{self.description.where} describes {self.name!r}."
            )
        return self

    # ----------------------------------------------------------------------------- checks
    def _fail(self, key: str, message: str) -> ModelError:
        return ModelError(f"{self.description.where}: {key}: {message} ({DOC}).")

    def _check(self) -> None:
        """The description against the compiled model (docs/robot.md, "Checks")."""
        d, m = self.description, self.model
        where = f"the model {self.path}" if self.path is not None else "the model"
        for j in range(m.njnt):
            # Hinges only: every qpos entry is then an angle and qpos index == dof index.
            if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                raise self._fail(
                    "model",
                    f"joint {self.joint_names[j]!r} of {where} is not a hinge; the nominal model "
                    "must keep qpos and qvel aligned",
                )
        entries = [(f"arms.{a.side}.joints", "joint", a.joints, self.joint_names) for a in d.arms]
        entries += [
            (f"arms.{a.side}.hand_site", "site", [a.hand_site], self.site_names) for a in d.arms
        ]
        entries += [
            (f"groups.{g.name}.muscles", "muscle", g.muscles, self.muscle_names) for g in d.groups
        ]
        entries += [
            ("body_frame", "body", [d.body_frame], self.body_names),
            ("model", "keyframe", ["home", "initial"], self.keyframe_names),
        ]
        for key, kind, names, have in entries:
            missing = [n for n in names if n not in have]
            if missing:
                raise self._fail(key, f"{where} lacks the {kind}(s) {missing}")
        if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, d.head_camera) < 0:
            raise self._fail("head_camera", f"{where} lacks the camera {d.head_camera!r}")
        for arm in d.arms:
            self._check_chain(arm)
        self._check_couplings()
        ungrouped = [
            t for t in self.muscle_names if t not in {x for g in d.groups for x in g.muscles}
        ]
        if ungrouped:
            raise self._fail("groups", f"the muscle(s) {ungrouped} of {where} are in no group")
        self._check_muscles()

    def _check_chain(self, arm: ArmDescription) -> None:
        """The arm's joints form a chain from the body outward, contiguous in qpos, and the hand
        site rides on its last body."""
        m, key = self.model, f"arms.{arm.side}"
        ids = [self.joint_id(j) for j in arm.joints]
        adr = m.jnt_qposadr[ids]
        if not np.array_equal(adr, np.arange(adr[0], adr[0] + len(adr))):
            raise self._fail(f"{key}.joints", "the joints must be contiguous in qpos, in order")

        def ancestors(body: int) -> set[int]:
            out = set()
            while body > 0:
                out.add(body)
                body = int(m.body_parentid[body])
            return out

        for prev, this in zip(arm.joints, arm.joints[1:], strict=False):
            if int(m.jnt_bodyid[self.joint_id(prev)]) not in ancestors(
                int(m.jnt_bodyid[self.joint_id(this)])
            ):
                raise self._fail(
                    f"{key}.joints", f"{this!r} does not come after {prev!r} in the kinematic tree"
                )
        site_body = int(m.site_bodyid[self.site_id(arm.hand_site)])
        if int(m.jnt_bodyid[ids[-1]]) not in ancestors(site_body):
            raise self._fail(
                f"{key}.hand_site",
                f"{arm.hand_site!r} is not on the body of {arm.joints[-1]!r} or one below it",
            )

    def _check_couplings(self) -> None:
        """The model's equalities on the arms: only joint equalities, each coupling an arm
        joint to a joint of its own arm that is not coupled itself; no coupled joint a servo
        or in a ratio rhythm pair; each partner's range
        keeps its coupled joints within theirs (docs/robot.md, "Coupled joints")."""
        side_of = {j: a.side for a in self.description.arms for j in a.joints}
        deps: dict[str, JointCoupling] = {}
        for c in joint_couplings(self.model):
            side = side_of.get(c.joint)
            if side is None:
                continue  # a joint outside the arms: not the IK's, nor the body image's
            key, what = (
                f"arms.{side}.joints",
                f"{c.joint!r} is coupled by the model's joint equality {c.name!r}",
            )
            if c.joint in deps:
                raise self._fail(key, f"{what} and by {deps[c.joint].name!r}: one coupling a joint")
            if c.partner is not None and side_of.get(c.partner) != side:
                raise self._fail(
                    key,
                    f"{what} to {c.partner!r}, a joint outside the arm; a coupled joint must "
                    "follow a joint of its own arm",
                )
            deps[c.joint] = c
        self._dependents = deps
        for c in deps.values():
            self._check_coupled_joint(c, self.arm(side_of[c.joint]))
        self._check_other_equalities(side_of)
        for arm in self.description.arms:
            self.coupled_limits(arm.side)
            if arm.rhythm_model and not self.rhythm_couplings(arm.side):
                raise self._fail(
                    f"arms.{arm.side}.rhythm",
                    '"model" takes the model\'s coupling as the rhythm, but no joint equality '
                    f"of the model couples a joint of arms.{arm.side}.scapula to a joint "
                    "outside it",
                )

    def _check_coupled_joint(self, c: JointCoupling, arm: ArmDescription) -> None:
        """One coupled arm joint against the description (see :meth:`_check_couplings`)."""
        what = f"{c.joint!r} is coupled by the model's joint equality {c.name!r}"
        if c.partner in self._dependents:
            other = self._dependents[c.partner].name
            raise self._fail(
                f"arms.{arm.side}.joints",
                f"{what} to {c.partner!r}, which {other!r} couples in turn; a chain of couplings "
                "is not supported",
            )
        if c.joint in arm.servos:
            raise self._fail(
                f"arms.{arm.side}.servos", f"{what}: it follows {c.partner!r} and cannot be a servo"
            )
        for scap, partner in arm.rhythm:
            if c.joint in (scap, partner) or (c.partner is None and scap == c.joint):
                raise self._fail(
                    f"arms.{arm.side}.rhythm.{scap}",
                    f"{what}; a ratio rhythm pair may not hold a coupled joint (rhythm = "
                    '"model" takes the model\'s coupling as the rhythm)',
                )

    def _check_other_equalities(self, side_of: dict[str, str]) -> None:
        """No connect, weld or tendon equality of the model on an arm: the IK keeps joint
        equalities only."""
        m = self.model
        moved_by: dict[int, str] = {}  # body -> an arm joint that moves it
        for b in range(1, m.nbody):
            chain, body = [], b
            while body > 0:
                first, count = int(m.body_jntadr[body]), int(m.body_jntnum[body])
                chain += [self.joint_names[j] for j in range(first, first + count)]
                body = int(m.body_parentid[body])
            arm_joint_ = next((j for j in chain if j in side_of), None)
            if arm_joint_ is not None:
                moved_by[b] = arm_joint_
        arms = None
        for name, kind, objtype, id1, id2 in other_equalities(m):
            touched = None
            if kind in ("connect", "weld"):
                for obj in (id1, id2):
                    if obj < 0:
                        continue
                    body = int(m.site_bodyid[obj]) if objtype == mujoco.mjtObj.mjOBJ_SITE else obj
                    touched = touched or moved_by.get(body)
            elif kind == "tendon":
                arms = moment_arms_at(m, self.keyframe("initial")) if arms is None else arms
                for obj in (id1, id2):
                    if obj >= 0:
                        moved = [
                            self.joint_names[j]
                            for j in np.flatnonzero(np.abs(arms[obj]) > MOMENT_ARM_ZERO)
                        ]
                        touched = touched or next((j for j in moved if j in side_of), None)
            else:
                raise self._fail(
                    "model",
                    f"the model's {kind} equality {name!r}: only joint equalities "
                    "(polycoef) are supported",
                )
            if touched is not None:
                raise self._fail(
                    f"arms.{side_of[touched]}.joints",
                    f"the model's {kind} equality {name!r} constrains the arm's joint "
                    f"{touched!r}; only joint equalities (polycoef) are supported on an arm",
                )

    def _check_muscles(self) -> None:
        """At keyframe ``initial``: every group's muscles move only joints of the group (so
        none a joint of another arm), and positively span the group's joints."""
        m = self.model
        arms = moment_arms_at(m, self.keyframe("initial"))
        side_of = {j: a.side for a in self.description.arms for j in a.joints}
        for g in self.description.groups:
            key = f"groups.{g.name}"
            rows = arms[self.muscle_index(g.muscles)]
            for muscle, row in zip(g.muscles, rows, strict=True):
                moved = [self.joint_names[j] for j in np.flatnonzero(np.abs(row) > MOMENT_ARM_ZERO)]
                elsewhere = [j for j in moved if side_of.get(j) not in (None, g.side)]
                if elsewhere:
                    side = side_of[elsewhere[0]]
                    raise self._fail(
                        f"{key}.muscles",
                        f"{muscle!r} is a muscle of arm {side!r}: it moves {elsewhere}, and the "
                        f"group belongs to arm {g.side!r}",
                    )
                outside = [j for j in moved if j not in g.joints]
                if outside:
                    raise self._fail(
                        f"{key}.muscles",
                        f"{muscle!r} also moves {outside}, which the group lacks: a group's "
                        "muscles may move only the group's joints",
                    )
                if not moved:
                    raise self._fail(
                        f"{key}.muscles", f"{muscle!r} moves none of the group's joints"
                    )
            joints, group_arms = self._independent_arms(g, rows)
            if not positively_spans(group_arms):
                idle = [j for j, col in zip(joints, group_arms.T, strict=True) if not np.any(col)]
                why = (
                    f"no muscle of it moves {idle}"
                    if idle
                    else "tensions >= 0 of its muscles cannot drive every direction of its joints"
                )
                raise self._fail(
                    key, f"the group does not span its joints at keyframe 'initial': {why}"
                )

    def _independent_arms(
        self, group: MuscleGroup, rows: np.ndarray
    ) -> tuple[tuple[str, ...], np.ndarray]:
        """The group's joints and its muscles' moment arms (m) on them at keyframe
        ``initial``; with coupled joints in the group, on its independent coordinates instead
        (its uncoupled joints and the partners of its coupled ones): R_u = R_q E, E = ∂q/∂u by
        the chain rule, since tensions drive a coupled joint only through its partner."""
        deps = {j: self._dependents[j] for j in group.joints if j in self._dependents}
        if not deps:
            return group.joints, rows[:, self.qpos_index(group.joints)]
        coords = [j for j in group.joints if j not in deps]
        coords += [c.partner for c in deps.values() if c.partner and c.partner not in coords]
        q0 = self.keyframe("initial")
        out = rows[:, self.qpos_index(coords)].copy()
        for c in deps.values():
            if c.partner is not None:
                x = q0[self.qpos_index(c.partner)[0]]
                out[:, coords.index(c.partner)] += rows[:, self.qpos_index(c.joint)[0]] * c.slope(x)
        return tuple(coords), out

    # ----------------------------------------------------------------------------- indices
    def joint_id(self, name: str) -> int:
        jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise UnknownNameError("joint", name, self.joint_names)
        return jid

    def qpos_index(self, names: str | tuple[str, ...] | list[str]) -> np.ndarray:
        """qpos addresses of the named joints (also their dof addresses: hinges only)."""
        if isinstance(names, str):
            names = (names,)
        return np.array([self.model.jnt_qposadr[self.joint_id(n)] for n in names], dtype=int)

    def muscle_index(self, names: str | tuple[str, ...] | list[str]) -> np.ndarray:
        """Tendon indices of the named muscles."""
        if isinstance(names, str):
            names = (names,)
        out = []
        for n in names:
            tid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_TENDON, n)
            if tid < 0:
                raise UnknownNameError("muscle", n, self.muscle_names)
            out.append(tid)
        return np.array(out, dtype=int)

    def site_id(self, name: str) -> int:
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
        if sid < 0:
            raise UnknownNameError("site", name, self.site_names)
        return sid

    def body_id(self, name: str) -> int:
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if bid < 0:
            raise UnknownNameError("body", name, self.body_names)
        return bid

    # ----------------------------------------------------------------------------- limits
    def joint_limits(self, names: tuple[str, ...] | list[str] | None = None) -> np.ndarray:
        """Joint ranges, shape (n, 2), in rad; all joints in qpos order if ``names`` is None."""
        names = self.joint_names if names is None else names
        return np.array([self.model.jnt_range[self.joint_id(n)] for n in names])

    def within_limits(self, qpos: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether a full qpos vector lies within every joint range."""
        lim = self.joint_limits()
        return bool(np.all(qpos >= lim[:, 0] - tol) and np.all(qpos <= lim[:, 1] + tol))

    # ----------------------------------------------------------------------------- keyframes
    def keyframe(self, name: str) -> np.ndarray:
        """Full qpos of a keyframe (``home`` or ``initial``), in rad."""
        kid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, name)
        if kid < 0:
            raise UnknownNameError("keyframe", name, self.keyframe_names)
        return self.model.key_qpos[kid].copy()

    def as_qpos(self, joints: dict[str, float], base: np.ndarray | str = "initial") -> np.ndarray:
        """A full qpos from a {joint: rad} dict on top of ``base`` (a keyframe name or a qpos)."""
        q = self.keyframe(base) if isinstance(base, str) else np.array(base, dtype=float)
        for name, value in joints.items():
            q[self.qpos_index(name)[0]] = value
        return q

    def as_dict(self, qpos: np.ndarray, names: tuple[str, ...] | None = None) -> dict[str, float]:
        """{joint: rad} of the named joints (all joints if None) from a full qpos."""
        names = self.joint_names if names is None else names
        return {n: float(qpos[i]) for n, i in zip(names, self.qpos_index(names), strict=True)}

    def check_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """Validate a (nq,) or (N, nq) array of joint angles and return it as float (N, nq)."""
        q = np.asarray(qpos, dtype=float)
        if q.ndim == 1:
            q = q[None, :]
        if q.ndim != 2 or q.shape[1] != self.model.nq:
            raise InvalidInputError(
                f"Joint angles must have shape (N, {self.model.nq}) or ({self.model.nq},) in "
                f"qpos order; got {np.shape(qpos)}."
            )
        if not np.all(np.isfinite(q)):
            raise InvalidInputError("Joint angles contain NaN or infinite values.")
        return q

    # ----------------------------------------------------------------------------- frames
    def site_pose(self, qpos: np.ndarray, site: str) -> tuple[np.ndarray, np.ndarray]:
        """Pose of a site in the body frame at ``qpos``: (position [m], rotation matrix 3x3)."""
        data = mujoco.MjData(self.model)
        data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, data)
        return self.in_body_frame(
            data,
            data.site_xpos[self.site_id(site)],
            data.site_xmat[self.site_id(site)].reshape(3, 3),
        )

    def in_body_frame(
        self, data: mujoco.MjData, pos: np.ndarray, rot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Express a world pose in the body frame of ``data``'s current kinematics."""
        b = self.body_id(self.body_frame)
        r_wb = data.xmat[b].reshape(3, 3)
        return r_wb.T @ (pos - data.xpos[b]), r_wb.T @ rot

    @cached_property
    def kinematic_skeleton(self) -> mujoco.MjModel:
        """The model's kinematic tree alone: bodies, joints with their ranges, keyframes' qpos
        and the arms' hand sites; no geoms, other sites, tendons or actuators.

        Same qpos layout and body ids, and the same body and grip-site poses at every qpos
        (``mj_kinematics`` then skips the muscles' via-point sites and the geoms: half the cost,
        for inverse kinematics). Compiled once per ``RobotModel`` and shared (read-only) by its
        solvers. Without a model file (a model built in memory) it is the model itself.
        """
        if self.path is None:
            return self.model
        spec = mujoco.MjSpec.from_file(str(self.path))
        keep = {self.hand_site(side) for side in self.arms}
        parts = [*spec.tendons, *spec.actuators, *spec.sensors, *spec.cameras, *spec.pairs]
        for element in parts:  # contact pairs name geoms, which go
            spec.delete(element)
        for site in list(spec.sites):
            if site.name not in keep:
                spec.delete(site)
        for key in spec.keys:
            key.ctrl = np.zeros(0)
            key.act = np.zeros(0)
        for body in spec.bodies:
            if body.name == "world":
                continue
            for geom in list(body.geoms):
                spec.delete(geom)
            # Inertia plays no part in kinematics; the compiler needs a positive one.
            body.explicitinertial = True
            body.mass = max(float(body.mass), 1.0)
            body.inertia = [1e-3, 1e-3, 1e-3]
        return spec.compile()

    @cached_property
    def total_mass(self) -> float:
        """Mass of every body (kg)."""
        return float(self.model.body_mass.sum())


@cache
def default_robot() -> RobotModel:
    """Kengoro, the built-in robot, built once per process and shared (a :class:`RobotModel`
    holds no state that its users change)."""
    return RobotModel()


def robot_or_default(robot: RobotModel | None) -> RobotModel:
    """``robot``, or :func:`default_robot` when it is None."""
    return robot if robot is not None else default_robot()
