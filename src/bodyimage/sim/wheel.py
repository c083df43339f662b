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

Grip: while a hand grips, a MuJoCo weld equality holds its ``{side}_hand_grip`` site to a site
on the rim where the hand took hold. A hand holds a rim by friction under the fingers' squeeze:
Kengoro-class hands squeeze with a few tens of newtons, so with a friction coefficient near 1
the hand holds ~40 N of pull or push and ~3 N m of torque before it slips or is levered open.
When the weld's force or torque (low-passed over 20 ms: a slip needs the overload for a moment,
not for one 2 ms step) exceeds either limit, the hand comes off for good; time and side are
recorded.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import sqrt

import mujoco
import numpy as np

from bodyimage.robot.model import SIDES
from bodyimage.robot.wheel import WheelGeometry
from bodyimage.vision.markers import STAND_BODY, WHEEL_BODY, add_marker, object_marker

WHEEL_MODES: tuple[str, ...] = ("mounted", "removed", "none")
WHEEL_JOINT = "steering"
RIM_TUBE_RADIUS = 0.015  # 30 mm rim tube (passenger-car rims are 25–35 mm thick)
RIM_SEGMENTS = 32


@dataclass(frozen=True)
class SteeringResistance:
    """Resistance of a parked car's steering, at the wheel (see module docstring)."""

    friction: float = 1.0  # N m
    damping: float = 0.3  # N m s/rad
    centring: float = 6.0  # N m/rad
    armature: float = 0.02  # kg m², reflected column and rack inertia
    rim_mass: float = 1.2  # kg
    hub_mass: float = 0.4  # kg


@dataclass(frozen=True)
class GripLimits:
    """What a hand can hold on the rim before it comes off (see module docstring)."""

    force: float = 40.0  # N
    torque: float = 3.0  # N m
    filter_time: float = 0.02  # s


def _quat(rot: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).ravel())
    return q


def add_wheel(
    spec: mujoco.MjSpec,
    mode: str,
    torso_pos: np.ndarray,
    torso_rot: np.ndarray,
    geometry: WheelGeometry | None = None,
    resistance: SteeringResistance | None = None,
) -> None:
    """Add the wheel (or the marker stand) to ``spec``'s world, fixed in the car.

    Args:
        spec: the plant being built.
        mode: ``mounted``, ``removed`` or ``none``.
        torso_pos: world position of the torso (body frame) at its nominal pose, m.
        torso_rot: world ← torso rotation at the nominal pose.
        geometry: wheel geometry in the body frame.
        resistance: steering resistance.
    """
    if mode not in WHEEL_MODES:
        from bodyimage.exceptions import UnknownNameError

        raise UnknownNameError("wheel mode", mode, WHEEL_MODES)
    if mode == "none":
        return
    g = geometry or WheelGeometry()
    r = resistance or SteeringResistance()
    centre, rot = g.pose(0.0)
    pos_w = torso_pos + torso_rot @ centre
    rot_w = torso_rot @ rot
    if mode == "removed":
        stand = spec.worldbody.add_body(name=STAND_BODY, pos=pos_w, quat=_quat(rot_w))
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
        add_marker(spec, object_marker("removed"), stand)
        return
    body = spec.worldbody.add_body(name=WHEEL_BODY, pos=pos_w, quat=_quat(rot_w))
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
    rim_rgba = [0.08, 0.08, 0.09, 1.0]
    seg_mass = r.rim_mass / RIM_SEGMENTS
    angles = np.linspace(0.0, 2.0 * np.pi, RIM_SEGMENTS + 1)
    for k in range(RIM_SEGMENTS):
        a0, a1 = angles[k], angles[k + 1]
        p0 = g.radius * np.array([np.cos(a0), np.sin(a0), 0.0])
        p1 = g.radius * np.array([np.cos(a1), np.sin(a1), 0.0])
        body.add_geom(
            name=f"rim_{k}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[RIM_TUBE_RADIUS, 0.0, 0.0],
            fromto=[*p0, *p1],
            rgba=rim_rgba,
            mass=seg_mass,
            contype=0,
            conaffinity=0,
        )
    body.add_geom(
        name="hub",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.055, 0.02],
        pos=[0.0, 0.0, 0.0],
        rgba=[0.12, 0.12, 0.13, 1.0],
        mass=r.hub_mass,
        contype=0,
        conaffinity=0,
    )
    for k, phi in enumerate(np.radians([90.0, 270.0, 180.0])):  # spokes to 9, 3 and 6 o'clock
        tip = (g.radius - RIM_TUBE_RADIUS) * np.array([np.cos(phi), np.sin(phi), 0.0])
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
    add_marker(spec, object_marker("mounted"), body)
    # Rim grip sites (moved to where each hand takes hold) and the grip welds, off until gripping.
    for side in SIDES:
        local = np.linalg.solve(rot, g.grip_point(side, 0.0) - centre)
        body.add_site(
            name=f"{side}_rim_grip",
            pos=local,
            quat=_quat(rot.T @ g.grip_rotation(side, 0.0)),
            size=[0.006, 0.0, 0.0],
            group=4,
        )
        eq = spec.add_equality(
            name=f"{side}_grip",
            type=mujoco.mjtEq.mjEQ_WELD,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            name1=f"{side}_hand_grip",
            name2=f"{side}_rim_grip",
        )
        eq.active = False
        eq.data[10] = 1.0  # torquescale


