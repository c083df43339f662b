"""The actual robot: the nominal model plus seeded deformations a geometric model does not know.

:func:`build_plant_spec` starts from the description's scene (Kengoro's ``robot/scene.xml``) and
edits it with ``mujoco.MjSpec``. The generic mechanisms find their bodies, sites and joints from
the description, the wrapping surfaces, compliant hinges and open joints (Kengoro's humeral
heads, elbows, spine, neck, glenohumeral joints and scapulae) are the description's data
(``[simulator]``, docs/robot.md, "Simulator"); the hand markers' brackets are written for
Kengoro's hands and apply to Kengoro only (docs/architecture.md, "The simulated robot"). Every
magnitude below is a physical estimate for a Kengoro-class robot, with its reasoning beside it;
none was chosen to make a result look better or worse. The seed selects one robot: the same
seed gives the same robot bit for bit. ``severity`` scales every spread, offset, friction and
compliance together (docs/architecture.md, "Severity"); severity 0 (or ``ideal=True``) switches
every deformation off and makes the wires nearly inextensible, to check
control chains end to end.

Deformations (all on top of the nominal kinematics, which stay exact: bones are rigid and their
lengths are known from CAD), at severity 1:
1. Via-point errors: every muscle site moves by N(0, 2 mm) per axis, clipped at 5 mm.
2. Wrapping surfaces of the description (Kengoro's: the deltoids lie on the humeral head on
   their way to their guides, the supraspinatus wraps over the top of the head, the triceps over
   the distal humerus at the elbow); the geometric model draws straight lines through via points.
3. Elastic wires: a stiffening law with a few mm of stretch between 40 N and 300 N and a
   per-muscle spread (``actuator.WireLaw``), with creep and hysteresis (two relaxing creep
   components); the encoder sees the wound length, not the path.
4. Compliant hinges of the description (Kengoro's: three in the lumbar spine, the chest moving
   on the pelvis, and three at the neck base, the head with the camera moving and the upper
   trapezius pulling on the neck).
5. Friction: ``frictionloss`` on every joint; on every wire a constant part plus guide friction
   that grows with tension (capstan, ``actuator``).
6. Segment masses off by a few percent (cables, screws, electronics not in CAD).
7. Camera mounting error in the head.
8. Hand-marker mounting error on the hands' brackets.
9. Sensors: tension-sensor bias and noise, encoder resolution; motor lag (``actuator``).
10. Translation in the description's open joints (Kengoro's: the humeral head in its glenoid
   and the scapula at its pivot move a few mm against springs as the muscles' pull changes;
   ``joint_play``).
11. Routes that shift with posture and load: each wire guide gives under the wire's pull, by up
   to 3 mm (``routes``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import mujoco
import numpy as np

from bodyimage.exceptions import InvalidInputError, ModelError
from bodyimage.robot.description import COMPLIANT_AXES
from bodyimage.robot.markers import MarkerSpec
from bodyimage.robot.model import RobotModel, default_scene_path, robot_or_default
from bodyimage.robot.reach import board_in_body, check_task, task_hand_marker
from bodyimage.sim.actuator import MuscleUnitParams, WireLaw
from bodyimage.sim.joint_play import add_joint_play
from bodyimage.sim.markers import add_marker, add_marker_board
from bodyimage.sim.routes import GuideParams, draw_guides, guide_sites
from bodyimage.sim.severity import DEFAULT_SEVERITY, check_severity
from bodyimage.sim.simulable import check_simulable
from bodyimage.sim.wheel import WHEEL_MODES, add_wheel
from bodyimage.transforms import quaternion

# ------------------------------------------------------------------------------------------
# Magnitudes. Each is a one-sigma (or nominal) value with its reasoning, at severity 1.
# ------------------------------------------------------------------------------------------

#: The severity's default and limit, and its check, live in ``sim/severity.py`` (a module the
#: command line reads without importing MuJoCo).

# 1. Via points. Bone parts are machined/printed to ~0.5 mm, pulley and wire-guide mounts add
# ~1 mm, and a wire leaves a 5 mm pulley at a posture-dependent tangent point rather than at its
# centre (up to ~3 mm): a few mm per axis in all.
VIA_POINT_STD = 0.002  # m per axis
VIA_POINT_CLIP = 0.005  # m per axis

# 2. Wrapping surfaces: the description's ``[simulator.wraps]`` with their reasoning (Kengoro's
# humeral heads and elbows in robot/kengoro.toml).

# 3. Wires. Kengoro's muscles are Dyneema (UHMWPE) wires of ~1.5–2 mm through pulleys, wound on
# a drum. The bare fibre stretches <1 mm at 300 N over a 0.5 m run (E ~ 100 GPa), but the braid
# bedding in, the wire's layers on the drum and the terminal knots make the whole unit soft at low
# tension and stiffen as it loads: ~1.2 mm at 40 N, ~4 mm at 300 N. Per-muscle spread: lengths of
# run and windings differ, ±25 % on the total, ±10 % on the shape.
WIRE_T_LOW, WIRE_T_HIGH = 40.0, 300.0  # N
WIRE_E_HIGH = 0.004  # m of stretch at WIRE_T_HIGH
WIRE_E_HIGH_LOGSTD = 0.25
WIRE_RATIO = 0.29  # e(40 N) / e(300 N); a stiffening law needs 0.133 < ratio < 0.365
WIRE_RATIO_LOGSTD = 0.10
# Damping on the stretch rate: the braid's hysteresis (loss factor ~0.1 at these strains) and the
# pulleys' rolling resistance; it gives the arm's slowest mode (shoulder rotation, ~3 Hz, weak
# moment arms) a damping ratio near 0.2. (Integrated explicitly: stable below ~1000 N s/m.)
WIRE_DAMPING = 400.0  # N s/m
# Creep and hysteresis (actuator.MuscleUnits): the law above is the wire's immediate stretch; a
# share of a change of load reaches the stretch only later. Each of two components (a standard
# linear solid) adds a creep stretch that relaxes toward α × the elastic stretch with time constant
# τ. Sources: the fibre (Dyneema SK66) deforms by a stress-linear delayed-elastic part with a wide
# spectrum of retardation times plus a slow plastic flow (Govaert, Bastiaansen & Leblans, Polymer
# 1993, "Stress-strain analysis of oriented polyethylene"); the braid adds fibre-fibre slip and
# bedding. A public test of a heat-set SK75 braid (9 mm), unloaded from ~20 % to ~8 % of its break
# load (our wires: 300 N on a ~2 mm braid of ~3.5 kN), recovered ~60 % of the stretch at once,
# ~30 % more within 30–45 min and the rest within ~12 h (an informal test). Kawaharazuka et al.
# name hysteresis and friction among the errors a static body image of Kengoro and Musashi keeps.
# Fast component (braid slip, seconds): α 0.12, τ 2 s, a loss factor α / (2 √(1 + α)) ≈ 0.06
# near 0.1 Hz on top of WIRE_DAMPING's viscous loss at a few Hz. Slow component (fibre, tens of
# minutes): α 0.35, τ 30 min: ~1 % more stretch within a minute, ~10 % within 10 min. Together
# ~68 % of a change of stretch is immediate, ~76 % after 10 s, ~95 % after 45 min (the braid
# test: ~60 % and ~90 %, after a heavier load held longer). Per wire ×exp(N(0, 0.3)) on each α
# and τ (lengths of run, knots, windings).
WIRE_CREEP = (0.12, 0.35)  # α of the fast and slow components
WIRE_CREEP_TIME = (2.0, 1800.0)  # s
WIRE_CREEP_LOGSTD = 0.3
WIRE_CREEP_TIME_LOGSTD = 0.3
# Friction in the guides and pulleys (a tendon friction loss, near-dry). Capstan part: a wire over
# contacts of total wrap θ and friction coefficient μ loses T (1 − e^{−μθ}) between its ends
# (Euler–Eytelwein), so its friction grows with the tension. Sliding guides (PTFE or polished
# metal against the UHMWPE braid, whose own friction is about PTFE's): μ ≈ 0.05–0.1, 0.07 here.
# Ball-bearing pulleys: the bearing plus the braid's bending loss around a pulley only ~5 wire
# diameters across, an equivalent μ ≈ 0.02 per rad (a public test of a 3.2 mm UHMWPE braid over a
# 15–20 mm bearing pulley at 180° transmitted ~89 %: 0.037 per rad; our pulleys carry a thinner
# wire). A Kengoro-class arm muscle leaves its module over the sensing pulley and runs over ~3
# more pulleys (~60° each) and ~1 sliding guide (~90°) to its insertion:
# μθ ≈ 0.07 × π/2 + 0.02 × π ≈ 0.17, i.e. ~16 % of the tension (6 N at 40 N, 47 N at 300 N).
# (This symmetric form is the loss with the wire running toward the motor; pulled out, the wire
# loses T (e^{μθ} − 1), 1.19 times more at μθ = 0.17.) Per wire ×exp(N(0, 0.4)): the scapula
# muscles run nearly straight, the deltoids over guides on the humeral head. Constant part f0:
# the contact seals and preload of the ~4 bearings on the way (~0.5 mN m each at a 5 mm radius:
# ~0.1 N) and the braid's bending stiffness at low tension, ×U(0.5, 1.5).
WIRE_GUIDE_MU = 0.07
WIRE_GUIDE_WRAP = np.pi / 2  # rad of sliding contact per wire
WIRE_PULLEY_MU = 0.02  # equivalent, per rad of wrap
WIRE_PULLEY_WRAP = np.pi  # rad of wrap over pulleys per wire (3 × 60°)
WIRE_MU_THETA = WIRE_GUIDE_MU * WIRE_GUIDE_WRAP + WIRE_PULLEY_MU * WIRE_PULLEY_WRAP  # ≈ 0.17
WIRE_MU_THETA_LOGSTD = 0.4
WIRE_FRICTION = 0.5  # N, f0
# The per-wire log-normal factors of creep, capstan and the wire's stretch stay within ×1/4..×4
# (at scale 1 that is beyond 3.4 sigma: it only matters when a severity widens the spreads).
WIRE_FACTOR_CLIP = 4.0
# Ideal robot: a linear wire of 1.5 MN/m (0.2 mm at 300 N, 40x stiffer than the real one at low
# tension): stretch changes of < 0.05 mm over the working tensions, negligible against moment
# arms of 10–100 mm. Linear, because a stiffening law this stiff chatters between slack and taut.
IDEAL_WIRE_STIFFNESS = 1.5e6  # N/m
IDEAL_WIRE_DAMPING = 300.0  # N s/m
IDEAL_TIMESTEP = 0.001  # s; with 2 ms steps wires this stiff oscillate (explicit stiffness)

# Motor: Kengoro-class muscle module (BLDC motor, ~50:1 gear, 6 mm drum): position-loop time
# constant of ~30 ms, wire speed limit ~0.1 m/s. Tension limit 300 N (the module's rating).
MOTOR_LAG = 0.03  # s
MOTOR_LAG_STD = 0.1  # relative
MOTOR_MAX_SPEED = 0.1  # m/s
TENSION_MAX = 300.0  # N
# Tension sensor: a load cell under the wire's pulley with a 12-bit ADC: noise ~0.7 N, zero offset
# after calibration ~1.5 N. Encoder: 1 µm of wire per count (well below any effect here).
TENSION_NOISE = 0.7  # N
TENSION_BIAS_STD = 1.5  # N
ENCODER_RESOLUTION = 1e-6  # m

# 4. Compliant hinges (a spine, a neck): the description's ``[simulator.compliance]`` with their
# reasoning (Kengoro's in robot/kengoro.toml). Each hinge's stiffness ±20 % per robot; the
# compliance (1 / stiffness) scales with the severity.
COMPLIANCE_STD = 0.2  # relative

# 5. Joint friction. Ball bearings with seals and the servo gears: 0.02–0.05 N m, ×U(0.5, 1.5).
FRICTION = {
    "scapula": 0.05,  # spherical plain bearing of the clavicle module
    "shoulder": 0.03,
    "elbow": 0.02,
    "servo": 0.02,
}

# MuJoCo's friction is a soft constraint: with its default impedance a joint loaded to 80 % of its
# breakaway torque creeps ~0.7°/s. Impedance 0.99 makes it ~0.07°/s, closer to dry friction.
DRY_FRICTION_SOLIMP = [0.99, 0.99, 0.001, 0.5, 2.0]

# 6. Masses: arm segments and head ±3 % (cables, screws, electronics).
MASS_STD = 0.03

# 7. Camera mount: the head camera is screwed to a printed bracket: ±2 mm per axis, ±1° per axis.
CAMERA_POS_STD = 0.002  # m
CAMERA_ROT_STD = np.radians(1.0)  # rad

# 8. Hand markers: each plate is glued to a printed bracket screwed to the back of the hand; the
# software assumes the CAD pose. Print and assembly tolerance ~1 mm per axis, the plate's seat
# ~1° per axis (a 70 mm bracket whose screw holes have 0.5 mm play tilts it by ~0.4°, the glued
# plate adds as much).
MARKER_POS_STD = 0.001  # m per axis, hand frame
MARKER_ROT_STD = np.radians(1.0)  # rad per axis

_STREAMS = {
    "via": 1,
    "wrap": 2,
    "wire": 3,
    "compliance": 4,
    "friction": 5,
    "mass": 6,
    "camera": 7,
    "sensor": 8,
    "motor": 9,
    "wire_friction": 10,
    "marker": 11,
    "wire_creep": 12,
    "wire_capstan": 13,
    "joint_play": 14,
    "routes": 15,
}


@dataclass
class DeformationReport:
    """What was done to the nominal model, for one seed (every value in SI units).

    Attributes:
        seed: the robot's seed.
        ideal: whether every deformation is off.
        wheel: wheel mode.
        via_point_offsets: {site: offset (3,)} in the site's body frame, m.
        wraps: {muscle: {"geom", "type", "radius"}}.
        muscle_units: wire laws, motor and sensor properties, per muscle in tendon order.
        compliance: {joint: {"stiffness", "damping", "springref"}} of the compliant hinges.
        frictionloss: {joint: N m}.
        wire_friction: {muscle: N}, the constant part of the wire's friction (seals and
            preload; the capstan part that grows with tension is in ``muscle_units``).
        mass_scale: {body: factor}.
        camera_pos_error: offset of the head camera in the head frame, m.
        camera_rot_error: rotation vector of the camera's mounting error (camera frame), rad.
        marker_pos_error: {side: offset of the hand marker in the hand frame}, m.
        marker_rot_error: {side: rotation vector of the hand marker's mounting error}, rad.
        joint_play: {slide joint: {"stiffness" N/m, "damping" N s/m, "stop" m}}, the
            translation of the open joints (``joint_play``).
        guides: the compliant wire guides (``routes``); None on the ideal robot.
        severity: the scale of every spread, offset, friction and compliance (see
            :func:`build_plant_spec`).
    """

    seed: int
    ideal: bool
    wheel: str
    via_point_offsets: dict[str, np.ndarray] = field(default_factory=dict)
    wraps: dict[str, dict[str, Any]] = field(default_factory=dict)
    muscle_units: MuscleUnitParams | None = None
    compliance: dict[str, dict[str, float]] = field(default_factory=dict)
    frictionloss: dict[str, float] = field(default_factory=dict)
    wire_friction: dict[str, float] = field(default_factory=dict)
    mass_scale: dict[str, float] = field(default_factory=dict)
    camera_pos_error: np.ndarray = field(default_factory=lambda: np.zeros(3))
    camera_rot_error: np.ndarray = field(default_factory=lambda: np.zeros(3))
    marker_pos_error: dict[str, np.ndarray] = field(default_factory=dict)
    marker_rot_error: dict[str, np.ndarray] = field(default_factory=dict)
    joint_play: dict[str, dict[str, float]] = field(default_factory=dict)
    guides: GuideParams | None = None
    severity: float = 1.0

    def summary(self) -> dict[str, Any]:
        """JSON-friendly magnitudes: per kind, the largest and typical values."""
        via = np.array(list(self.via_point_offsets.values())) if self.via_point_offsets else None
        mu = self.muscle_units
        out: dict[str, Any] = {
            "seed": self.seed,
            "severity": self.severity,
            "ideal": self.ideal,
            "wheel": self.wheel,
        }
        if via is not None:
            norms = np.linalg.norm(via, axis=1)
            out["via_point_error_mm"] = {
                "rms": float(np.sqrt(np.mean(norms**2)) * 1e3),
                "max": float(norms.max() * 1e3),
            }
        out["wraps"] = {k: dict(v) for k, v in self.wraps.items()}
        if mu is not None:
            w = mu.wire
            e40 = w.stretch(np.full(len(w.a), 40.0))
            e300 = w.stretch(np.full(len(w.a), 300.0))
            out["wire_stretch_mm"] = {
                "at_40N": [float(e40.min() * 1e3), float(e40.max() * 1e3)],
                "at_300N": [float(e300.min() * 1e3), float(e300.max() * 1e3)],
            }
            out["tension_bias_N"] = [float(mu.tension_bias.min()), float(mu.tension_bias.max())]
            ratio, time = np.asarray(mu.creep_ratio, float), np.asarray(mu.creep_time, float)
            loss = -np.expm1(-np.asarray(mu.capstan, float))
            out["wire_creep"] = {
                "ratio": [float(ratio.min()), float(ratio.max())],
                "time_s": [float(time.min()), float(time.max())],
            }
            out["wire_capstan_loss"] = [float(loss.min()), float(loss.max())]
        out["compliance"] = self.compliance
        out["joint_play"] = self.joint_play
        if self.guides is not None:
            k = np.asarray(self.guides.stiffness)
            out["guide_stiffness_N_per_mm"] = [float(k.min() / 1e3), float(k.max() / 1e3)]
        out["frictionloss_Nm"] = self.frictionloss
        out["wire_friction_N"] = self.wire_friction
        out["mass_scale"] = self.mass_scale
        out["camera_pos_error_mm"] = (np.asarray(self.camera_pos_error) * 1e3).tolist()
        out["camera_rot_error_deg"] = np.degrees(self.camera_rot_error).tolist()
        out["hand_marker_pos_error_mm"] = {
            k: (np.asarray(v) * 1e3).tolist() for k, v in self.marker_pos_error.items()
        }
        out["hand_marker_rot_error_deg"] = {
            k: np.degrees(v).tolist() for k, v in self.marker_rot_error.items()
        }
        return out


def _rng(seed: int, stream: str) -> np.random.Generator:
    return np.random.default_rng([int(seed), _STREAMS[stream]])


def _rotvec_matrix(v: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    angle = float(np.linalg.norm(v))
    if angle < 1e-15:
        return np.eye(3)
    mujoco.mju_axisAngle2Quat(q, v / angle, angle)
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, q)
    return r.reshape(3, 3)


def _muscle_paths(spec: mujoco.MjSpec) -> list[tuple[str, list[str], dict[str, Any]]]:
    """(name, sites, attributes) of each muscle in the model's order: the sites of its path
    (via-point offsets and guides act on them; side sites are not among them) and, in
    ``attributes["path"]``, the whole path as ``("site", name)`` and ``("geom", name, side
    site)`` items (a model's own wrapping surfaces, check_simulable)."""
    out = []
    for t in spec.tendons:
        sites, path = [], []
        for w in t.path:
            if w.type == mujoco.mjtWrap.mjWRAP_SITE:
                sites.append(w.target.name)
                path.append(("site", w.target.name))
            elif w.type in (mujoco.mjtWrap.mjWRAP_SPHERE, mujoco.mjtWrap.mjWRAP_CYLINDER):
                path.append(("geom", w.target.name, w.sidesite.name if w.sidesite else ""))
            else:  # check_simulable refused it already
                raise InvalidInputError(f"Nominal muscle {t.name!r} is not a path of sites.")
        attrs = {"width": t.width, "rgba": np.array(t.rgba), "path": path}
        out.append((t.name, sites, attrs))
    return out


def _via_point_errors(
    spec: mujoco.MjSpec, paths, rng, report: DeformationReport, severity: float
) -> None:
    sites = sorted({s for _, p, _ in paths for s in p})
    clip = VIA_POINT_CLIP * severity
    for name in sites:  # sorted: the draw order does not depend on the file's order
        off = np.clip(severity * rng.normal(0.0, VIA_POINT_STD, 3), -clip, clip)
        site = spec.site(name)
        site.pos = np.array(site.pos) + off
        report.via_point_offsets[name] = off


def _add_wraps(
    spec: mujoco.MjSpec, robot: RobotModel, paths, rng, report: DeformationReport, severity: float
) -> dict[str, list]:
    """The description's wrapping surfaces (``[simulator.wraps]``: Kengoro's humeral heads and
    elbows) with their side sites; return {muscle: new path} for the wrapped muscles.

    The wrapping surfaces are the robot's shape, present at any severity > 0; the severity scales
    the spread of their radii (one draw per surface, in the description's order).
    """
    nominal = {name: attrs["path"] for name, _, attrs in paths}
    new_paths: dict[str, list] = {}
    for wrap in robot.description.wraps:
        body = _wrap_body(spec, robot, wrap)
        radius = wrap.radius + severity * rng.normal(0.0, wrap.radius_std)
        _add_wrap_geom(body, wrap, radius)
        for item in wrap.muscles:
            sites = new_paths.get(item.muscle)
            sites = sites or list(nominal.get(item.muscle, []))
            where = f"simulator.wraps.{wrap.name}: muscle {item.muscle!r}"
            if ("site", item.before) not in sites:
                raise ModelError(
                    f"{robot.description.where}: {where}: {item.before!r} is not a site of its "
                    "path (docs/robot.md, 'Simulator')."
                )
            _add_side_site(spec, body, wrap, item, radius, report)
            k = sites.index(("site", item.before))
            wrapped = ("geom", f"{wrap.name}_wrap", item.side_site)
            new_paths[item.muscle] = [*sites[:k], wrapped, *sites[k:]]
            report.wraps[item.muscle] = {
                "geom": f"{wrap.name}_wrap", "type": wrap.shape, "radius": float(radius),
            }  # fmt: skip
    return new_paths


def _wrap_body(spec: mujoco.MjSpec, robot: RobotModel, wrap) -> mujoco.MjsBody:
    body = spec.body(wrap.body)
    if body is None:
        raise ModelError(
            f"{robot.description.where}: simulator.wraps.{wrap.name}.body: {wrap.body!r} is no "
            "body of the model (docs/robot.md, 'Simulator')."
        )
    return body


def _add_wrap_geom(body: mujoco.MjsBody, wrap, radius: float) -> None:
    """The wrapping surface on its body (hidden, massless, no contact), radius ``radius`` m."""
    sphere = wrap.shape == "sphere"
    body.add_geom(
        name=f"{wrap.name}_wrap",
        type=mujoco.mjtGeom.mjGEOM_SPHERE if sphere else mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[radius, 0.0 if sphere else wrap.half_length, 0.0],
        pos=list(wrap.pos),
        quat=list(wrap.quat),
        contype=0,
        conaffinity=0,
        group=3,
        mass=0.0,
        rgba=[0.5, 0.5, 0.9, 0.3],
    )


def _add_side_site(spec, body, wrap, item, radius: float, report: DeformationReport) -> None:
    """``item``'s side site (once per name). Without ``side_radii`` it lies twice the radius
    from the centre toward the site the wrap goes before, a guide on the surface, which cannot
    sit inside it: that site is kept at least 1 mm proud of it."""
    if spec.site(item.side_site) is not None:
        return
    centre = np.array(wrap.pos)
    if item.side_radii is not None:
        body.add_site(name=item.side_site, pos=centre + radius * np.array(item.side_radii))
        return
    guide = spec.site(item.before)
    offset = np.array(guide.pos) - centre
    dist = float(np.linalg.norm(offset))
    if dist < radius + 0.001:
        moved = centre + offset * (radius + 0.001) / dist
        shift = moved - np.array(guide.pos)
        guide.pos = moved
        report.via_point_offsets[guide.name] = (
            report.via_point_offsets.get(guide.name, np.zeros(3)) + shift
        )
    body.add_site(name=item.side_site, pos=centre + offset / dist * 2.0 * radius)


def _wire_friction(spec: mujoco.MjSpec, rng, report: DeformationReport, scale: float = 1.0) -> None:
    """Constant part f0 of each wire's Coulomb friction in its pulleys and guides (a tendon
    friction loss, near-dry), N; ``scale`` multiplies it and its spread (0: none). The part that
    grows with the tension (capstan) is set at run time by ``actuator.MuscleUnits`` from
    ``MuscleUnitParams.capstan``; it keeps the near-dry impedance set here."""
    scale = _check_scale(scale)
    for t in spec.tendons:
        value = float(scale * WIRE_FRICTION * rng.uniform(0.5, 1.5))
        t.frictionloss = value
        t.solimp_friction = DRY_FRICTION_SOLIMP
        report.wire_friction[t.name] = value


def _rebuild_tendons(spec: mujoco.MjSpec, paths, new_paths: dict[str, list]) -> None:
    """Replace the tendons, in their original order, wrapping where ``new_paths`` says."""
    for t in list(spec.tendons):
        spec.delete(t)
    for name, _, attrs in paths:
        t = spec.add_tendon(name=name)
        t.width = attrs["width"]
        t.rgba = attrs["rgba"]
        for item in new_paths.get(name, attrs["path"]):
            if item[0] == "site":
                t.wrap_site(item[1])
            else:
                t.wrap_geom(item[1], item[2])


def _add_compliance(
    spec: mujoco.MjSpec, robot: RobotModel, rng, ideal: bool, report: DeformationReport,
    severity: float,
) -> None:  # fmt: skip
    """The description's compliant hinges (``[simulator.compliance]``: Kengoro's lumbar spine and
    neck); the compliance (1 / stiffness) and its spread scale with the severity."""
    if ideal:
        return
    for entry in robot.description.compliance:
        body = spec.body(entry.body)
        if body is None:
            raise ModelError(
                f"{robot.description.where}: simulator.compliance.{entry.name}.body: "
                f"{entry.body!r} is no body of the model (docs/robot.md, 'Simulator')."
            )
        for axis, k0 in entry.stiffness:
            name = f"{entry.name}_{axis}"
            k = float(k0 * np.exp(severity * rng.normal(0.0, COMPLIANCE_STD)) / severity)
            body.add_joint(
                name=name,
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=list(COMPLIANT_AXES[axis]),
                pos=np.array(entry.pivot),
                stiffness=[k, 0.0, 0.0],
                damping=[entry.damping, 0.0, 0.0],
                armature=0.0,
                range=[-15.0, 15.0],  # the scene compiles angles in degrees
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            )
            report.compliance[name] = {"stiffness": k, "damping": entry.damping, "springref": 0.0}


def _joint_kinds(robot: RobotModel) -> dict[str, str]:
    """Each joint's friction kind (FRICTION), from the description: the scapula's joints
    (``scapula``), the servos' (``servo``), the joints of the first body past the scapula
    (``shoulder``: the glenohumeral joint) and the rest of the muscle-driven arm (``elbow``)."""
    m, kinds = robot.model, {}
    for side in robot.arms:
        scapula, servos = set(robot.scapula_joints(side)), set(robot.servo_joints(side))
        shoulder_body = None
        for name in robot.arm_joints(side):
            body = int(m.jnt_bodyid[robot.joint_id(name)])
            if name in scapula or name in servos:
                kinds[name] = "scapula" if name in scapula else "servo"
                continue
            shoulder_body = body if shoulder_body is None else shoulder_body
            kinds[name] = "shoulder" if body == shoulder_body else "elbow"
    for name in robot.joint_names:  # a joint outside the arms (none on Kengoro): a servo's
        kinds.setdefault(name, "servo")
    return kinds


def _add_friction(spec: mujoco.MjSpec, robot: RobotModel, rng, ideal, report, severity) -> None:
    kinds = _joint_kinds(robot)
    for name in robot.joint_names:
        draw = rng.uniform(-0.5, 0.5)
        value = 0.0 if ideal else severity * FRICTION[kinds[name]] * (1.0 + draw)
        joint = spec.joint(name)
        joint.frictionloss = value
        joint.solimp_friction = DRY_FRICTION_SOLIMP
        report.frictionloss[name] = float(value)


def _mass_bodies(robot: RobotModel) -> list[str]:
    """The bodies whose masses vary: each arm's segments (the bodies of its joints, from the
    body outward, arm by arm) and the head (the camera's body)."""
    m, names = robot.model, []
    for side in robot.arms:
        for joint in robot.arm_joints(side):
            body = mujoco.mj_id2name(
                m, mujoco.mjtObj.mjOBJ_BODY, m.jnt_bodyid[robot.joint_id(joint)]
            )
            if body not in names:
                names.append(body)
    camera = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, robot.head_camera)
    head = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.cam_bodyid[camera])
    return names + ([head] if head not in names else [])


