r"""The robot's hands: a palm, a fixed thumb and one driven finger group that close on the rim.

Each ``{side}_hand`` body of the plant gets contact pads, a finger link on a hinge, its motor
``{side}_fingers`` and a hand–rim contact sensor (:func:`add_hand`); the grip on the steering
wheel is then made of contact alone (:class:`bodyimage.sim.wheel.Grips` closes, opens and
monitors the hands; :class:`HandDrive` is the hands' runtime interface).

Grip frame. At the nominal grip the rim's centre line passes through the ``{side}_hand_grip``
site (``WheelGeometry.grip_rotation``): the hand's y axis is the radial direction, its z axis
the column toward the driver, and the rim crosses the palm obliquely (the hand's x axis is the
rim tangent turned by the grip obliquity, −35°, about y). The hand's channel is built in the
frame of that pose, fixed in the hand (:func:`grip_frame`): origin at the grip site; ``p``
toward the palm (the rim's outer side: the palm faces the wheel centre), ``n`` along the column
toward the driver (the wrist side), ``t = p × n`` along the rim. Positions are (t, p, n), m.

Channel for the 30 mm rim tube (``CHANNEL_RADIUS`` R = 15 mm), seen along the rim; every pad is
a pair of 5 mm rubber bulges (spheres), 24 mm apart along the rim, touching the tube::

                 n (driver, wrist)
                 ^      thumb pad (70° from the palm's contact)
                 |    o
               .-+-.
              /  |  \  o  palm pad (p = R)
             |   +---|----> p (outside of the rim)
              \     /
            o  '---'
          finger pad (at 215°, opposite the palm–thumb bisector)
                 \
                  \____ finger face, straight, to the hinge H = (p 19, n −53) mm

- Palm pad: touches the tube on its outer side.
- Thumb pad: fixed, 70° round the tube from the palm toward the driver. Kengoro-class hands have
  few motors: the thumb is set in opposition and does not move in this grip.
- Finger group (the four fingers as one link, ``{side}_finger``): a straight link hinged at the
  palm's distal edge on the dash side, about an axis along t. Closed, its face is tangent to the
  tube opposite the bisector of palm and thumb, so it pushes the tube into their corner: three
  contacts whose normals enclose the tube, which leaves the hand only by opening the finger or
  by sliding along the rim. The hinge lies on the face's plane, so the face's normal at the
  contact is perpendicular to the lever (``FINGER_LEVER`` = 54.5 mm): the squeeze is exactly
  torque / lever, and friction at the finger's pad (along the finger) passes through the hinge
  and neither opens nor closes it. Joint angle 0 is open (the finger straight along −n, in the
  palm's plane: a flat hand that the rim leaves toward the driver or the wheel centre); +
  closes; ``FINGER_OPEN`` = 145° on a tube centred on the site; the stop 20° further (closed on
  nothing). Corner 70° rather than 90°: a tube pressed into a 90° corner with μ = 0.9 wedges
  (friction nearly self-locks it there, and MuJoCo's soft friction then inflates the normal
  forces several-fold while it slides); at 70° it does not.

Grasp force, Kengoro-class. Kengoro's hands are light, few-motor hands: the fingers are driven
through wires or spur gears by a small motor in the hand or forearm (a 12–13 mm DC motor of
~12 mN m through ~160:1 at ~80 % efficiency: ~1.5 N m at the finger's base). At the finger's
54.5 mm lever that is 25 N of squeeze (``FINGER_SQUEEZE``): a few tens of newtons, the light
power grip of a hand made for tools and a badminton racket rather than for hanging on a bar
(an adult's maximal grip is 300–500 N; people steer a parked car with 10–30 N). The motor is a
constant-torque drive (closing is a current limit, no position loop): ``FINGER_TORQUE`` =
squeeze × lever + the return spring at the contact, 1.5 N m. The drive is back-drivable (no
worm gear): a pull that loads the finger's pad with more than 25 N opens the finger.

What a closed hand holds (μ = 0.9; ΣN, the sum of the tube's normal forces, depends on the
seat: 2 F = 50 N pinched between the finger and the palm or the thumb, F (1 + 1/cos 35°) =
55.5 N seated on all three; which one is the history of the closing, as for a real hand):
- along the rim, μ ΣN = 45–50 N, then it slides (and still holds the rim);
- about the tube, μ ΣN R = 0.68–0.75 N m, then it rolls (torsional and rolling friction add
  < 0.02 N m);
- along the finger's normal (outward and toward the driver, :func:`opening_direction`), the
  squeeze, 25 N: a larger pull opens the finger and the hand comes off;
- pushed into the palm or the thumb: what the arm pushes (the pads sink 0.01 mm under 50 N).

Finger dynamics: return spring 0.05 N m/rad (rest 17° past the open stop: with the motor off
the finger stays open, 0.015 N m against the stop); armature 2e-4 kg m² (a ~1e-8 kg m² rotor
through 160:1); damping 0.075 N m s/rad, the motor's torque–speed line (free speed 20 rad/s at
full torque): 0.14 s from open to closed, as fast as a person's fingers; ~25 ms from the
pre-grasp (``FINGER_PREGRASP``), in which a person places the hand on the rim. Finger mass
30 g, taken from the palm's 0.4 kg (the hand's mass is unchanged).

Contact: only the pads and the rim collide (``GRIP_CONTACT_BIT``); the pads' parameters make
the contact (geom priority 1): :data:`PAD_FRICTION`, :data:`PAD_CONDIM`, :data:`GRIP_SOLREF`,
:data:`GRIP_SOLIMP`, :data:`IMPRATIO`. Every collision geom of the hand is in geom group 3
(hidden, like the wrapping surfaces): the head camera's images show the robot's palm box as
before.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from bodyimage.robot.model import SIDES, check_side
from bodyimage.robot.wheel import WheelGeometry
from bodyimage.sim.squeeze import FINGER_SQUEEZE, check_squeeze
from bodyimage.transforms import quaternion

#: Contact bits: the rim's geoms have contype = this bit and conaffinity 0, the hand's pads
#: contype 0 and conaffinity = this bit, so only pad ↔ rim pairs collide (everything else of the
#: robot and the car is contype 0 / conaffinity 0).
GRIP_CONTACT_BIT = 1 << 1
#: Radius of the tube the hand's channel is made for (the rim: 30 mm, see ``wheel.py``), m.
CHANNEL_RADIUS = 0.015
#: Friction of a rubber finger pad on a leather or polyurethane rim: sliding μ 0.9 (rubber on
#: leather or PU skin 0.8–1.0, dry); torsional 1.5 mm (a pad's contact strip ~2.5 mm wide each
#: side: torque ≈ (2/3) μ N b about the normal); rolling 0.2 mm (the rubber's hysteresis as the
#: tube would roll on it: an offset of ~10 % of the strip's half-width). MuJoCo's units: sliding
#: dimensionless, torsional and rolling in m (torque per newton of normal force).
PAD_FRICTION = (0.9, 0.0015, 0.0002)
#: condim 6: sliding, torsion about the normal and rolling, at every pad ↔ rim contact.
PAD_CONDIM = 6
#: Contact stiffness: time constant 4 ms (= 2 plant steps, the fastest MuJoCo keeps stable: its
#: "refsafe" limit), critically damped; impedance 0.99 → 0.999 over 1 mm of penetration. The
#: pads sink 0.01 mm under 50 N (rubber pads of a few mm would sink ~0.5 mm; either is stiffer
#: than the arm by orders of magnitude), and the impedance near 1 keeps MuJoCo's soft friction
#: from creeping (below).
GRIP_SOLREF = (0.004, 1.0)
GRIP_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
#: Friction "hardness": MuJoCo's soft friction lets a loaded contact creep slowly. Elliptic
#: cones (a round friction cone, as Coulomb's) with impratio 10 make the frictional impedance 10x
#: harder than the normal one: a hand carrying 70 % of its friction limit creeps < 0.2 mm/s, one
#: at rest ~0.05 mm/s (a real rubber pad does not creep). Much harder (impratio 50) and the soft
#: model inflates the normal forces of a sliding hand, which then holds more than μ ΣN.
IMPRATIO = 10.0

#: Seating of an overlapping placement. The simulated person's placement does not know that the
#: rim is solid and can leave the tube a few mm inside the palm or thumb pad, where a real hand
#: would have stopped on the rim's surface. If a pad overlaps the rim by more than
#: ``SEAT_OVERLAP`` when the hand takes hold, the palm and thumb pads' contact time constant
#: starts at ``SEAT_TIMECONST`` and ramps down to ``GRIP_SOLREF[0]`` over ``SEAT_TIME``: the
#: pads push the hand out over ~0.1 s at a few cm/s (the arm yields the few mm it would have for
#: a placement that respected the rim) instead of kicking it out within one 4 ms time constant.
#: The finger's pads stay firm (they start clear of the rim). A hand placed without overlap
#: takes hold with firm pads throughout.
SEAT_OVERLAP = 0.0005  # m
SEAT_TIMECONST = 0.05  # s
SEAT_TIME = 0.25  # s

THUMB_ANGLE_DEG = 70.0  # degrees round the tube from the palm's contact (see docstring)
PAD_RADIUS = 0.005  # m: a rubber pad's bulge
PAD_HALF_SPACING = 0.012  # m along the rim: two pads 24 mm apart on palm, thumb and finger
FINGER_HALF_THICKNESS = 0.006  # m: a 12 mm finger
HINGE_P = 0.019  # m: the hinge at the palm pad's mid-plane
FINGER_TIP_PAST = 0.015  # m the finger reaches past its contact point
FINGER_OVERCLOSE = np.radians(20.0)  # rad past that to the closed stop
#: Pre-grasp: how far short of a centred tube the fingers are when the hand is placed on the rim
#: (the person curls them around the rim, clear of it: the finger's face is then 18 mm from the
#: tube): the fingers close from there in ~25 ms.
FINGER_PREGRASP = np.radians(20.0)  # rad
FINGER_SPRING = 0.05  # N m/rad, return spring
FINGER_SPRING_REST = -np.radians(17.0)  # rad: the spring's rest, past the open stop
FINGER_ARMATURE = 2e-4  # kg m²
FINGER_DAMPING = 0.075  # N m s/rad
FINGER_MASS = 0.03  # kg

#: Where the thumb pad touches the tube: this angle (rad) from the palm's contact toward the
#: driver, about the rim. The finger pushes the tube along the bisector of palm and thumb.
THUMB_ANGLE = np.radians(THUMB_ANGLE_DEG)
_C, _S = np.cos(0.5 * THUMB_ANGLE), np.sin(0.5 * THUMB_ANGLE)
_U = np.array([-_C, -_S])  # (p, n): from the tube centre to the finger contact
_W = np.array([_S, -_C])  # (p, n): along the finger's face, from its tip toward the hinge
#: Lever of the finger: hinge to contact along the finger's face, m.
FINGER_LEVER = float((HINGE_P + CHANNEL_RADIUS * _C) / _S)
#: From open (the finger straight along −n, in the palm's plane) to closed on a centred tube, rad.
FINGER_OPEN = float(1.5 * np.pi - np.arctan2(-_W[1], -_W[0]))


def finger_torque(squeeze: float = FINGER_SQUEEZE) -> float:
    """Closing torque of the finger motor for a squeeze (N at the pad): the squeeze times the
    lever plus the return spring at the contact, N m.

    Raises:
        InvalidInputError: ``squeeze`` outside ``sim.squeeze.GRIP_SQUEEZE_RANGE``.
    """
    squeeze = check_squeeze(squeeze)
    return float(squeeze * FINGER_LEVER + FINGER_SPRING * (FINGER_OPEN - FINGER_SPRING_REST))


#: Closing torque of the finger motor at the default squeeze, N m (the actuator's range).
FINGER_TORQUE = finger_torque(FINGER_SQUEEZE)


@dataclass(frozen=True)
class HandNames:
    """Names of one hand's parts in the plant."""

    side: str

    @property
    def body(self) -> str:
        return f"{self.side}_hand"

    @property
    def site(self) -> str:
        return f"{self.side}_hand_grip"

    @property
    def finger(self) -> str:
        return f"{self.side}_finger"

    @property
    def joint(self) -> str:
        return f"{self.side}_fingers"

    @property
    def actuator(self) -> str:
        return f"{self.side}_fingers"

    @property
    def sensor(self) -> str:
        return f"{self.side}_hand_rim_contact"

    @property
    def pads(self) -> tuple[str, str, str]:
        return (f"{self.side}_palm_pad", f"{self.side}_thumb_pad", f"{self.side}_finger_pad")


