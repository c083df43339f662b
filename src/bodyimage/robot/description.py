"""The robot description: which parts of an MJCF model are the arms, scapulae, muscle groups and
the rest that bodyimage needs (docs/robot.md, the file format and a full example).

A description is a TOML file beside its MJCF model. :func:`load_description` reads one and
checks everything that the file alone decides (types, keys, names that refer to each other);
:class:`bodyimage.robot.model.RobotModel` then checks it against the compiled model (every name
exists, the arms are chains, each group's muscles move its joints and span them). Kengoro's
description ships with the package (:func:`kengoro_description`). Angles in the file are in
degrees where the key says so (``_deg``), tensions in N (``_N``); inside, SI units.
"""

from __future__ import annotations

import math
import sys
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

from bodyimage.exceptions import InvalidInputError
from bodyimage.formats import cut, excerpt
from bodyimage.io import MAX_ROBOT_FILE_BYTES, read_limited

FORMAT_VERSION = 1
#: Arms are named by the side of the body they are on (the body frame's +y is left).
ARM_NAMES: tuple[str, ...] = ("left", "right")
#: Where a message sends the reader.
DOC = "docs/robot.md"
#: Table I's hand target: the steering wheel's grip point (``robot/wheel.py``) or the hand at
#: keyframe ``initial``; a table ``{position, quaternion}`` gives any other pose.
TABLE1_TARGETS = ("wheel", "initial")
#: The longest name (of a joint, muscle, site, body, camera, group or robot) a description may
#: give, characters: Kengoro's longest is 23; a longer one is no name (and a message quotes it).
MAX_NAME_CHARS = 100
#: The longest path of a model file (``model``, ``scene``): Linux's PATH_MAX.
MAX_PATH_CHARS = 4096
#: The most hidden units ``body_image.hidden`` may give a group network (a saved body image's
#: bound, ``selfimage.body_image.MAX_HIDDEN``, is far above; 4096 units fit any muscle group).
MAX_HIDDEN = 4096


@dataclass(frozen=True)
class MuscleGroup:
    """A group of functionally close muscles and the joints they drive (paper §IV-B); the
    self-body image has one network per group.

    Attributes:
        name: the group's name (Kengoro: ``{side}_scapula`` or ``{side}_arm``).
        side: the arm the group belongs to (``left`` or ``right``).
        joints: joint names the group's muscles move, in the network's output order.
        muscles: muscle (tendon) names of the group, in the network's input order.
    """

    name: str
    side: str
    joints: tuple[str, ...]
    muscles: tuple[str, ...]


@dataclass(frozen=True)
class ArmDescription:
    """One arm.

    Attributes:
        side: ``left`` or ``right``.
        joints: the arm's joints from the body outward, in chain order (the IK's chain).
        hand_site: the site the IK moves (the hand's grip point).
        scapula: the arm's scapula (shoulder girdle) joints, held in steps 2 and 4 of the rhythm.
        rhythm: (scapula joint, shoulder joint) pairs of the scapulohumeral rhythm:
            ``θ_scapula = A · θ_shoulder``.
        servos: joints driven by position servos, not by muscles (not learned).
        rhythm_model: ``rhythm = "model"``: the rhythm is the model's own coupling of the
            scapula joints (its joint equalities, docs/robot.md "Coupled joints"), not a ratio;
            ``rhythm`` is then empty and the model gives the pairs.
    """

    side: str
    joints: tuple[str, ...]
    hand_site: str
    scapula: tuple[str, ...]
    rhythm: tuple[tuple[str, str], ...]
    servos: tuple[str, ...]
    rhythm_model: bool = False