def _scale_masses(
    spec: mujoco.MjSpec,
    robot: RobotModel,
    rng,
    ideal: bool,
    report: DeformationReport,
    severity: float,
) -> None:
    if ideal:
        return
    for name in _mass_bodies(robot):
        factor = float(np.exp(severity * rng.normal(0.0, MASS_STD)))
        for g in spec.body(name).geoms:
            if not np.isnan(g.mass):
                g.mass = g.mass * factor
        report.mass_scale[name] = factor


def _camera_error(
    spec: mujoco.MjSpec, rng, ideal: bool, report: DeformationReport, severity: float, camera: str
) -> None:
    cam = spec.camera(camera)  # orientation already resolved to a quaternion
    if ideal:
        return
    dpos = severity * rng.normal(0.0, CAMERA_POS_STD, 3)
    drot = severity * rng.normal(0.0, CAMERA_ROT_STD, 3)
    cam.pos = np.array(cam.pos) + dpos
    q = np.array(cam.quat, dtype=float)
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, q)
    cam.quat = quaternion(r.reshape(3, 3) @ _rotvec_matrix(drot))
    report.camera_pos_error = dpos
    report.camera_rot_error = drot


def _check_scale(scale: float) -> float:
    value = float(scale)
    if not np.isfinite(value) or value < 0.0:
        raise InvalidInputError(f"A deformation scale must be finite and >= 0; got {scale!r}.")
    return value


