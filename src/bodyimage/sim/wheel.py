"""Steering wheel of the actual robot's task: hinge, rim, hub marker, grip and slip.

The wheel is fixed in the car (the world), at the pose that :class:`WheelGeometry` gives in the
body frame with the chest at its nominal pose (the robot is set up upright on the seat; see
``deform.py``). Mode ``removed`` puts the object marker on a stand at the wheel's centre of
rotation instead (paper §IV-B, learning); ``none`` has neither.

Steering resistance, a stationary car with the engine running (electric power steering on, the
car parked on its tyres):
- Coulomb friction 1.0 N m at the rim (column bearings, rack and the assist motor's cogging;
  EPS cars need ~1–3 N m to start turning when parked).
- Viscous damping 0.3 N m s/rad (rack and assist-motor damping).
- Centring stiffness 6 N m/rad, ~1 N m at 10° (the caster and kingpin geometry lifts the car as
  the wheels turn, which returns the wheel even at standstill).
- Rotational inertia ~0.04 kg m² of the wheel (1.2 kg ring of 0.185 m) plus 0.02 kg m² reflected
  from the column and rack (armature).

Rim: 32 straight capsules of the 30 mm tube, their ends on a circle of radius r / cos(π/32) so
that each segment's middle lies on the rim's centre circle (radius r); the segments are turned by
half a segment so that the grip points at 9 and 3 o'clock are segment middles (a hand holds one
straight 36 mm segment, not a kink). The rim is the only part of the car that collides, and only
with the hands' pads (``hand.GRIP_CONTACT_BIT``); hub, spokes and marker do not collide.

Grip, made of contact (``hand.py``): a hand holds the rim because its finger squeezes the tube
(25 N) into the corner of palm and thumb, with friction μ = 0.9 and condim 6 at every pad.
Nothing else holds a hand: it slides along the rim under μ ΣN = 45–50 N (ΣN, the normal forces
on the tube: 50 N pinched on two pads, 55.5 N seated on three), rolls about the tube under
0.7 N m, and comes off when a pull along the finger's normal exceeds the 25 N squeeze, or when
the fingers open. :class:`Grips` closes and opens the hands and monitors them:

- ``force`` / ``torque``: the net contact force of the hand on the rim and its torque about the
  hand's grip site (MuJoCo contact sensor, low-passed over 20 ms as a load cell's filter would),
  N and N m. The squeeze itself cancels out: this is the load the hand transmits.
- Placing and closing: :meth:`Grips.reset` (the plant's placement) puts the fingers in
  pre-grasp, curled around the rim and clear of it; :meth:`Grips.take_hold` closes them where
  the hand is (no move of the hand, no weld); :meth:`Grips.release` opens them.
- A grip is lost, for good, when (a) the hand's grip site is farther than ``LOST_DISTANCE``
  (20 mm) from the rim's centre circle (the tube's centre line is then more than a tube radius
  out of the hand's channel, past the pads' contact points 15 mm from the site), or (b) the hand
  has not touched the rim for ``LOST_NO_CONTACT`` (0.25 s, from take-hold on: longer than the
  fingers take to close even from fully open). A slide along the rim is not a loss: the hand
  still holds the rim, and ``GripState.slip`` says how far it slid from where it took hold.
- A hand that lost the rim keeps its closing command: the finger motor is a constant-torque drive
  with no notion of the rim, so the fingers close to their stop (a fist). Nothing re-grips:
  ``gripping`` stays False even if the fist happens to hook the rim again.

The contact model's global options (elliptic cones, impratio; :func:`set_contact_options`) are
set with the mounted wheel: they act on contacts only, and the grip's are the plant's only ones.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from math import sqrt

import mujoco
import numpy as np

from bodyimage.robot.markers import STAND_BODY, WHEEL_BODY, object_marker
from bodyimage.robot.model import SIDES
from bodyimage.robot.wheel import WheelGeometry
from bodyimage.sim import hand as hand_model
from bodyimage.sim.markers import add_marker
from bodyimage.transforms import quaternion

WHEEL_MODES: tuple[str, ...] = ("mounted", "removed", "none")
WHEEL_JOINT = "steering"
RIM_TUBE_RADIUS = hand_model.CHANNEL_RADIUS  # 30 mm rim tube (passenger cars: 25–35 mm)
RIM_SEGMENTS = 32
#: Grip lost (see module docstring): grip site this far from the rim's centre circle, m ...
LOST_DISTANCE = 0.02
#: ... or no hand–rim contact for this long, s.
LOST_NO_CONTACT = 0.25
#: Low-pass time constant of the grip's force and torque, s.
GRIP_FILTER_TIME = 0.02
#: Geom group of what is not there (the wheel once removed, the stand before): the renderer's
#: default options show groups 0-2 only.
HIDDEN_GROUP = 5
#: Name of the object marker on the stand (the hub's is ``object``).
STAND_MARKER = "stand_object"


def remove_wheel(model: mujoco.MjModel, mode: str) -> None:
    """Take the wheel away (``removed``: put the marker stand up; ``none``: nothing in its
    place): the wheel's geoms stop colliding and are hidden, the stand's are shown. Model fields
    only; the wheel's body stays, disconnected from the robot."""
    wheel = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, WHEEL_BODY)
    stand = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, STAND_BODY)
    on_wheel = model.geom_bodyid == wheel
    model.geom_contype[on_wheel] = 0
    model.geom_conaffinity[on_wheel] = 0
    model.geom_group[on_wheel] = HIDDEN_GROUP
    if mode == "removed" and stand >= 0:
        for g in np.flatnonzero(model.geom_bodyid == stand):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
            model.geom_group[g] = 1 if name == f"{STAND_MARKER}_marker" else 0