def grip_frame(side: str, geometry: WheelGeometry | None = None) -> np.ndarray:
    """Hand ← grip frame rotation (columns t, p, n; see module docstring) at the nominal grip."""
    check_side(side)
    g = geometry or WheelGeometry()
    r_hand = g.grip_rotation(side, 0.0)  # torso ← hand
    _, r_wheel = g.pose(0.0)
    radial = g.grip_point(side, 0.0) - g.centre
    e_p = r_hand.T @ (radial / np.linalg.norm(radial))
    e_n = r_hand.T @ r_wheel[:, 2]
    e_t = np.cross(e_p, e_n)
    return np.column_stack([e_t, e_p, e_n])


def _rot_t(angle: float) -> np.ndarray:
    """Rotation about the grip frame's t axis (x), in grip coordinates."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _pn(p: float, n: float) -> np.ndarray:
    return np.array([0.0, p, n])


def finger_hinge() -> np.ndarray:
    """The finger's hinge in grip coordinates (t, p, n), m."""
    contact = CHANNEL_RADIUS * _U
    h = contact + FINGER_LEVER * _W
    return _pn(*h)


def opening_direction(side: str, geometry: WheelGeometry | None = None) -> np.ndarray:
    """Hand-frame unit vector along which a pull on the hand loads only the finger (it opens
    the finger once larger than the squeeze): the finger's contact normal, outward and toward
    the driver along the palm–thumb bisector, cos 35° p + sin 35° n."""
    f = grip_frame(side, geometry)
    return f @ _pn(*(-_U))