def _wire_factor(z: np.ndarray, logstd: float, scale: float) -> np.ndarray:
    """Per-wire log-normal factor ``exp(scale · logstd · z)`` within ×1/WIRE_FACTOR_CLIP..×clip."""
    clip = np.log(WIRE_FACTOR_CLIP)
    return np.exp(np.clip(scale * logstd * z, -clip, clip))


def _muscle_units(seed: int, ideal: bool, n: int, scale: float = 1.0) -> MuscleUnitParams:
    """The muscle units of robot ``seed``: wire laws, creep, capstan friction, motors, sensors.

    Args:
        seed: the robot.
        ideal: nearly inextensible linear wires, no creep, no capstan friction, exact sensors.
        n: number of muscles.
        scale: multiplies every per-muscle spread (the wire laws', the motor lags', the tension
            sensors' biases, the creep and capstan factors') and every creep and capstan
            magnitude: 0 gives nominal wires without creep or capstan friction, 1 the physical
            estimates above. The draws do not depend on it: the same seed is the same robot at
            every scale. Time constants and the wire law's nominal shape are not magnitudes and
            do not scale; the sensor noise is not a property of the robot's build and does not.
    """
    scale = _check_scale(scale)
    rng_w, rng_s, rng_m = _rng(seed, "wire"), _rng(seed, "sensor"), _rng(seed, "motor")
    e_high_draw = _wire_factor(rng_w.standard_normal(n), WIRE_E_HIGH_LOGSTD, scale)
    ratio_draw = np.exp(scale * rng_w.normal(0.0, WIRE_RATIO_LOGSTD, n))
    bias_draw = scale * rng_s.normal(0.0, TENSION_BIAS_STD, n)
    lag_draw = np.exp(scale * rng_m.normal(0.0, MOTOR_LAG_STD, n))
    # New streams, so that the draws above (every existing robot) stay as they were.
    rng_c, rng_f = _rng(seed, "wire_creep"), _rng(seed, "wire_capstan")
    creep_z, creep_time_z = rng_c.standard_normal((2, n)), rng_c.standard_normal((2, n))
    capstan_z = rng_f.standard_normal(n)
    common = {
        "max_speed": MOTOR_MAX_SPEED,
        "tension_max": TENSION_MAX,
        "encoder_resolution": ENCODER_RESOLUTION,
    }
    if ideal:
        wire = WireLaw(
            a=np.full(n, IDEAL_WIRE_STIFFNESS),
            b=np.zeros(n),
            damping=np.full(n, IDEAL_WIRE_DAMPING),
        )
        return MuscleUnitParams(
            wire=wire,
            lag=np.full(n, MOTOR_LAG),
            tension_bias=np.zeros(n),
            tension_noise=0.0,
            **common,
        )
    e_high = WIRE_E_HIGH * e_high_draw
    ratio = np.clip(WIRE_RATIO * ratio_draw, 0.2, 0.35)
    wire = WireLaw.from_elongations(
        ratio * e_high, e_high, WIRE_T_LOW, WIRE_T_HIGH, np.full(n, WIRE_DAMPING)
    )
    alpha = np.asarray(WIRE_CREEP)[:, None]
    tau = np.asarray(WIRE_CREEP_TIME)[:, None]
    return MuscleUnitParams(
        wire=wire,
        lag=MOTOR_LAG * lag_draw,
        tension_bias=bias_draw,
        tension_noise=TENSION_NOISE,
        creep_ratio=scale * alpha * _wire_factor(creep_z, WIRE_CREEP_LOGSTD, scale),
        creep_time=tau * _wire_factor(creep_time_z, WIRE_CREEP_TIME_LOGSTD, scale),
        capstan=scale * WIRE_MU_THETA * _wire_factor(capstan_z, WIRE_MU_THETA_LOGSTD, scale),
        **common,
    )