@dataclass(frozen=True)
class SteeringResistance:
    """Resistance of a parked car's steering, at the wheel (see module docstring)."""

    friction: float = 1.0  # N m
    damping: float = 0.3  # N m s/rad
    centring: float = 6.0  # N m/rad
    armature: float = 0.02  # kg m², reflected column and rack inertia
    rim_mass: float = 1.2  # kg
    hub_mass: float = 0.4  # kg


def add_rim(body: mujoco.MjsBody, radius: float, mass: float) -> None:
    """The rim's contact capsules on ``body`` (its frame the wheel frame; see module docstring).

    Args:
        body: the wheel body.
        radius: radius of the rim's centre circle, m.
        mass: the rim's mass, kg.
    """
    step = 2.0 * np.pi / RIM_SEGMENTS
    angles = (np.arange(RIM_SEGMENTS + 1) + 0.5) * step
    ends = (
        radius
        / np.cos(0.5 * step)
        * np.column_stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)])
    )
    for k in range(RIM_SEGMENTS):
        body.add_geom(
            name=f"rim_{k}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[RIM_TUBE_RADIUS, 0.0, 0.0],
            fromto=[*ends[k], *ends[k + 1]],
            rgba=[0.08, 0.08, 0.09, 1.0],
            mass=mass / RIM_SEGMENTS,
            contype=hand_model.GRIP_CONTACT_BIT,
            conaffinity=0,
            condim=hand_model.PAD_CONDIM,
            friction=list(hand_model.PAD_FRICTION),
            solref=list(hand_model.GRIP_SOLREF),
            solimp=list(hand_model.GRIP_SOLIMP),
        )


def set_contact_options(spec: mujoco.MjSpec) -> None:
    """The contact model's global options: elliptic friction cones, ``hand.IMPRATIO``. They act
    on contacts only, and the grip's are the plant's only contacts."""
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = hand_model.IMPRATIO