def add_hand(spec: mujoco.MjSpec, side: str, geometry: WheelGeometry | None = None) -> None:
    """Add the pads, the finger link, its joint, motor and the hand–rim contact sensor.

    Needs the body ``{side}_hand`` with the site ``{side}_hand_grip``; the sensor needs the
    wheel body (``steering_wheel``) and is added only when the spec has it. The motor is added
    after every existing actuator.
    """
    from bodyimage.robot.markers import WHEEL_BODY

    names = HandNames(side)
    hand = spec.body(names.body)
    site = spec.site(names.site)
    origin = np.array(site.pos, dtype=float)
    frame = grip_frame(side, geometry)
    pad = _pad_geom()
    _add_palm_and_thumb_pads(hand, names, origin, frame, pad)
    finger = _add_finger(hand, names, origin, frame)
    _add_finger_geoms(finger, names, pad)
    # The hand's mass stays what it was: the finger's comes off the palm.
    palm = spec.geom(f"{side}_palm")
    if palm is not None and not np.isnan(palm.mass):
        palm.mass = max(palm.mass - FINGER_MASS, 0.0)
    _add_finger_motor(spec, names)
    if spec.body(WHEEL_BODY) is not None:
        _add_contact_sensor(spec, names, WHEEL_BODY)


def _pad_geom() -> dict:
    """The attributes of every pad's geom: a rubber bulge (a sphere of ``PAD_RADIUS``) that
    touches only the rim and sets the contact's parameters; hidden, massless."""
    return {
        "type": mujoco.mjtGeom.mjGEOM_SPHERE,
        "size": [PAD_RADIUS, 0.0, 0.0],
        "contype": 0,
        "conaffinity": GRIP_CONTACT_BIT,
        "condim": PAD_CONDIM,
        "friction": list(PAD_FRICTION),
        "solref": list(GRIP_SOLREF),
        "solimp": list(GRIP_SOLIMP),
        "priority": 1,  # the pad's contact parameters, not the rim's, make the contact's
        "group": 3,
        "mass": 0.0,
        "rgba": [0.25, 0.22, 0.2, 1.0],
    }