@dataclass
class GripState:
    """Grip of one hand: whether it holds, when it came off, the filtered load."""

    gripping: bool = False
    lost_at_s: float | None = None
    force: float = 0.0  # N, low-passed weld force
    torque: float = 0.0  # N m, low-passed weld torque
    peak_force: float = 0.0
    peak_torque: float = 0.0


@dataclass
class Grips:
    """Grip and slip of both hands on a mounted wheel.

    Args:
        model: the compiled plant.
        limits: what a hand holds.
    """

    model: mujoco.MjModel
    limits: GripLimits = field(default_factory=GripLimits)
    check_steps: int = 1

    def __post_init__(self) -> None:
        m = self.model
        self.state = {side: GripState() for side in SIDES}
        self._eq = {
            side: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"{side}_grip")
            for side in SIDES
        }
        self._hand_site = {
            side: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{side}_hand_grip")
            for side in SIDES
        }
        self._rim_site = {
            side: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{side}_rim_grip")
            for side in SIDES
        }
        self._wheel = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, WHEEL_BODY)
        self.available = self._wheel >= 0 and all(i >= 0 for i in self._eq.values())
        self._beta = 1.0 - np.exp(-self.check_steps * m.opt.timestep / self.limits.filter_time)
        self._active: list[tuple[str, int]] = []  # (side, first efc row)

    def reset(self, data: mujoco.MjData) -> None:
        """Both hands off, no history."""
        for side in SIDES:
            if self.available:
                data.eq_active[self._eq[side]] = 0
            self.state[side] = GripState()
        self._refresh()

    def take_hold(self, data: mujoco.MjData, side: str) -> None:
        """Grip the rim where ``side``'s hand is now: move the rim site there and weld."""
        if not self.available:
            return
        m = self.model
        hs, rs, b = self._hand_site[side], self._rim_site[side], self._wheel
        r_wb = data.xmat[b].reshape(3, 3)
        m.site_pos[rs] = r_wb.T @ (data.site_xpos[hs] - data.xpos[b])
        m.site_quat[rs] = _quat(r_wb.T @ data.site_xmat[hs].reshape(3, 3))
        data.eq_active[self._eq[side]] = 1
        st = self.state[side]
        st.gripping, st.lost_at_s, st.force, st.torque = True, None, 0.0, 0.0
        self._refresh()

    def _refresh(self) -> None:
        self._active = []
        row = 0
        for side in SIDES:  # weld rows come first in efc, in equality order, 6 per weld
            if self.state[side].gripping:
                self._active.append((side, row))
                row += 6

    def check(self, data: mujoco.MjData) -> None:
        """After a physics step: filter each weld's load and release a hand that is overloaded."""
        active = self._active
        if not active:
            return
        f = data.efc_force
        beta, lim = self._beta, self.limits
        lost = False
        for side, row in active:
            st = self.state[side]
            f0, f1, f2, f3, f4, f5 = f[row : row + 6].tolist()
            force = sqrt(f0 * f0 + f1 * f1 + f2 * f2)
            # The rotational rows' Jacobian is half the angular one (MuJoCo's weld uses the
            # half-angle quaternion error; torquescale 1), so their force is twice the torque.
            torque = 0.5 * sqrt(f3 * f3 + f4 * f4 + f5 * f5)
            st.force += beta * (force - st.force)
            st.torque += beta * (torque - st.torque)
            if st.force > st.peak_force:
                st.peak_force = st.force
            if st.torque > st.peak_torque:
                st.peak_torque = st.torque
            if st.force > lim.force or st.torque > lim.torque:
                data.eq_active[self._eq[side]] = 0
                st.gripping = False
                st.lost_at_s = float(data.time)
                lost = True
        if lost:
            self._refresh()