def add_wheel(
    spec: mujoco.MjSpec,
    mode: str,
    torso_pos: np.ndarray,
    torso_rot: np.ndarray,
    geometry: WheelGeometry | None = None,
    resistance: SteeringResistance | None = None,
    hands: bool = True,
) -> None:
    """Add the wheel (or the marker stand) to ``spec``'s world, fixed in the car, and the hands.

    Args:
        spec: the plant being built.
        mode: ``mounted``, ``removed`` or ``none``.
        torso_pos: world position of the torso (body frame) at its nominal pose, m.
        torso_rot: world ← torso rotation at the nominal pose.
        geometry: wheel geometry in the body frame.
        resistance: steering resistance.
        hands: add the hands' pads, fingers and finger motors (``hand.add_hand``) to the
            ``{side}_hand`` bodies that ``spec`` has, in every mode (the robot has its hands
            whether or not a wheel is there; their motors come after every existing actuator).
    """
    if mode not in WHEEL_MODES:
        from bodyimage.exceptions import UnknownNameError

        raise UnknownNameError("wheel mode", mode, WHEEL_MODES)
    g = geometry or WheelGeometry()
    r = resistance or SteeringResistance()
    _add_wheel_body(spec, mode, torso_pos, torso_rot, g, r)
    if hands:
        for side in SIDES:
            if spec.body(f"{side}_hand") is not None:
                hand_model.add_hand(spec, side, g)


def _add_wheel_body(
    spec: mujoco.MjSpec,
    mode: str,
    torso_pos: np.ndarray,
    torso_rot: np.ndarray,
    g: WheelGeometry,
    r: SteeringResistance,
) -> None:
    """The wheel on its column (and, ``removed``, the marker stand at its centre), placed in
    the world from the torso's nominal pose ``torso_pos`` (m), ``torso_rot`` (world ← torso)."""
    centre, rot = g.pose(0.0)
    pos_w = torso_pos + torso_rot @ centre
    rot_w = torso_rot @ rot
    if mode == "removed":
        _add_marker_stand(spec, pos_w, rot_w)
    # Every plant has the wheel for the initial posture; ``removed`` and ``none`` take it away
    # after (``Plant``, ``remove_wheel``).
    set_contact_options(spec)
    body = spec.worldbody.add_body(name=WHEEL_BODY, pos=pos_w, quat=quaternion(rot_w))
    body.add_joint(
        name=WHEEL_JOINT,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[0.0, 0.0, 1.0],
        frictionloss=r.friction,
        solimp_friction=[0.99, 0.99, 0.001, 0.5, 2.0],  # near-dry friction (see deform.py)
        damping=[r.damping, 0.0, 0.0],
        stiffness=[r.centring, 0.0, 0.0],
        armature=r.armature,
        range=[-540.0, 540.0],  # degrees: the scene compiles angles in degrees
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
    )
    add_rim(body, g.radius, r.rim_mass)
    _add_hub_and_spokes(body, g.radius, r.hub_mass)
    add_marker(spec, object_marker("mounted"), body)
    # Rim grip sites: moved to where each hand takes hold (``GripState.slip`` is measured from
    # them); at the nominal grip points until then.
    for side in SIDES:
        local = np.linalg.solve(rot, g.grip_point(side, 0.0) - centre)
        body.add_site(
            name=f"{side}_rim_grip",
            pos=local,
            quat=quaternion(rot.T @ g.grip_rotation(side, 0.0)),
            size=[0.006, 0.0, 0.0],
            group=4,
        )


def _add_marker_stand(spec: mujoco.MjSpec, pos_w: np.ndarray, rot_w: np.ndarray) -> None:
    """The object marker's stand at the wheel's pose (world position ``pos_w``, m, rotation
    ``rot_w``), put up after the initial posture, when the wheel is removed: hidden until then."""
    stand = spec.worldbody.add_body(name=STAND_BODY, pos=pos_w, quat=quaternion(rot_w))
    # A post from the marker plate down to the car floor, behind the plate (wheel −z).
    down = rot_w.T @ np.array([0.0, 0.0, -1.0])
    stand.add_geom(
        name="marker_stand_plate",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.06, 0.01],
        pos=[0.0, 0.0, 0.01],
        rgba=[0.3, 0.3, 0.32, 1.0],
        contype=0,
        conaffinity=0,
    )
    stand.add_geom(
        name="marker_stand_post",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[0.012, 0.0, 0.0],
        fromto=[0.0, 0.0, -0.02, *(0.6 * down + np.array([0.0, 0.0, -0.02]))],
        rgba=[0.3, 0.3, 0.32, 1.0],
        contype=0,
        conaffinity=0,
    )
    add_marker(spec, replace(object_marker("removed"), name=STAND_MARKER), stand)
    for geom in stand.geoms:
        geom.group = HIDDEN_GROUP