def _add_palm_and_thumb_pads(
    hand: mujoco.MjsBody, names: HandNames, origin: np.ndarray, frame: np.ndarray, pad: dict
) -> None:
    """The palm's and the thumb's pairs of pads on the hand body: grip coordinates (t, p, n)
    to hand coordinates (m) through the grip site's position ``origin`` and ``frame``."""
    r = CHANNEL_RADIUS + PAD_RADIUS  # pad centres' distance from the tube's centre line
    for k, t in enumerate((-PAD_HALF_SPACING, PAD_HALF_SPACING)):
        hand.add_geom(
            name=f"{names.pads[0]}_{k}", pos=origin + frame @ np.array([t, r, 0.0]), **pad
        )
        thumb = np.array([t, r * np.cos(THUMB_ANGLE), r * np.sin(THUMB_ANGLE)])
        hand.add_geom(name=f"{names.pads[1]}_{k}", pos=origin + frame @ thumb, **pad)


def _add_finger(
    hand: mujoco.MjsBody, names: HandNames, origin: np.ndarray, frame: np.ndarray
) -> mujoco.MjsBody:
    """The finger's body and hinge: the body at the hinge (:func:`finger_hinge`, through the
    grip site's ``origin`` and ``frame`` into the hand), its frame the grip frame turned open
    by ``FINGER_OPEN`` about t; the joint's range and spring reference in degrees (the spec's
    unit)."""
    finger = hand.add_body(
        name=names.finger,
        pos=origin + frame @ finger_hinge(),
        quat=quaternion(frame @ _rot_t(FINGER_OPEN)),
    )
    finger.add_joint(
        name=names.joint,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[-1.0, 0.0, 0.0],  # + closes: rotation about −t
        range=[0.0, float(np.degrees(FINGER_OPEN + FINGER_OVERCLOSE))],  # degrees in the spec
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        stiffness=[FINGER_SPRING, 0.0, 0.0],
        springref=float(np.degrees(FINGER_SPRING_REST)),
        damping=[FINGER_DAMPING, 0.0, 0.0],
        armature=FINGER_ARMATURE,
        frictionloss=0.0,
        solref_limit=list(GRIP_SOLREF),  # a firm stop, like the pads
    )
    return finger


