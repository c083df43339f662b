"""Steering wheel and grip: hinge resistance, and a grip made of contact (palm, thumb, finger).

The grip's mechanism is tested on a small scene of its own: the plant's rim (``wheel.add_rim``)
fixed in the world and one left hand with the plant's pads, finger and motor
(``hand.add_hand``), the hand on a free joint or on slides, at the nominal grip, with the
plant's 2 ms Euler step. The plant itself is tested for what it adds: the hands take hold in
the initial posture, and a hand pulled hard enough comes off while the other holds.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.wheel import WheelGeometry
from bodyimage.sim import Plant
from bodyimage.sim import hand as hand_model
from bodyimage.sim import wheel as wheel_model
from bodyimage.sim.oracle import Oracle
from bodyimage.sim.squeeze import GRIP_SQUEEZE_RANGE
from bodyimage.sim.wheel import Grips

SIDE = "left"
MU = hand_model.PAD_FRICTION[0]
CHECK_STEPS = 4  # as the plant: grip checks every 4 steps of 2 ms


def _quat(rot: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot).ravel())
    return q


class Scene:
    """The rim fixed in the world and a left hand at the nominal grip.

    Args:
        joints: ``free`` (the hand alone), ``slides`` (translation only) or ``roll`` (slides and
            a hinge about the rim's tangent through the grip site).
        gravity: whether the hand has weight.
        tube_offset: where the rim's centre line is from the hand's grip site (m, in the grip
            frame t, p, n: along the rim, toward the palm, toward the driver).
    """

    def __init__(
        self,
        joints: str = "free",
        gravity: bool = False,
        tube_offset=(0.0, 0.0, 0.0),
        squeeze: float = hand_model.FINGER_SQUEEZE,
    ):
        g = self.geometry = WheelGeometry()
        spec = mujoco.MjSpec()
        spec.compiler.degree = True
        spec.option.timestep = 0.002
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
        wheel_model.set_contact_options(spec)
        if not gravity:
            spec.option.gravity = [0.0, 0.0, 0.0]
        centre, rot = g.pose(0.0)
        wheel = spec.worldbody.add_body(name="steering_wheel", pos=centre, quat=_quat(rot))
        wheel_model.add_rim(wheel, g.radius, 1.2)
        wheel.add_site(
            name=f"{SIDE}_rim_grip",
            pos=np.linalg.solve(rot, g.grip_point(SIDE) - centre),
            quat=_quat(rot.T @ g.grip_rotation(SIDE)),
        )
        r_hand = g.grip_rotation(SIDE)
        self.frame = r_hand @ hand_model.grip_frame(SIDE)  # world ← grip frame (t, p, n)
        site = np.array([0.0, 0.0, -0.075])
        pos = g.grip_point(SIDE) - self.frame @ np.asarray(tube_offset) - r_hand @ site
        body = spec.worldbody.add_body(name=f"{SIDE}_hand", pos=pos, quat=_quat(r_hand))
        if joints == "free":
            body.add_freejoint()
        else:
            for k, axis in enumerate(np.eye(3)):
                body.add_joint(
                    name=f"slide_{k}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=r_hand.T @ axis
                )
            if joints == "roll":
                body.add_joint(
                    name="roll",
                    type=mujoco.mjtJoint.mjJNT_HINGE,
                    axis=r_hand.T @ self.frame[:, 0],
                    pos=site,
                )
        # The plant's hand: 0.4 kg palm box (visual) and the grip site 75 mm from the wrist.
        body.add_geom(
            name=f"{SIDE}_palm",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.04, 0.015, 0.05],
            pos=[0.0, 0.0, -0.055],
            mass=0.4,
            contype=0,
            conaffinity=0,
        )
        body.add_site(name=f"{SIDE}_hand_grip", pos=site)
        hand_model.add_hand(spec, SIDE, g)
        self.model = m = spec.compile()
        self.data = mujoco.MjData(m)
        self.grips = Grips(m, check_steps=CHECK_STEPS, squeeze=squeeze)
        self.grips.reset(self.data)
        mujoco.mj_forward(m, self.data)
        self.site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{SIDE}_hand_grip")
        self.body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{SIDE}_hand")
        self.tangent = self.frame[:, 0]
        self.opening = r_hand @ hand_model.opening_direction(SIDE, g)

    @property
    def state(self) -> wheel_model.GripState:
        return self.grips.state[SIDE]

    def site_pos(self) -> np.ndarray:
        return self.data.site_xpos[self.site].copy()

    def load(self, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0)) -> None:
        """A force (N) at the grip site and a torque (N m) on the hand, both world frame."""
        d, f = self.data, np.asarray(force, dtype=float)
        d.xfrc_applied[self.body, :3] = f
        arm = d.site_xpos[self.site] - d.xipos[self.body]
        d.xfrc_applied[self.body, 3:] = np.cross(arm, f) + np.asarray(torque)

    def step(self, duration: float) -> None:
        """Step as the plant does (grip checks every 4 steps), keeping the applied load at the
        site as the hand moves; fail on any MuJoCo warning."""
        d = self.data
        f = d.xfrc_applied[self.body, :3].copy()
        t = d.xfrc_applied[self.body, 3:].copy() - np.cross(
            d.site_xpos[self.site] - d.xipos[self.body], f
        )
        for _ in range(int(round(duration / (CHECK_STEPS * self.model.opt.timestep)))):
            self.load(f, t)
            mujoco.mj_step(self.model, d, CHECK_STEPS)
            self.grips.check(d)
        assert all(w.number == 0 for w in d.warning), "MuJoCo warned"

    def normal_force(self) -> float:
        """Sum of the normal forces of the hand–rim contacts, N."""
        total, f = 0.0, np.zeros(6)
        for i in range(self.data.ncon):
            mujoco.mj_contactForce(self.model, self.data, i, f)
            total += f[0]
        return total

    def take_hold(self, seat: bool = True) -> None:
        """Close the hand; with ``seat`` a 5 N press into the palm–thumb corner while it closes
        (the tube then seats on all three pads), released before the tests load it."""
        self.grips.take_hold(self.data, SIDE)
        if seat:
            self.load(-5.0 * self.opening)
        self.step(0.3)
        self.load()
        self.step(0.2)


def test_only_the_hand_pads_and_the_rim_collide():
    plant = Plant(0, wheel="mounted")
    m = plant.physics[0]
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) or "" for i in range(m.ngeom)]
    ct, ca = m.geom_contype, m.geom_conaffinity
    pairs = (ct[:, None] & ca[None, :]) | (ct[None, :] & ca[:, None])
    for i, j in zip(*np.nonzero(np.triu(pairs)), strict=True):
        a, b = sorted((names[i], names[j]))
        assert "_pad_" in a and b.startswith("rim_"), (a, b)
    pads = [n for n in names if "_pad_" in n]
    assert len(pads) == 12 and sum(n.startswith("rim_") for n in names) == 32
    # The finger motors come after the muscles and servos (the plant checks those itself).
    acts = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
    assert acts[-2:] == ["left_fingers", "right_fingers"]


def test_a_closed_hand_holds_the_rim_at_rest():
    scene = Scene("free", gravity=True)
    scene.take_hold(seat=False)  # the hand's own weight seats it
    start = scene.site_pos()
    scene.step(2.0)
    assert np.linalg.norm(scene.site_pos() - start) < 0.001
    assert scene.state.gripping and scene.state.contacts >= 3
    # The grip carries the hand's weight (0.4 kg with the finger): the net force on the rim.
    weight = scene.model.body_subtreemass[scene.body] * 9.81
    assert scene.state.force == pytest.approx(weight, rel=0.02)
    # Seated within ~1 mm of the tube's centre line, the pads sunk by well under 1 mm.
    assert scene.state.distance < 0.0015
    assert all(scene.data.contact[i].dist > -0.001 for i in range(scene.data.ncon))


@pytest.mark.parametrize("factor, slides", [(0.7, False), (1.3, True)])
def test_a_hand_pulled_along_the_rim_slides_at_mu_n(factor, slides):
    scene = Scene("slides")
    scene.take_hold()
    n = scene.normal_force()
    # Seated on palm, thumb and finger: N = F (1 + 1 / cos 35°).
    squeeze = hand_model.FINGER_SQUEEZE
    assert n == pytest.approx(squeeze * (1 + 1 / np.cos(hand_model.THUMB_ANGLE / 2)), rel=0.05)
    start = scene.site_pos()
    scene.load(factor * MU * n * scene.tangent)
    scene.step(0.3)
    moved = float((scene.site_pos() - start) @ scene.tangent)
    if slides:
        assert moved > 0.02
    else:
        assert abs(moved) < 0.0005
        assert scene.state.gripping


@pytest.mark.parametrize("squeeze", [hand_model.FINGER_SQUEEZE, 10.0])
@pytest.mark.parametrize("factor, comes_off", [(0.7, False), (1.3, True)])
def test_a_pull_in_the_opening_direction_beyond_the_squeeze_takes_the_hand_off(
    factor, comes_off, squeeze
):
    """At the default squeeze and at an operator's lower setting: the squeeze is what holds."""
    scene = Scene("free", squeeze=squeeze)
    scene.take_hold()
    t0 = float(scene.data.time)
    scene.load(factor * squeeze * scene.opening)
    scene.step(0.5)
    if comes_off:
        assert not scene.state.gripping
        assert t0 < scene.state.lost_at_s < t0 + 0.3
    else:
        assert scene.state.gripping and scene.state.lost_at_s is None
        assert scene.state.distance < 0.002


@pytest.mark.parametrize("factor, rolls", [(0.7, False), (1.3, True)])
def test_a_torque_about_the_tube_rolls_the_hand_at_a_fraction_of_a_newton_metre(factor, rolls):
    scene = Scene("roll")
    scene.take_hold()
    joint = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_JOINT, "roll")
    roll = scene.model.jnt_qposadr[joint]
    limit = MU * scene.normal_force() * hand_model.CHANNEL_RADIUS
    assert limit < 1.0  # N m
    scene.load(torque=factor * limit * scene.tangent)
    scene.step(0.2)  # a pinched tube may first roll into its seat
    before = float(scene.data.qpos[roll])
    scene.step(0.3)
    turned = abs(float(scene.data.qpos[roll]) - before)
    if rolls:
        assert turned > np.pi / 2
    else:
        assert turned < np.radians(0.5)