@dataclass(frozen=True)
class ComplianceDescription:
    """Compliant hinges the simulated robot adds at a body (``[simulator.compliance.NAME]``):
    a spine, a neck, any joint the nominal model takes as rigid.

    Attributes:
        name: the entry's name; its hinges are ``{name}_{axis}``.
        body: the body that moves on them (on its parent).
        pivot: the hinges' position in the body's frame, m.
        stiffness: (axis, N m/rad) per hinge, in order; axis ``pitch`` (y), ``roll`` (x) or
            ``yaw`` (z) of the body's frame.
        damping: each hinge's damping, N m s/rad.
        upright: the springs' references cancel the gravity load at keyframe ``initial`` (the
            body is set up where the nominal model has it); False: it hangs where they put it.
    """

    name: str
    body: str
    pivot: tuple[float, float, float]
    stiffness: tuple[tuple[str, float], ...]
    damping: float
    upright: bool = False


@dataclass(frozen=True)
class WrapMuscle:
    """A muscle's path over a wrapping surface (``muscles`` of ``[simulator.wraps.NAME]``).

    Attributes:
        muscle: the muscle (a spatial tendon of the model).
        before: the site of its path the wrap goes before (the wire lies on the surface on its
            way to that site).
        side_radii: its side site (which side of the surface the wire passes), from the
            surface's centre in its body's frame, in radii; None: twice the radius toward
            ``before``, which is then kept at least 1 mm proud of the surface (a guide on it).
        side_site: the side site's name (muscles may share one).
    """

    muscle: str
    before: str
    side_radii: tuple[float, float, float] | None
    side_site: str


@dataclass(frozen=True)
class WrapDescription:
    """A wrapping surface the simulated robot's muscles lie on (``[simulator.wraps.NAME]``):
    the geometric model draws them straight through their via points.

    Attributes:
        name: the entry's name; the surface is the geom ``{name}_wrap``.
        body: the body that carries it.
        shape: ``sphere`` or ``cylinder``.
        radius: its nominal radius, m.
        radius_std: the spread of the radius per robot, m (scaled by the severity).
        pos: its centre in the body's frame, m.
        quat: its orientation in the body's frame [w, x, y, z] (a cylinder's axis is its z).
        half_length: a cylinder's half-length, m.
        muscles: the muscles that wrap over it, in order.
    """

    name: str
    body: str
    shape: str
    radius: float
    radius_std: float
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    half_length: float
    muscles: tuple[WrapMuscle, ...]


@dataclass(frozen=True)
class JointPlayDescription:
    """Translation in an open joint (``[simulator.joint_play.NAME]``): spring-loaded slides
    before a body's rotations, so that its centre of rotation moves in its parent's frame.

    Attributes:
        name: the entry's name; its slides are ``{body}_slide_{label}``.
        body: the body whose rotations get a movable centre.
        slides: (label, axis (3,) in the parent's frame, stiffness N/m) per slide, in order.
        stop: each slide's stop, ± m (the socket's rim).
        moving_mass: the mass the slides carry, kg (their damping ratio is set against it).
    """

    name: str
    body: str
    slides: tuple[tuple[str, tuple[float, float, float], float], ...]
    stop: float
    moving_mass: float


#: The axes a compliant hinge may turn about, in its body's frame.
COMPLIANT_AXES = {"pitch": (0.0, 1.0, 0.0), "roll": (1.0, 0.0, 0.0), "yaw": (0.0, 0.0, 1.0)}


@dataclass(frozen=True)
class Table1Description:
    """What the paper's Table I shows for this robot.

    Attributes:
        side: the arm whose hand is solved.
        columns: the columns' joints, in order, each a joint's name or what follows the arm's
            side and an underscore (Kengoro: ``scapula_roll``), so that the same columns name
            the joints of either arm (:func:`arm_joint`).
        target: ``wheel``, ``initial`` or a pose ``(position (3,) m, quaternion (4,) or None)``
            in the body frame.
    """

    side: str
    columns: tuple[str, ...]
    target: str | tuple[tuple[float, ...], tuple[float, ...] | None]