def muscle_actuator(spec: mujoco.MjSpec, muscle: str) -> mujoco.MjsActuator:
    """The actuator that pulls ``muscle``: the one of its name (Kengoro's tension motors), else
    the one whose target it is (MyoArm's muscles ``DELT1`` on tendon ``DELT1_tendon``)."""
    act = spec.actuator(muscle)
    if act is not None and act.target == muscle:
        return act
    found = [a for a in spec.actuators if a.target == muscle]
    if len(found) != 1:
        raise InvalidInputError(
            f"Muscle {muscle!r} is pulled by {len(found)} actuators of the model; the simulated "
            "robot needs exactly one (docs/robot.md, 'Simulator')."
        )
    return found[0]


def _muscle_actuators(spec: mujoco.MjSpec, names: list[str], units: MuscleUnitParams) -> None:
    """Turn the nominal tension motors into muscle units (see ``actuator.MuscleUnits``).

    Activation = the motor's rest length (first-order position loop with the motor lag),
    control = its target (m), force = the wire's pull, affine in tendon length and velocity (the
    parameters are refreshed at run time), clamped to −tension_max..0 (pull only, torque limit).
    """
    w = units.wire
    for i, name in enumerate(names):
        act = muscle_actuator(spec, name)
        act.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
        act.dynprm[0] = float(units.lag[i])
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm[0] = float(w.a[i])
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.biasprm[0] = 0.0
        act.biasprm[1] = -float(w.a[i])
        act.biasprm[2] = -float(w.damping[i])
        act.gear[0] = 1.0
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-units.tension_max, 0.0]