def _add_hub_and_spokes(body: mujoco.MjsBody, radius: float, hub_mass: float) -> None:
    """The hub (``hub_mass``, kg) and three spokes (9, 3 and 6 o'clock) from it to the rim of
    centre-line ``radius`` (m), in the wheel body's frame; no contact."""
    rim_rgba = [0.08, 0.08, 0.09, 1.0]
    body.add_geom(
        name="hub",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.055, 0.02],
        pos=[0.0, 0.0, 0.0],
        rgba=[0.12, 0.12, 0.13, 1.0],
        mass=hub_mass,
        contype=0,
        conaffinity=0,
    )
    for k, phi in enumerate(np.radians([90.0, 270.0, 180.0])):  # spokes to 9, 3 and 6 o'clock
        tip = (radius - RIM_TUBE_RADIUS) * np.array([np.cos(phi), np.sin(phi), 0.0])
        body.add_geom(
            name=f"spoke_{k}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[0.01, 0.0, 0.0],
            fromto=[0.0, 0.0, 0.0, *tip],
            rgba=rim_rgba,
            mass=0.05,
            contype=0,
            conaffinity=0,
        )


def rim_radius(model: mujoco.MjModel) -> float:
    """Radius of the rim's centre circle (m), from the compiled rim (segment middles)."""
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "rim_0")
    return float(np.linalg.norm(model.geom_pos[g]))


def rim_distance(model: mujoco.MjModel, data: mujoco.MjData, point: np.ndarray) -> float:
    """Distance (m) from the world ``point`` to the rim's centre circle."""
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, WHEEL_BODY)
    return _circle_distance(data, b, rim_radius(model), point)


def _circle_distance(data: mujoco.MjData, body: int, radius: float, point: np.ndarray) -> float:
    x, y, z = data.xmat[body].reshape(3, 3).T @ (np.asarray(point) - data.xpos[body])
    return sqrt((sqrt(x * x + y * y) - radius) ** 2 + z * z)


@dataclass
class GripState:
    """Grip of one hand: whether it holds, when it came off, the filtered load.

    Attributes:
        gripping: the hand holds the rim (from take-hold until lost or released).
        lost_at_s: simulation time the grip was lost (None: not lost).
        force: low-passed magnitude of the hand's net contact force on the rim, N.
        torque: low-passed magnitude of its torque about the hand's grip site, N m.
        peak_force: largest ``force`` since take-hold, N.
        peak_torque: largest ``torque`` since take-hold, N m.
        opening_pull: low-passed component of that force along the hand's opening direction
            (``hand.opening_direction``), N: the pull that opens the finger once it exceeds the
            squeeze (``hand.FINGER_SQUEEZE``); negative when the arm pushes the rim into the palm.
        peak_opening_pull: largest ``opening_pull`` since take-hold, N.
        contacts: hand–rim contacts at the last check.
        distance: grip site to the rim's centre circle at the last check, m.
        slip: how far the grip site has moved along the rim from where the hand took hold, m.
    """

    gripping: bool = False
    lost_at_s: float | None = None
    force: float = 0.0
    torque: float = 0.0
    peak_force: float = 0.0
    peak_torque: float = 0.0
    opening_pull: float = 0.0
    peak_opening_pull: float = 0.0
    contacts: int = 0
    distance: float = 0.0
    slip: float = 0.0