def _add_finger_geoms(finger: mujoco.MjsBody, names: HandNames, pad: dict) -> None:
    """The finger's pair of pads and its link, given in the closed pose (joint angle
    ``FINGER_OPEN``) relative to the hinge, m."""
    h = finger_hinge()
    r = CHANNEL_RADIUS + PAD_RADIUS  # pad centres' distance from the tube's centre line
    for k, t in enumerate((-PAD_HALF_SPACING, PAD_HALF_SPACING)):
        finger.add_geom(name=f"{names.pads[2]}_{k}", pos=np.array([t, *(r * _U)]) - h, **pad)
    # The link itself (mass and inertia, no contact): a 12 mm plate behind the pads' line, from
    # the tip (FINGER_TIP_PAST beyond the contact) to the hinge.
    lam_lo, lam_hi = -FINGER_TIP_PAST, FINGER_LEVER
    centre = (CHANNEL_RADIUS + FINGER_HALF_THICKNESS) * _U + 0.5 * (lam_lo + lam_hi) * _W
    finger.add_geom(
        name=f"{names.side}_finger_link",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[PAD_HALF_SPACING + PAD_RADIUS, FINGER_HALF_THICKNESS, 0.5 * (lam_hi - lam_lo)],
        pos=_pn(*centre) - h,
        quat=quaternion(np.column_stack([[1.0, 0.0, 0.0], _pn(*_U), _pn(*_W)])),
        contype=0,
        conaffinity=0,
        group=3,
        mass=FINGER_MASS,
        rgba=[0.6, 0.58, 0.55, 1.0],
    )


def _add_finger_motor(spec: mujoco.MjSpec, names: HandNames) -> None:
    """The finger's motor, after every existing actuator: torque on the finger joint, limited
    to ±``FINGER_TORQUE`` (N m)."""
    act = spec.add_actuator(
        name=names.actuator,
        target=names.joint,
        trntype=mujoco.mjtTrn.mjTRN_JOINT,
    )
    act.set_to_motor()
    act.gear[0] = 1.0
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.ctrlrange = [-FINGER_TORQUE, FINGER_TORQUE]


def _add_contact_sensor(spec: mujoco.MjSpec, names: HandNames, wheel_body: str) -> None:
    """The hand–rim contact sensor: the contacts between the hand's subtree and the wheel body,
    their net force and torque (world frame) in one slot."""
    spec.add_sensor(
        name=names.sensor,
        type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=mujoco.mjtObj.mjOBJ_XBODY,  # the hand's subtree: palm, thumb and finger
        objname=names.body,
        reftype=mujoco.mjtObj.mjOBJ_BODY,
        refname=wheel_body,
        intprm=[_CONTACT_DATA, 3, 1],  # found, force, torque, pos; netforce; one slot
    )