def _add_hand_markers(
    spec: mujoco.MjSpec,
    robot: RobotModel,
    rng,
    ideal: bool,
    report: DeformationReport,
    severity: float,
) -> None:
    """Hand markers on their brackets, each mounted with its error (see MARKER_POS_STD)."""
    for side in robot.arms:
        dpos = severity * rng.normal(0.0, MARKER_POS_STD, 3)
        drot = severity * rng.normal(0.0, MARKER_ROT_STD, 3)
        report.marker_pos_error[side] = np.zeros(3) if ideal else dpos
        report.marker_rot_error[side] = np.zeros(3) if ideal else drot
        marker = mounted_hand_marker(report, side, robot)
        body = spec.body(marker.body)
        if robot.is_kengoro:  # from the back of the fist (thumb side) to the plate
            base = np.array([0.04, 0.0, -0.03])
        else:  # from the hand site (robot.reach)
            base = np.array(spec.site(robot.hand_site(side)).pos, dtype=float)
        tip = marker.pos - marker.rotation[:, 2] * 0.009  # capsule end stays behind the plate
        body.add_geom(
            name=f"{side}_marker_bracket",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[0.005, 0.0, 0.0],
            fromto=[*base, *tip],
            rgba=[0.3, 0.3, 0.32, 1.0],
            contype=0,
            conaffinity=0,
            group=1,
            mass=0.01,
        )
        add_marker(spec, marker, body)