class Grips:
    """Closing, opening and monitoring of both hands on a mounted wheel (see module docstring).

    Args:
        model: the compiled plant.
        check_steps: physics steps between calls of :meth:`check` (sets the filter's step).
        squeeze: the hands' squeeze setting, N (``hand.finger_torque``).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        check_steps: int = 1,
        squeeze: float = hand_model.FINGER_SQUEEZE,
    ):
        m = self.model = model
        self.check_steps = int(check_steps)
        self.state = {side: GripState() for side in SIDES}
        self.hands = hand_model.HandDrive(m, squeeze)
        self._wheel = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, WHEEL_BODY)
        self._hand_site = {
            side: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{side}_hand_grip")
            for side in SIDES
        }
        self._rim_site = {
            side: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{side}_rim_grip")
            for side in SIDES
        }
        #: The sides with a hand, its contact sensor and a rim grip site (both, in a plant).
        self.sides = tuple(
            side
            for side in SIDES
            if self._wheel >= 0 and side in self.hands.sensor_adr and self._rim_site[side] >= 0
        )
        self.available = bool(self.sides)
        self._radius = rim_radius(m) if self._wheel >= 0 else 0.0
        self._beta = float(1.0 - np.exp(-self.check_steps * m.opt.timestep / GRIP_FILTER_TIME))
        self._last_contact = dict.fromkeys(SIDES, 0.0)
        self._seating: dict[str, float] = {}  # side: time the fingers started to close
        # The rim's tangent in the hand frame at the grip (the rim grip site has the hand's
        # orientation at take-hold).
        self._t_hand = {side: tuple(hand_model.grip_frame(side)[:, 0].tolist()) for side in SIDES}
        # The opening direction in the hand frame, and the hand bodies.
        self._o_hand = {side: tuple(hand_model.opening_direction(side).tolist()) for side in SIDES}
        self._hand_body = {
            side: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{side}_hand") for side in SIDES
        }

    def seating(self, side: str) -> bool:
        """Whether the hand of ``side`` is still being seated softly (its fingers closing on a
        rim that started inside a pad)."""
        return side in self._seating

    def reset(self, data: mujoco.MjData) -> None:
        """No history; both hands in pre-grasp, their fingers curled around the rim and clear of
        it (``hand.FINGER_PREGRASP``): how a person places the hands on the rim. Kinematics only
        (``mj_kinematics``) are refreshed for the moved fingers."""
        for side in SIDES:
            if side in self.hands.actuator:
                self.hands.pregrasp(data, side)
                self.hands.set_seat_timeconst(side, hand_model.GRIP_SOLREF[0])
            self.state[side] = GripState()
        self._seating.clear()
        mujoco.mj_kinematics(self.model, data)

    def take_hold(self, data: mujoco.MjData, side: str) -> None:
        """Close ``side``'s fingers on the rim where the hand is now.

        The hand is not moved: the finger closes (~25 ms from the pre-grasp of :meth:`reset`,
        0.14 s from fully open) and squeezes the tube toward the palm–thumb corner, wherever
        it is within ~5 mm of the grip site; the rim grip site is put at the hand's grip site, to
        measure slip from there. The grip counts as held at once; it is lost if the hand does not
        touch the rim within ``LOST_NO_CONTACT``. A hand placed with the tube inside its palm or
        thumb pad (more than ``hand.SEAT_OVERLAP``, by ``data.contact``) is seated softly
        (``hand.SEAT_TIMECONST``).
        """
        if side not in self.sides:
            return
        m, b = self.model, self._wheel
        hs, rs = self._hand_site[side], self._rim_site[side]
        r_wb = data.xmat[b].reshape(3, 3)
        m.site_pos[rs] = r_wb.T @ (data.site_xpos[hs] - data.xpos[b])
        m.site_quat[rs] = quaternion(r_wb.T @ data.site_xmat[hs].reshape(3, 3))
        self.hands.close(data, side)
        if self.hands.seat_overlap(data, side) > hand_model.SEAT_OVERLAP:
            self.hands.set_seat_timeconst(side, hand_model.SEAT_TIMECONST)
            self._seating[side] = float(data.time)
        self.state[side] = GripState(gripping=True)
        self._last_contact[side] = float(data.time)

    def _seat(self, now: float) -> None:
        """Ramp the seating hands' pads from soft to the grip's stiffness (``hand.SEAT_TIME``)."""
        tc_seat, tc_grip = hand_model.SEAT_TIMECONST, hand_model.GRIP_SOLREF[0]
        for side, t0 in list(self._seating.items()):
            x = (now - t0) / hand_model.SEAT_TIME
            if x >= 1.0:
                self.hands.set_seat_timeconst(side, tc_grip)
                del self._seating[side]
            else:
                self.hands.set_seat_timeconst(side, tc_seat + x * (tc_grip - tc_seat))

    def release(self, data: mujoco.MjData, side: str) -> None:
        """Open ``side``'s fingers: the hand lets go (not a loss; ``lost_at_s`` stays None)."""
        if side in self.hands.actuator:
            self.hands.open(data, side)
        self.state[side].gripping = False

    def check(self, data: mujoco.MjData) -> None:
        """After physics steps: filter each gripping hand's load; mark a hand that lost the rim.

        Plain floats, not NumPy: the plant calls this every 8 ms and small arrays cost more than
        the arithmetic."""
        if not self.available:
            return
        now = float(data.time)
        if self._seating:
            self._seat(now)
        beta = self._beta
        sensordata = data.sensordata
        wx, wy, wz = data.xpos[self._wheel].tolist()
        w = data.xmat[self._wheel].tolist()
        radius = self._radius
        for side in self.sides:
            st = self.state[side]
            if not st.gripping:
                continue
            adr = self.hands.sensor_adr[side]
            found, fx, fy, fz, tx, ty, tz, px, py, pz = sensordata[adr : adr + 10].tolist()
            sx, sy, sz = data.site_xpos[self._hand_site[side]].tolist()
            # Torque about the grip site: the sensor's torque is about the force's centroid.
            dx, dy, dz = px - sx, py - sy, pz - sz
            tx += dy * fz - dz * fy
            ty += dz * fx - dx * fz
            tz += dx * fy - dy * fx
            force = sqrt(fx * fx + fy * fy + fz * fz)
            torque = sqrt(tx * tx + ty * ty + tz * tz) if found > 0 else 0.0
            st.force += beta * (force - st.force)
            st.torque += beta * (torque - st.torque)
            if st.force > st.peak_force:
                st.peak_force = st.force
            if st.torque > st.peak_torque:
                st.peak_torque = st.torque
            # The net force (the hand's on the rim, world frame) along the opening direction.
            h = data.xmat[self._hand_body[side]].tolist()
            ox, oy, oz = self._o_hand[side]
            pull = (
                fx * (h[0] * ox + h[1] * oy + h[2] * oz)
                + fy * (h[3] * ox + h[4] * oy + h[5] * oz)
                + fz * (h[6] * ox + h[7] * oy + h[8] * oz)
            )
            st.opening_pull += beta * (pull - st.opening_pull)
            if st.opening_pull > st.peak_opening_pull:
                st.peak_opening_pull = st.opening_pull
            st.contacts = int(found)
            if found > 0:
                self._last_contact[side] = now
            # Distance to the rim's centre circle, in the wheel frame (xmat is row-major).
            ex, ey, ez = sx - wx, sy - wy, sz - wz
            lx = w[0] * ex + w[3] * ey + w[6] * ez
            ly = w[1] * ex + w[4] * ey + w[7] * ez
            lz = w[2] * ex + w[5] * ey + w[8] * ez
            st.distance = sqrt((sqrt(lx * lx + ly * ly) - radius) ** 2 + lz * lz)
            # Slip: along the rim's tangent where the hand took hold.
            rs = self._rim_site[side]
            r = data.site_xmat[rs].tolist()
            ax, ay, az = self._t_hand[side]
            qx, qy, qz = data.site_xpos[rs].tolist()
            st.slip = abs(
                (r[0] * ax + r[1] * ay + r[2] * az) * (sx - qx)
                + (r[3] * ax + r[4] * ay + r[5] * az) * (sy - qy)
                + (r[6] * ax + r[7] * ay + r[8] * az) * (sz - qz)
            )
            if st.distance > LOST_DISTANCE or now - self._last_contact[side] > LOST_NO_CONTACT:
                st.gripping = False
                st.lost_at_s = now