#: Contact sensor fields: found (1), force (3), torque (3), pos (3), world frame (netforce).
_CONTACT_DATA = sum(
    1 << int(f)
    for f in (
        mujoco.mjtConDataField.mjCONDATA_FOUND,
        mujoco.mjtConDataField.mjCONDATA_FORCE,
        mujoco.mjtConDataField.mjCONDATA_TORQUE,
        mujoco.mjtConDataField.mjCONDATA_POS,
    )
)


class HandDrive:
    """The two hands' finger motors and contact sensors in a compiled model.

    Args:
        model: a model built with :func:`add_hand` (either hand may be missing).
        squeeze: the operator's squeeze setting, N at the pad (:func:`finger_torque`); the
            model's finger actuators get its torque range.
    """

    def __init__(self, model: mujoco.MjModel, squeeze: float = FINGER_SQUEEZE):
        self.model = model
        self.squeeze = float(squeeze)
        self.torque = finger_torque(squeeze)
        self.actuator: dict[str, int] = {}
        self.joint_qpos: dict[str, int] = {}
        self.joint_dof: dict[str, int] = {}
        self.sensor_adr: dict[str, int] = {}
        self.pad_geoms: dict[str, np.ndarray] = {}
        self.seat_geoms: dict[str, np.ndarray] = {}
        for side in SIDES:
            n = HandNames(side)
            a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n.actuator)
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n.joint)
            if a < 0 or j < 0:
                continue
            self.actuator[side] = a
            model.actuator_ctrlrange[a] = (-self.torque, self.torque)
            self.joint_qpos[side] = int(model.jnt_qposadr[j])
            self.joint_dof[side] = int(model.jnt_dofadr[j])
            self.pad_geoms[side] = np.array(
                [
                    mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{pad}_{k}")
                    for pad in n.pads
                    for k in range(2)
                ]
            )
            self.seat_geoms[side] = self.pad_geoms[side][:4]  # palm and thumb
            s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, n.sensor)
            if s >= 0:
                self.sensor_adr[side] = int(model.sensor_adr[s])

    def close(self, data: mujoco.MjData, side: str) -> None:
        """Squeeze: the motor at its closing torque (:func:`finger_torque` of the setting)."""
        data.ctrl[self.actuator[side]] = self.torque

    def pregrasp(self, data: mujoco.MjData, side: str) -> None:
        """Put the fingers around the rim, ``FINGER_PREGRASP`` short of closed, the motor
        balancing the return spring there (a person placing the hand curls the fingers)."""
        q = FINGER_OPEN - FINGER_PREGRASP
        data.qpos[self.joint_qpos[side]] = q
        data.qvel[self.joint_dof[side]] = 0.0
        data.ctrl[self.actuator[side]] = FINGER_SPRING * (q - FINGER_SPRING_REST)

    def open(self, data: mujoco.MjData, side: str) -> None:
        """Open: the motor drives the finger to its open stop."""
        data.ctrl[self.actuator[side]] = -self.torque

    def seat_overlap(self, data: mujoco.MjData, side: str) -> float:
        """Deepest penetration (m) of ``side``'s palm or thumb pads into the rim, from the
        contacts of the last collision pass (0 when they do not touch)."""
        if data.ncon == 0:
            return 0.0
        seat = self.seat_geoms[side]
        geoms = data.contact.geom[: data.ncon]
        mine = np.isin(geoms[:, 0], seat) | np.isin(geoms[:, 1], seat)
        if not mine.any():
            return 0.0
        return float(max(0.0, -data.contact.dist[: data.ncon][mine].min()))

    def set_seat_timeconst(self, side: str, timeconst: float) -> None:
        """Contact time constant (s) of ``side``'s palm and thumb pads (``SEAT_TIMECONST``)."""
        self.model.geom_solref[self.seat_geoms[side], 0] = timeconst

    def contact(
        self, data: mujoco.MjData, side: str
    ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """Hand–rim contact: (number of contacts, net force of the hand on the rim (N, world),
        its torque (N m, world) about the point returned last (m, world))."""
        adr = self.sensor_adr[side]
        s = data.sensordata
        return int(s[adr]), s[adr + 1 : adr + 4], s[adr + 4 : adr + 7], s[adr + 7 : adr + 10]