def mounted_hand_marker(
    report: DeformationReport, side: str, robot: RobotModel | None = None
) -> MarkerSpec:
    """``side``'s hand marker as this robot has it mounted (nominal pose plus its error)."""
    nominal = task_hand_marker(robot_or_default(robot), side)
    return replace(
        nominal,
        pos=nominal.pos + report.marker_pos_error.get(side, np.zeros(3)),
        rotation=nominal.rotation @ _rotvec_matrix(report.marker_rot_error.get(side, np.zeros(3))),
    )


def _nominal_torso_pose(spec: mujoco.MjSpec, torso: str) -> tuple[np.ndarray, np.ndarray]:
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, torso)
    return d.xpos[b].copy(), d.xmat[b].reshape(3, 3).copy()


def _set_upright_references(
    spec: mujoco.MjSpec, robot: RobotModel, report: DeformationReport
) -> None:
    """Spring references of the upright compliant hinges (Kengoro's lumbar spine) that put their
    body where the nominal model has it at keyframe ``initial``."""
    upright = [
        f"{entry.name}_{axis}"
        for entry in robot.description.compliance
        if entry.upright
        for axis, _ in entry.stiffness
    ]
    hinges = [name for name in upright if name in report.compliance]
    if not hinges:
        return
    m = spec.compile()
    d = mujoco.MjData(m)
    q0 = robot.keyframe("initial")
    for name, value in zip(robot.joint_names, q0, strict=True):
        d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = value
    mujoco.mj_forward(m, d)
    for name in hinges:
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        dof = m.jnt_dofadr[jid]
        k = report.compliance[name]["stiffness"]
        ref = float(d.qfrc_bias[dof] / k)  # −k (0 − ref) = gravity load at q = 0
        spec.joint(name).springref = float(np.degrees(ref))  # degrees in the spec
        report.compliance[name]["springref"] = ref