@dataclass(frozen=True)
class RobotDescription:
    """A robot description as read from its file (docs/robot.md). Paths are absolute.

    Attributes:
        name: the robot's name.
        model: the MJCF file of the nominal (geometric) model.
        scene: an MJCF file that includes the model in a scene (for rendering), or None.
        body_frame: the body whose frame is the body frame (x forward, y left, z up).
        head_camera: the camera vision looks through.
        rhythm_ratio: the rhythm ratio ``A`` (dimensionless).
        arms: the arms, in order.
        groups: the muscle groups, in order (one body-image network each).
        working_tensions: (low, high) N: the tensions muscles carry in normal use; pretraining
            draws the body image's tension inputs from it.
        holding_tensions: (minimum, maximum) N of the holding-tension QP (control).
        pretraining_domain: (joint name or ``_``-suffix of joint names, low, high) in rad: joint
            ranges narrowed for the body image's pretraining.
        table1: Table I's arm, columns and target.
        network_hidden: (group, hidden units) of the groups whose network size the description
            gives (``body_image.hidden``); the others are sized by the network type.
        compliance: the simulated robot's compliant hinges (``[simulator.compliance]``).
        wraps: the simulated robot's wrapping surfaces (``[simulator.wraps]``).
        joint_play: the simulated robot's open joints (``[simulator.joint_play]``).
        source: the TOML file it was read from (None: built in memory); not compared.
    """

    name: str
    model: Path
    scene: Path | None
    body_frame: str
    head_camera: str
    rhythm_ratio: float
    arms: tuple[ArmDescription, ...]
    groups: tuple[MuscleGroup, ...]
    working_tensions: tuple[float, float]
    holding_tensions: tuple[float, float]
    pretraining_domain: tuple[tuple[str, float, float], ...]
    table1: Table1Description
    network_hidden: tuple[tuple[str, int], ...] = ()
    compliance: tuple[ComplianceDescription, ...] = ()
    wraps: tuple[WrapDescription, ...] = ()
    joint_play: tuple[JointPlayDescription, ...] = ()
    source: Path | None = field(default=None, compare=False)

    @property
    def where(self) -> str:
        """How messages name this description: its file, or its name."""
        return f"robot file {self.source}" if self.source is not None else f"robot {self.name!r}"

    def arm(self, side: str) -> ArmDescription | None:
        """The arm on ``side``, or None."""
        return next((a for a in self.arms if a.side == side), None)


def arm_joint(arm: ArmDescription, name: str) -> str | None:
    """The joint of ``arm`` that ``name`` means: ``name`` itself, or ``{side}_{name}``; None if
    neither is a joint of the arm."""
    for candidate in (name, f"{arm.side}_{name}"):
        if candidate in arm.joints:
            return candidate
    return None


def kengoro_path() -> Path:
    """Path of Kengoro's description shipped with the package (``robot/kengoro.toml``)."""
    return Path(str(resources.files("bodyimage.robot").joinpath("kengoro.toml")))


@lru_cache(maxsize=1)
def kengoro_description() -> RobotDescription:
    """Kengoro's description (read once; a description is immutable)."""
    return load_description(kengoro_path())