def test_a_hand_with_open_fingers_comes_off():
    held, opened = Scene("free"), Scene("free")
    for scene in (held, opened):
        scene.take_hold()
    opened.grips.release(opened.data, SIDE)
    for scene in (held, opened):
        scene.load(2.0 * scene.opening)
        scene.step(0.5)
    assert held.state.gripping and held.state.distance < 0.002
    assert wheel_model.rim_distance(opened.model, opened.data, opened.site_pos()) > 0.05
    assert not opened.state.gripping and opened.state.lost_at_s is None  # let go, not lost


@pytest.mark.parametrize(
    "tube_offset, within, soft",
    [
        ((0.0, -0.0035, -0.0035), 0.0005, False),
        ((0.004, 0.0, 0.0), 0.0005, False),
        ((0.0, -0.005, 0.0), 0.005, False),
        ((0.0, 0.0, -0.005), 0.005, False),
        ((0.0, 0.004, 0.0), 0.004, True),
        ((0.0, 0.0, 0.005), 0.005, True),
    ],
    ids=["toward-the-finger", "along", "inward", "dashward", "into-the-palm", "into-the-thumb"],
)
def test_take_hold_closes_on_a_rim_a_few_mm_off_the_grip_site(tube_offset, within, soft):
    """The finger sweeps a tube on its side into the seat; a tube off toward the wheel centre or
    the dash is pinched where the finger meets it (friction holds it there); a tube the person
    left inside a pad is pushed out gently (soft seating) and then held."""
    scene = Scene("free", tube_offset=tube_offset)
    assert not scene.state.gripping
    scene.grips.take_hold(scene.data, SIDE)
    assert scene.grips.seating(SIDE) is soft
    scene.step(0.5)
    assert scene.state.gripping and scene.state.contacts >= 3
    assert scene.state.distance < within