def _robot_for_task(robot: RobotModel, task: str, wheel: str) -> RobotModel:
    """``robot`` if the simulator can run ``task`` on it, else a clear error."""
    if check_task(task) == "wheel":
        return robot.require_kengoro("The wheel task")
    if wheel != "none":
        raise InvalidInputError(
            f"The reach task has no wheel: its wheel mode is 'none', not {wheel!r}."
        )
    return robot


def _deform(spec: mujoco.MjSpec, robot: RobotModel, paths, report: DeformationReport) -> None:
    """Every deformation of robot ``report.seed`` at ``report.severity``, with the description's
    ``[simulator]`` parts (docs/architecture.md, "The simulated robot"); each draws from its own
    stream, in this order."""
    seed, ideal, severity = report.seed, report.ideal, report.severity
    if not ideal:
        _via_point_errors(spec, paths, _rng(seed, "via"), report, severity)
        new_paths = _add_wraps(spec, robot, paths, _rng(seed, "wrap"), report, severity)
        _rebuild_tendons(spec, paths, new_paths)
        _wire_friction(spec, _rng(seed, "wire_friction"), report, scale=severity)
    _add_compliance(spec, robot, _rng(seed, "compliance"), ideal, report, severity)
    if not ideal:
        open_joints = robot.description.joint_play
        report.joint_play = add_joint_play(spec, _rng(seed, "joint_play"), severity, open_joints)
        sites = guide_sites([p[1] for p in paths])
        report.guides = draw_guides(sites, _rng(seed, "routes"), severity)
    _add_friction(spec, robot, _rng(seed, "friction"), ideal, report, severity)
    _scale_masses(spec, robot, _rng(seed, "mass"), ideal, report, severity)
    _camera_error(spec, _rng(seed, "camera"), ideal, report, severity, robot.head_camera)
    report.muscle_units = _muscle_units(seed, ideal, len(paths), scale=severity)
    _muscle_actuators(spec, [p[0] for p in paths], report.muscle_units)
    _add_hand_markers(spec, robot, _rng(seed, "marker"), ideal, report, severity)
    _set_upright_references(spec, robot, report)