def load_description(path: str | Path) -> RobotDescription:
    """Read and check a robot description (TOML; docs/robot.md).

    Raises:
        InvalidInputError: the file is missing, larger than ``io.MAX_ROBOT_FILE_BYTES`` (refused
            before it is read), not TOML, or an entry is wrong; the message names the file and
            the key.
    """
    path = Path(path)
    where = f"robot file {path}"
    try:
        raw = read_limited(path, "robot file", MAX_ROBOT_FILE_BYTES)
    except FileNotFoundError:
        raise InvalidInputError(f"{where} not found ({DOC} describes the format).") from None
    except IsADirectoryError:
        raise InvalidInputError(f"{where} is a folder, not a robot description ({DOC}).") from None
    except OSError as exc:
        raise InvalidInputError(f"{where} cannot be read: {exc.strerror or exc} ({DOC}).") from None
    try:
        data = tomllib.loads(raw.decode("utf-8-sig"))  # a leading BOM (Windows editors) is dropped
    except UnicodeDecodeError as exc:
        raise InvalidInputError(
            f"{where} is not TOML: not UTF-8 text, {exc.reason} ({DOC})."
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise InvalidInputError(f"{where} is not TOML: {exc} ({DOC}).") from None
    except RecursionError:  # tomllib reads nested arrays and inline tables recursively
        raise InvalidInputError(
            f"{where} nests arrays or inline tables too deeply to be read; a robot description "
            f"nests them a few levels ({DOC})."
        ) from None
    return _Parser(path).description(data)


class _Parser:
    """Reads the TOML tables into a :class:`RobotDescription`; every error names file and key."""

    def __init__(self, path: Path):
        self.path = path
        self.folder = path.resolve().parent

    def fail(self, key: str, message: str) -> InvalidInputError:
        # A key is made of the file's own keys, of any length: an excerpt of it is shown.
        return InvalidInputError(f"robot file {self.path}: {cut(key, 120)}: {message} ({DOC}).")

    # ------------------------------------------------------------------ typed values
    def table(
        self, value: Any, key: str, required: tuple[str, ...], optional: tuple[str, ...] = ()
    ) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a table; got {_shown(value)}")
        unknown = [k for k in value if k not in required + optional]
        if unknown:
            known = ", ".join(required + optional)
            raise self.fail(_join(key, unknown[0]), f"unknown key (known here: {known})")
        for k in required:
            if k not in value:
                raise self.fail(_join(key, k), "missing")
        return value

    def text(self, value: Any, key: str, limit: int = MAX_NAME_CHARS) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(key, f"must be a non-empty string; got {_shown(value)}")
        if len(value) > limit:
            raise self.fail(key, f"must be at most {limit} characters; got {len(value):,}")
        if "\x00" in value:  # no name of a model holds one (XML cannot), no path either
            raise self.fail(key, f"must not hold a NUL character; got {excerpt(value, 40)}")
        return value

    def names(self, value: Any, key: str, allow_empty: bool = False) -> tuple[str, ...]:
        if not isinstance(value, list) or (not value and not allow_empty):
            what = "a list of names" if allow_empty else "a non-empty list of names"
            raise self.fail(key, f"must be {what}; got {_shown(value)}")
        out = tuple(self.text(v, f"{key}[{i}]") for i, v in enumerate(value))
        for i, name in enumerate(out):
            if name in out[:i]:
                raise self.fail(f"{key}[{i}]", f"{name!r} appears twice")
        return out

    def number(self, value: Any, key: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"must be a number; got {_shown(value)}")
        if isinstance(value, int) and abs(value) > sys.float_info.max:
            digits = len(str(abs(value)))
            raise self.fail(
                key, f"must lie within ±1.8e308 (a float); got an integer of {digits} digits"
            )
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite; got {value}")
        return float(value)

    def positive(self, value: Any, key: str, zero: bool = False) -> float:
        """A number > 0 (``zero``: ≥ 0), else an error naming ``key``."""
        number = self.number(value, key)
        if number < 0 or (number == 0 and not zero):
            raise self.fail(key, f"must be {'>=' if zero else '>'} 0; got {number}")
        return number

    def interval(self, value: Any, key: str, minimum: float | None = None) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            raise self.fail(key, f"must be [low, high]; got {_shown(value)}")
        lo, hi = (self.number(v, f"{key}[{i}]") for i, v in enumerate(value))
        if not lo < hi:
            raise self.fail(key, f"low must be below high; got [{lo:g}, {hi:g}]")
        if minimum is not None and lo < minimum:
            raise self.fail(key, f"must not go below {minimum:g}; got [{lo:g}, {hi:g}]")
        return lo, hi

    def file(self, value: Any, key: str) -> Path:
        name = self.text(value, key, MAX_PATH_CHARS)
        path = (self.folder / name).resolve()
        if path.is_dir():
            raise self.fail(key, f"{path} is a folder, not a model file")
        if path.exists() and not path.is_file():
            raise self.fail(key, f"{path} is not a regular file (a device, FIFO or socket)")
        if not path.is_file():
            raise self.fail(key, f"the file {path} does not exist")
        return path

    # ------------------------------------------------------------------ sections
    def description(self, data: dict[str, Any]) -> RobotDescription:
        top = self.table(
            data,
            "",
            ("name", "model", "body_frame", "head_camera", "tensions", "arms", "groups"),
            ("format_version", "scene", "rhythm", "body_image", "table1", "simulator"),
        )
        version = top.get("format_version", FORMAT_VERSION)
        if isinstance(version, bool) or version != FORMAT_VERSION:
            raise self.fail("format_version", f"must be {FORMAT_VERSION}; got {_shown(version)}")
        rhythm = self.table(top.get("rhythm", {}), "rhythm", (), ("ratio",))
        ratio = self.number(rhythm.get("ratio", 1.0 / 2.7), "rhythm.ratio")
        tensions = self.table(top["tensions"], "tensions", ("working_N", "holding_N"))
        arms = self.arms(top["arms"])
        groups = self.groups(top["groups"], arms)
        image = self.table(top.get("body_image", {}), "body_image", (), ("domain_deg", "hidden"))
        return RobotDescription(
            name=self.text(top["name"], "name"),
            model=self.file(top["model"], "model"),
            scene=self.file(top["scene"], "scene") if "scene" in top else None,
            body_frame=self.text(top["body_frame"], "body_frame"),
            head_camera=self.text(top["head_camera"], "head_camera"),
            rhythm_ratio=ratio,
            arms=arms,
            groups=groups,
            working_tensions=self.interval(tensions["working_N"], "tensions.working_N", 0.0),
            holding_tensions=self.interval(tensions["holding_N"], "tensions.holding_N", 0.0),
            pretraining_domain=self.domain(image.get("domain_deg", {}), arms),
            table1=self.table1(top.get("table1"), arms, groups),
            network_hidden=self.hidden(image.get("hidden", {}), groups),
            **self.simulator(top.get("simulator", {})),
            source=self.path,
        )

    def simulator(self, value: Any) -> dict[str, tuple]:
        """``[simulator]``: what the simulated robot adds to the nominal model (its
        ``compliance``, ``wraps`` and ``joint_play``)."""
        readers = {"compliance": self.compliance, "wraps": self.wrap, "joint_play": self.play}
        sim = self.table(value, "simulator", (), tuple(readers))
        out = {}
        for key, read in readers.items():
            entries = sim.get(key, {})
            if not isinstance(entries, dict):
                raise self.fail(f"simulator.{key}", f"must be a table; got {_shown(entries)}")
            out[key] = tuple(read(name, entry) for name, entry in entries.items())
        return out

    def play(self, name: str, value: Any) -> JointPlayDescription:
        key = f"simulator.joint_play.{name}"
        entry = self.table(
            value, key, ("body", "axes", "stiffness_N_per_m", "stop_m", "moving_mass_kg")
        )
        axes = entry["axes"]
        stiffness = entry["stiffness_N_per_m"]
        for sub, table in (("axes", axes), ("stiffness_N_per_m", stiffness)):
            if not isinstance(table, dict) or not table:
                shown = _shown(table)
                raise self.fail(f"{key}.{sub}", f"must be a table {{label = ...}}; got {shown}")
        if set(axes) != set(stiffness):
            raise self.fail(f"{key}.axes", "must name the same slides as stiffness_N_per_m")
        slides = [
            (
                label,
                self.vector(axes[label], f"{key}.axes.{label}", 3),
                self.positive(k, f"{key}.stiffness_N_per_m.{label}"),
            )
            for label, k in stiffness.items()
        ]
        return JointPlayDescription(
            name=self.text(name, key),
            body=self.text(entry["body"], f"{key}.body"),
            slides=tuple(slides),
            stop=self.positive(entry["stop_m"], f"{key}.stop_m"),
            moving_mass=self.positive(entry["moving_mass_kg"], f"{key}.moving_mass_kg"),
        )

    def wrap(self, name: str, value: Any) -> WrapDescription:
        key = f"simulator.wraps.{name}"
        entry = self.table(
            value, key, ("body", "shape", "radius_m", "muscles"),
            ("radius_std_m", "pos_m", "quat", "half_length_m"),
        )  # fmt: skip
        shape = entry["shape"]
        if shape not in ("sphere", "cylinder"):
            raise self.fail(f"{key}.shape", f"must be 'sphere' or 'cylinder'; got {_shown(shape)}")
        half_length = self.positive(
            entry.get("half_length_m", 0.0), f"{key}.half_length_m", zero=True
        )
        if shape == "cylinder" and half_length == 0:
            raise self.fail(f"{key}.half_length_m", "a cylinder needs its half-length (> 0)")
        muscles = entry["muscles"]
        if not isinstance(muscles, list) or not muscles:
            raise self.fail(f"{key}.muscles", f"must be a list of tables; got {_shown(muscles)}")
        return WrapDescription(
            name=self.text(name, key),
            body=self.text(entry["body"], f"{key}.body"),
            shape=shape,
            radius=self.positive(entry["radius_m"], f"{key}.radius_m"),
            radius_std=self.positive(entry.get("radius_std_m", 0.0), f"{key}.radius_std_m", True),
            pos=self.vector(entry.get("pos_m", [0.0, 0.0, 0.0]), f"{key}.pos_m", 3),
            quat=self.vector(entry.get("quat", [1.0, 0.0, 0.0, 0.0]), f"{key}.quat", 4),
            half_length=half_length,
            muscles=tuple(
                self.wrap_muscle(m, f"{key}.muscles[{i}]") for i, m in enumerate(muscles)
            ),
        )

    def wrap_muscle(self, value: Any, key: str) -> WrapMuscle:
        entry = self.table(value, key, ("muscle", "before"), ("side_radii", "side_site"))
        muscle = self.text(entry["muscle"], f"{key}.muscle")
        side = entry.get("side_radii")
        return WrapMuscle(
            muscle=muscle,
            before=self.text(entry["before"], f"{key}.before"),
            side_radii=None if side is None else self.vector(side, f"{key}.side_radii", 3),
            side_site=self.text(entry.get("side_site", f"{muscle}_wrap_side"), f"{key}.side_site"),
        )

    def compliance(self, name: str, value: Any) -> ComplianceDescription:
        key = f"simulator.compliance.{name}"
        entry = self.table(
            value, key, ("body", "stiffness_Nm_per_rad", "damping_Nms_per_rad"),
            ("pivot_m", "upright"),
        )  # fmt: skip
        stiffness = self.table(
            entry["stiffness_Nm_per_rad"], f"{key}.stiffness_Nm_per_rad", (), tuple(COMPLIANT_AXES)
        )
        hinges = [
            (axis, self.positive(k, f"{key}.stiffness_Nm_per_rad.{axis}"))
            for axis, k in stiffness.items()
        ]
        upright = entry.get("upright", False)
        if not isinstance(upright, bool):
            raise self.fail(f"{key}.upright", f"must be true or false; got {_shown(upright)}")
        damping = self.positive(entry["damping_Nms_per_rad"], f"{key}.damping_Nms_per_rad", True)
        return ComplianceDescription(
            name=self.text(name, key),
            body=self.text(entry["body"], f"{key}.body"),
            pivot=self.vector(entry.get("pivot_m", [0.0, 0.0, 0.0]), f"{key}.pivot_m", 3),
            stiffness=tuple(hinges),
            damping=damping,
            upright=upright,
        )

    def arms(self, value: Any) -> tuple[ArmDescription, ...]:
        if not isinstance(value, dict) or not value:
            raise self.fail("arms", f"must be a table of at least one arm; got {_shown(value)}")
        out = []
        for side, entry in value.items():
            key = f"arms.{side}"
            if side not in ARM_NAMES:
                raise self.fail(
                    key,
                    "an arm is named by its side of the body, 'left' or 'right'; got "
                    f"{excerpt(side, 40)}",
                )
            arm = self.table(entry, key, ("joints", "hand_site"), ("scapula", "rhythm", "servos"))
            joints = self.names(arm["joints"], f"{key}.joints")
            scapula = self.names(arm.get("scapula", []), f"{key}.scapula", allow_empty=True)
            servos = self.names(arm.get("servos", []), f"{key}.servos", allow_empty=True)
            for part, names in (("scapula", scapula), ("servos", servos)):
                for i, name in enumerate(names):
                    if name not in joints:
                        raise self.fail(
                            f"{key}.{part}[{i}]", f"{name!r} is not one of {key}.joints"
                        )
            both = [j for j in scapula if j in servos]
            if both:
                raise self.fail(f"{key}.servos", f"{both[0]!r} is a scapula joint too")
            pairs = arm.get("rhythm", {})
            rhythm_model = pairs == "model"
            if rhythm_model:
                pairs = {}
            if not isinstance(pairs, dict):
                raise self.fail(
                    f"{key}.rhythm",
                    'must be a table {scapula joint = shoulder joint} or "model"; got '
                    f"{_shown(pairs)}",
                )
            rhythm = []
            for scap, partner in pairs.items():
                pkey = f"{key}.rhythm.{scap}"
                partner = self.text(partner, pkey)
                if scap not in scapula:
                    raise self.fail(pkey, f"{excerpt(scap, 40)} is not one of {key}.scapula")
                if partner not in joints or partner in scapula or partner in servos:
                    raise self.fail(
                        pkey,
                        f"the partner {partner!r} must be a muscle-driven joint of {key}.joints "
                        "outside the scapula",
                    )
                rhythm.append((scap, partner))
            out.append(
                ArmDescription(
                    side=side,
                    joints=joints,
                    hand_site=self.text(arm["hand_site"], f"{key}.hand_site"),
                    scapula=scapula,
                    rhythm=tuple(rhythm),
                    servos=servos,
                    rhythm_model=rhythm_model,
                )
            )
        return tuple(out)

    def groups(self, value: Any, arms: tuple[ArmDescription, ...]) -> tuple[MuscleGroup, ...]:
        if not isinstance(value, dict) or not value:
            raise self.fail("groups", f"must be a table of at least one group; got {_shown(value)}")
        by_side = {a.side: a for a in arms}
        owner: dict[str, str] = {}  # joint or muscle -> the group that has it
        out = []
        for name, entry in value.items():
            key = f"groups.{self.text(name, 'groups')}"  # a group's name: its key
            group = self.table(entry, key, ("arm", "joints", "muscles"))
            side = self.text(group["arm"], f"{key}.arm")
            arm = by_side.get(side)
            if arm is None:
                raise self.fail(f"{key}.arm", f"{side!r} is not one of the arms {list(by_side)}")
            joints = self.names(group["joints"], f"{key}.joints")
            muscles = self.names(group["muscles"], f"{key}.muscles")
            for i, joint in enumerate(joints):
                jkey = f"{key}.joints[{i}]"
                if joint not in arm.joints:
                    raise self.fail(jkey, f"{joint!r} is not one of arms.{side}.joints")
                if joint in arm.servos:
                    raise self.fail(jkey, f"{joint!r} is a servo joint (arms.{side}.servos)")
            for kind, items in (("joints", joints), ("muscles", muscles)):
                for i, item in enumerate(items):
                    if item in owner:
                        raise self.fail(
                            f"{key}.{kind}[{i}]", f"{item!r} is in groups.{owner[item]} already"
                        )
                    owner[item] = name
            out.append(MuscleGroup(name, side, joints, muscles))
        for arm in arms:
            for joint in arm.joints:
                if joint not in arm.servos and joint not in owner:
                    raise self.fail(
                        f"arms.{arm.side}.joints",
                        f"{joint!r} is neither a servo nor in a muscle group",
                    )
        return tuple(out)

    def domain(
        self, value: Any, arms: tuple[ArmDescription, ...]
    ) -> tuple[tuple[str, float, float], ...]:
        key = "body_image.domain_deg"
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a table {{joint = [low, high]}}; got {_shown(value)}")
        joints = [j for arm in arms for j in arm.joints]
        out = []
        for joint, interval in value.items():
            if not any(j == joint or j.endswith(f"_{joint}") for j in joints):
                raise self.fail(
                    f"{key}.{joint}",
                    "names no joint of the arms (a key is a joint's name or the end of joint "
                    "names after an underscore)",
                )
            lo, hi = self.interval(interval, f"{key}.{joint}")
            out.append((joint, math.radians(lo), math.radians(hi)))
        return tuple(out)

    def hidden(self, value: Any, groups: tuple[MuscleGroup, ...]) -> tuple[tuple[str, int], ...]:
        """``body_image.hidden``: ``{group = hidden units}``, each a whole number in
        [1, :data:`MAX_HIDDEN`], each key a group of the description."""
        key = "body_image.hidden"
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a table {{group = hidden units}}; got {_shown(value)}")
        names = [g.name for g in groups]
        out = []
        for group, units in value.items():
            gkey = f"{key}.{cut(group, 40)}"
            if group not in names:
                raise self.fail(gkey, f"names no muscle group (the groups: {', '.join(names)})")
            whole = isinstance(units, int) and not isinstance(units, bool)
            if not whole or not 1 <= units <= MAX_HIDDEN:
                raise self.fail(
                    gkey,
                    f"must be a whole number of hidden units from 1 to {MAX_HIDDEN:,}; "
                    f"got {_shown(units)}",
                )
            out.append((group, int(units)))
        return tuple(out)

    def table1(
        self, value: Any, arms: tuple[ArmDescription, ...], groups: tuple[MuscleGroup, ...]
    ) -> Table1Description:
        entry = self.table(
            {} if value is None else value, "table1", (), ("arm", "columns", "target")
        )
        side = self.text(entry.get("arm", arms[0].side), "table1.arm")
        arm = next((a for a in arms if a.side == side), None)
        if arm is None:
            sides = [a.side for a in arms]
            raise self.fail("table1.arm", f"{side!r} is not one of the arms {sides}")
        learned = {j for g in groups if g.side == side for j in g.joints}
        default = [j for j in arm.joints if j in learned]
        columns = self.names(entry.get("columns", default), "table1.columns")
        for i, name in enumerate(columns):
            if arm_joint(arm, name) is None:
                raise self.fail(
                    f"table1.columns[{i}]",
                    f"{name!r} is no joint of arms.{side}.joints, with or without '{side}_'",
                )
        return Table1Description(side, columns, self.target(entry.get("target", "initial")))

    def target(self, value: Any) -> str | tuple[tuple[float, ...], tuple[float, ...] | None]:
        key = "table1.target"
        if isinstance(value, str):
            if value not in TABLE1_TARGETS:
                raise self.fail(
                    key, f"must be 'wheel', 'initial' or a pose; got {excerpt(value, 40)}"
                )
            return value
        pose = self.table(value, key, ("position",), ("quaternion",))
        position = self.vector(pose["position"], f"{key}.position", 3)
        quat = pose.get("quaternion")
        quaternion = None if quat is None else self.vector(quat, f"{key}.quaternion", 4)
        if quaternion is not None and not any(quaternion):
            raise self.fail(f"{key}.quaternion", "has zero norm; give [w, x, y, z] of a rotation")
        return position, quaternion

    def vector(self, value: Any, key: str, n: int) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(key, f"must be a list of {n} numbers; got {_shown(value)}")
        return tuple(self.number(v, f"{key}[{i}]") for i, v in enumerate(value))


def _join(key: str, sub: str) -> str:
    return f"{key}.{sub}" if key else sub


def _shown(value: Any) -> str:
    """A value as a message shows it: its TOML type and, if short, the value."""
    kind = {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "an array",
        dict: "a table",
    }.get(type(value), type(value).__name__)
    try:
        text = repr(value)
    except (RecursionError, ValueError):  # nested too deeply; an integer too long to print
        return kind
    return f"{kind} {text}" if len(text) <= 40 else kind