# ---------------------------------------------------------------------- the plant


@pytest.fixture(scope="module")
def gripping() -> Plant:
    plant = Plant(0, wheel="mounted")
    plant.initial_posture()
    return plant


def test_hands_grip_after_the_initial_posture(gripping):
    oracle = Oracle(gripping)
    state = oracle.grip_state()
    for side in ("left", "right"):
        assert state[side]["gripping"] and state[side]["lost_at_s"] is None
        assert gripping.grips.state[side].contacts >= 2
        # The load the arm puts on the rim, well within what the grip holds.
        assert state[side]["force_N"] < 0.7 * MU * 2 * hand_model.FINGER_SQUEEZE
        assert oracle.hand_rim_distance(side) < 0.01


def _pull_hand(plant: Plant, side: str, force: float) -> None:
    """Apply ``force`` (N) at ``side``'s grip site along its hand's opening direction."""
    m, d = plant.physics
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{side}_hand")
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{side}_hand_grip")
    f = force * (d.site_xmat[site].reshape(3, 3) @ hand_model.opening_direction(side))
    d.xfrc_applied[body, :3] = f
    d.xfrc_applied[body, 3:] = np.cross(d.site_xpos[site] - d.xipos[body], f)


@pytest.mark.parametrize("factor, comes_off", [(0.4, False), (2.4, True)])
def test_a_plant_hand_pulled_off_the_rim_is_lost_and_stays_lost(factor, comes_off):
    """The pull along the opening direction, in units of the finger's squeeze: the arm (length
    control) yields, so the grip takes most of it; its own load adds to the pull."""
    force = factor * hand_model.FINGER_SQUEEZE
    plant = Plant(0, wheel="mounted")
    oracle = Oracle(plant)
    plant.initial_posture()
    t0 = plant.time
    pull_before = oracle.grip_state()["left"]["opening_pull_N"]
    _pull_hand(plant, "left", force)
    plant.step(0.5)
    state = oracle.grip_state()
    assert state["right"]["gripping"]
    assert state["left"]["gripping"] is (not comes_off)
    if not comes_off:  # the monitor sees most of the pull along the opening direction
        rise = state["left"]["opening_pull_N"] - pull_before
        assert 0.6 * force < rise < 1.1 * force, (pull_before, rise)
    assert state["left"]["peak_opening_pull_N"] >= state["left"]["opening_pull_N"]
    if comes_off:
        assert t0 < state["left"]["lost_at_s"] < t0 + 0.3
        _pull_hand(plant, "left", 0.0)
        plant.step(0.5)
        assert not oracle.grip_state()["left"]["gripping"]
    else:
        assert oracle.hand_rim_distance("left") < 0.01
    assert all(w.number == 0 for w in plant.physics[1].warning)