def build_plant_spec(
    seed: int = 0,
    ideal: bool = False,
    wheel: str = "mounted",
    severity: float = DEFAULT_SEVERITY,
    *,
    robot: RobotModel | None = None,
    task: str = "wheel",
) -> tuple[mujoco.MjSpec, DeformationReport]:
    """The actual robot's model for ``seed``, as an editable spec, with what was deformed.

    Args:
        seed: which robot; every deformation is drawn from it.
        ideal: every deformation off and nearly inextensible wires (the same as severity 0).
        severity: scale of every spread, offset, friction and compliance (see
            :data:`DEFAULT_SEVERITY`); 0 is the ideal robot. The wires keep their physical law
            (only its per-muscle spread scales). The same seed draws the same unit deviations at
            every severity, so a robot at severity 2 is the robot at severity 1 made twice as
            wrong.
        wheel: ``mounted`` (steering wheel with hub marker), ``removed`` (marker on a stand at
            the wheel's centre of rotation) or ``none``.
        robot: the nominal robot (default Kengoro). Any description builds: the generic
            mechanisms (with the description's wrapping surfaces, compliant hinges and open
            joints) apply to every robot.
        task: ``wheel`` (Kengoro's; ``wheel`` says its mode) or ``reach`` (any robot: the marker
            board of ``robot.reach`` as the object, no wheel; ``wheel`` must be ``none``).

    Returns:
        (spec, report). Compile with ``spec.compile()``.
    """
    if wheel not in WHEEL_MODES:
        from bodyimage.exceptions import UnknownNameError

        raise UnknownNameError("wheel mode", wheel, WHEEL_MODES)
    severity = 0.0 if ideal else check_severity(severity)
    ideal = severity == 0.0
    robot = _robot_for_task(robot_or_default(robot), task, wheel)
    check_simulable(robot)
    scene = default_scene_path() if robot.is_kengoro else robot.scene_path
    spec = mujoco.MjSpec.from_file(str(scene))
    report = DeformationReport(seed=int(seed), ideal=ideal, wheel=wheel, severity=severity)
    # Keyframes are in the nominal qpos layout, which the added joints change: the plant maps
    # nominal postures by joint name instead.
    for key in list(spec.keys):
        spec.delete(key)
    # Resolve the camera's orientation to a quaternion before perturbing it.
    head_cam = spec.camera(robot.head_camera)
    head_cam.quat = _camera_quat(spec, robot.head_camera)
    head_cam.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    torso_pos, torso_rot = _nominal_torso_pose(spec, robot.body_frame)
    paths = _muscle_paths(spec)
    if [p[0] for p in paths] != list(robot.muscle_names):
        raise InvalidInputError("The nominal model's muscles are not in the expected order.")
    _deform(spec, robot, paths, report)
    if task == "wheel":
        add_wheel(spec, wheel, torso_pos, torso_rot)
    else:
        add_marker_board(spec, board_in_body(robot), torso_pos, torso_rot)
    # Integrator: implicitfast, which integrates the muscle units' velocity terms (the wires'
    # damping, on the tendon velocities) implicitly along with the joints' damping. Semi-implicit
    # Euler treats only joint damping implicitly; with it, under strong co-contraction (the
    # stiffening wires at ~300 N) an arm's scapula and shoulder roll counter-rotated at ~160 Hz,
    # the stability limit 1 / (pi dt) of a 2 ms step: a numerical vibration, not the robot's
    # (``studies/chatter_probe.py --count 100 --integrator euler``; the plant test
    # ``test_a_co_contracted_robot_holds_still``). It costs ~5 us a step holding still and about
    # a quarter of the environments' speed under random actions (docs/experiments.md, "Speed").
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if ideal:
        # The ideal robot's nearly inextensible wires need a 1 ms step to stay stable.
        spec.option.timestep = IDEAL_TIMESTEP
    # Rendering: the head camera's images come from the offscreen buffer.
    spec.visual.global_.offwidth = max(spec.visual.global_.offwidth, 1280)
    spec.visual.global_.offheight = max(spec.visual.global_.offheight, 960)
    return spec, report


def _camera_quat(spec: mujoco.MjSpec, camera: str) -> np.ndarray:
    """The head camera's orientation in the head frame as a quaternion, from the compiled model."""
    m = spec.compile()
    cid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    return m.cam_quat[cid].copy()