# ---------------------------------------------------------------------- the wheel


def test_wheel_turns_with_the_documented_resistance():
    plant = Plant(0, wheel="mounted")
    oracle = Oracle(plant)
    m, d = plant.physics
    wheel = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "steering_wheel")
    axis = d.xmat[wheel].reshape(3, 3)[:, 2]
    # The wheel alone: without the initial posture the arms hang limp on the rim, so the hands'
    # pads are made not to collide. 0.8 N m is below the 1 N m breakaway friction.
    m.geom_conaffinity[:] = 0
    d.xfrc_applied[wheel, 3:] = 0.8 * axis
    plant.step(0.5)
    assert abs(oracle.wheel_angle()) < np.radians(0.2)
    # 2 N m turns it; it stops where the centring spring (6 N m/rad) is within the 1 N m of
    # friction of the torque: 1/6 <= angle <= 3/6 rad.
    d.xfrc_applied[wheel, 3:] = 2.0 * axis
    plant.step(3.0)
    turned = oracle.wheel_angle()
    assert 1.0 / 6.0 - 0.01 <= turned <= 0.5
    # Let go: the centring spring returns it until friction holds it, within 1/6 rad of centre.
    d.xfrc_applied[wheel, 3:] = 0.0
    plant.step(3.0)
    assert 0.0 <= oracle.wheel_angle() <= 1.0 / 6.0 + 0.01
    assert oracle.wheel_angle() < turned


def test_wheel_pose_matches_the_geometry():
    plant = Plant(0, wheel="mounted")
    oracle = Oracle(plant)
    g = WheelGeometry()
    pos, rot = oracle.marker_pose("object")
    centre, wrot = g.pose(0.0)
    assert np.linalg.norm(pos - (centre + wrot[:, 2] * 0.022)) < 5e-4
    assert np.allclose(rot[:, 2], wrot[:, 2], atol=1e-3)
    # The rim's centre line runs through the nominal grip points.
    assert wheel_model.rim_radius(plant.physics[0]) == pytest.approx(g.radius, abs=1e-9)


def test_removed_wheel_has_a_stand_at_the_centre_of_rotation():
    plant = Plant(0, wheel="removed")
    oracle = Oracle(plant)
    g = WheelGeometry()
    pos, _ = oracle.marker_pose("object")
    centre, wrot = g.pose(0.0)
    assert np.linalg.norm(pos - (centre + wrot[:, 2] * 0.022)) < 5e-4
    assert oracle.wheel_angle() == 0.0
    assert not any(s["gripping"] for s in oracle.grip_state().values())


def test_after_the_initial_posture_the_removed_wheel_is_gone_and_the_stand_is_up():
    plant = Plant(0, wheel="removed")
    plant.initial_posture()
    m, d = plant.physics
    wheel = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "steering_wheel")
    on_wheel = m.geom_bodyid == wheel
    assert on_wheel.any()
    assert not m.geom_contype[on_wheel].any() and not m.geom_conaffinity[on_wheel].any()
    assert np.all(m.geom_group[on_wheel] == wheel_model.HIDDEN_GROUP)
    stand_marker = mujoco.mj_name2id(
        m, mujoco.mjtObj.mjOBJ_GEOM, f"{wheel_model.STAND_MARKER}_marker"
    )
    assert m.geom_group[stand_marker] == 1
    plant.step(0.5)
    assert d.ncon == 0  # the hands are free: nothing touches anything
    assert not any(s["gripping"] for s in Oracle(plant).grip_state().values())


def test_a_squeeze_outside_what_the_finger_motor_can_be_set_to_is_refused():
    from bodyimage.envs.robot import RobotEnv
    from bodyimage.experiments.learning import LearningConfig
    from bodyimage.experiments.steering import SteeringConfig
    from bodyimage.experiments.sweep import SweepSettings

    lo, hi = GRIP_SQUEEZE_RANGE
    assert lo < hand_model.FINGER_SQUEEZE < hi
    for bad in (lo - 0.1, hi + 0.1, float("nan"), "25"):
        with pytest.raises(InvalidInputError, match="grip squeeze"):
            hand_model.finger_torque(bad)
    for make in (
        lambda: Plant(0, grip_squeeze=100.0),
        lambda: SteeringConfig(grip_squeeze=3.0),
        lambda: LearningConfig(grip_squeeze=50.0),
        lambda: SweepSettings(seeds=(0,), grip_squeeze=0.0),
        lambda: RobotEnv(grip_squeeze=41.0),
    ):
        with pytest.raises(InvalidInputError, match="grip squeeze"):
            make()
    # The setting reaches the finger motors' torque range and every steering metrics file.
    plant = Plant(0, grip_squeeze=12.0)
    drive = plant.grips.hands
    assert drive.torque == pytest.approx(hand_model.finger_torque(12.0))
    assert drive.torque < hand_model.FINGER_TORQUE
    a = drive.actuator["left"]
    assert plant.physics[0].actuator_ctrlrange[a][1] == pytest.approx(drive.torque)
    plant.close()
