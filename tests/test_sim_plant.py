"""The plant: reproducibility, holding a posture, calibration, the ideal robot, sensors."""

from __future__ import annotations

import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.model import SIDES
from bodyimage.sim import Plant
from bodyimage.sim.oracle import Oracle


def _servo_index(robot) -> np.ndarray:
    return robot.qpos_index([j for s in SIDES for j in robot.servo_joints(s)])


def _near_initial(robot) -> np.ndarray:
    """A posture near ``initial``: a few degrees on several joints of both arms."""
    return robot.as_qpos(
        {
            **{f"{s}_scapula_roll": np.radians(2.0) for s in SIDES},
            **{
                f"{s}_shoulder_pitch": robot.keyframe("initial")[
                    robot.qpos_index(f"{s}_shoulder_pitch")[0]
                ]
                + np.radians(4.0)
                for s in SIDES
            },
            **{
                f"{s}_elbow_pitch": robot.keyframe("initial")[
                    robot.qpos_index(f"{s}_elbow_pitch")[0]
                ]
                - np.radians(5.0)
                for s in SIDES
            },
        }
    )


def _run(seed: int, muscles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    plant = Plant(seed, wheel="mounted")
    plant.initial_posture()
    q = _near_initial(plant.robot)
    plant.command_lengths(muscles.lengths(q))
    plant.command_servos(q[_servo_index(plant.robot)])
    plant.step(0.5)
    s = plant.sensors()
    return Oracle(plant).qpos_nominal_order(), s.lengths, s.tensions


def test_same_seed_same_robot_and_trajectory(muscles):
    a, b = _run(3, muscles), _run(3, muscles)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x, y)
    ra, rb = Plant(3).deformation, Plant(3).deformation
    assert ra.via_point_offsets.keys() == rb.via_point_offsets.keys()
    assert all(
        np.array_equal(ra.via_point_offsets[k], rb.via_point_offsets[k])
        for k in ra.via_point_offsets
    )
    assert np.array_equal(ra.muscle_units.wire.a, rb.muscle_units.wire.a)


def test_different_seeds_differ(muscles):
    a, b = _run(0, muscles), _run(1, muscles)
    assert not np.allclose(a[0], b[0], atol=1e-4)
    ra, rb = Plant(0).deformation, Plant(1).deformation
    assert not np.allclose(ra.muscle_units.wire.a, rb.muscle_units.wire.a)
    assert not np.allclose(ra.camera_pos_error, rb.camera_pos_error)


@pytest.mark.parametrize("wheel, most", [("mounted", 1.0), ("removed", 0.3)])
def test_constant_commands_hold_the_posture_as_the_wires_creep(wheel, most):
    """Constant length commands hold the posture up to the wires' creep, which decays: the fast
    creep (τ 2 s) is still relaxing after the procedure, on the wheel also against the grip."""
    plant = Plant(2, wheel=wheel)
    oracle = Oracle(plant)
    plant.initial_posture()
    q = [oracle.qpos_nominal_order()]
    for _ in range(20):
        plant.step(1.0)
        q.append(oracle.qpos_nominal_order())
        assert np.all(np.isfinite(q[-1]))
        assert np.all(np.isfinite(plant.sensors().tensions))
    q = np.degrees(np.array(q))
    drift = np.abs(q[10] - q[0]).max()
    assert drift <= most, f"posture drifted {drift:.3f} deg in 10 s"
    # Second to second the drift wanders by ~0.01 deg (dry friction, the servos' integral
    # action), so the decay is judged over 20 s: the first 3 s against the last 3 s.
    first, last = np.abs(q[3] - q[0]).max(), np.abs(q[20] - q[17]).max()
    assert last < 0.7 * first, f"drift does not decay: {first:.3f} then {last:.3f} deg in 3 s"


def test_a_co_contracted_robot_holds_still():
    """Every muscle commanded 4 mm shorter than where it settled (tensions ~170 N median, up to
    the 300 N limit): no joint moves faster than 5°/s once it has settled. With semi-implicit
    Euler at the same 2 ms step, which integrates the wires' damping explicitly, this test saw
    392°/s: a numerical vibration (the scapula and shoulder roll, at the step's stability limit,
    ~160 Hz, in ``studies/chatter_probe.py``)."""
    plant = Plant(4, wheel="removed")
    oracle = Oracle(plant)
    plant.initial_posture()
    plant.command_lengths(plant.sensors().lengths - 0.004)
    plant.step(1.5)
    assert np.median(plant.sensors().tensions) > 120.0  # co-contracted indeed
    peak = 0.0
    for _ in range(50):
        plant.step(0.008)
        peak = max(peak, float(np.degrees(np.abs(oracle.joint_velocities_nominal_order())).max()))
    assert peak < 5.0, f"a joint moves at {peak:.0f} deg/s under constant commands"


def test_calibration_makes_measured_equal_geometric_lengths(muscles):
    plant = Plant(1, wheel="removed")
    plant.initial_posture()
    want = muscles.lengths(plant.robot.keyframe("initial"))
    got = plant.sensors().lengths
    res = plant.deformation.muscle_units.encoder_resolution
    assert np.abs(got - want).max() <= res
    # ... while the true path lengths do not equal the geometric ones (the deformed robot).
    path = Oracle(plant).path_lengths()
    assert np.abs(path - want).max() > 1e-3


def test_ideal_robot_follows_geometric_lengths(muscles):
    plant = Plant(0, ideal=True, wheel="removed")
    oracle = Oracle(plant)
    plant.initial_posture(rng_placement=False)
    q = _near_initial(plant.robot)
    plant.command_lengths(muscles.lengths(q))
    plant.command_servos(q[_servo_index(plant.robot)])
    plant.step(2.0)
    for side in SIDES:
        want, _ = plant.robot.site_pose(q, f"{side}_hand_grip")
        got, _ = oracle.hand_pose(side)
        assert np.linalg.norm(got - want) <= 0.003, side


def test_deformed_robot_misses_geometric_lengths(muscles):
    plant = Plant(0, wheel="removed")
    oracle = Oracle(plant)
    plant.initial_posture()
    q = _near_initial(plant.robot)
    plant.command_lengths(muscles.lengths(q))
    plant.command_servos(q[_servo_index(plant.robot)])
    plant.step(2.0)
    err = [
        np.linalg.norm(oracle.hand_pose(s)[0] - plant.robot.site_pose(q, f"{s}_hand_grip")[0])
        for s in SIDES
    ]
    assert max(err) > 0.003


def test_tension_control_and_pull_only():
    plant = Plant(4, wheel="removed")
    oracle = Oracle(plant)
    plant.initial_posture()
    plant.command_tensions(np.full(34, 60.0))
    plant.step(2.5)  # the arms swing to where 60 N everywhere balances, then rest
    sensed = np.mean([plant.sensors().tensions for _ in range(20)], axis=0)
    assert np.abs(sensed - 60.0).max() < 1.0  # the loop regulates the sensed tension
    true = oracle.true_tensions()
    assert np.abs(true - 60.0).max() > 0.3  # ... so the sensor bias shows in the true tension
    plant.command_tensions(np.zeros(34))
    plant.step(0.3)
    assert np.all(oracle.true_tensions() >= 0.0)


def test_saturation_is_reported_and_capped(muscles):
    plant = Plant(0, wheel="removed")
    oracle = Oracle(plant)
    plant.initial_posture()
    cmd = plant.sensors().lengths.copy()
    # Flexors and extensors of the left elbow all 2 cm shorter: they fight far past 300 N.
    elbow = [
        plant.muscle_names.index(f"left_{m}")
        for m in ("biceps", "brachialis", "triceps_long", "triceps_lateral")
    ]
    cmd[elbow] -= 0.02
    plant.command_lengths(cmd)
    # The first moments of the fight saturate units that the guides' friction then unloads;
    # read past them, so that the latch covers the steady fight.
    plant.step(0.2)
    plant.sensors()
    plant.step(0.8)
    s = plant.sensors()
    true = oracle.true_tensions()
    assert s.saturated[elbow].any()
    assert np.all(true <= 300.0 + 1e-9)
    assert np.all(true[elbow][s.saturated[elbow]] > 299.0)
    # Encoders show the back-driven drums: the saturated units did not reach their commands.
    assert np.all(s.lengths[elbow][s.saturated[elbow]] - cmd[elbow][s.saturated[elbow]] > 1e-3)


def test_commands_are_checked():
    plant = Plant(0, wheel="none")
    with pytest.raises(InvalidInputError, match="shape"):
        plant.command_lengths(np.zeros(3))
    with pytest.raises(InvalidInputError, match="NaN"):
        plant.command_tensions(np.full(34, np.nan))
    with pytest.raises(InvalidInputError, match="duration"):
        plant.step(-1.0)


def test_tension_sensor_noise_and_encoder_resolution():
    plant = Plant(0, wheel="none")
    plant.initial_posture()
    readings = np.array([plant.sensors().tensions for _ in range(200)])
    std = readings.std(axis=0).mean()
    assert 0.4 < std < 1.2
    res = plant.deformation.muscle_units.encoder_resolution
    lengths = plant.sensors().lengths
    assert np.allclose(np.round(lengths / res) * res, lengths, atol=1e-12)


def test_intrinsics_come_from_the_nominal_camera():
    plant = Plant(0, wheel="none")
    k = plant.camera_intrinsics(640, 480)
    assert k[0, 0] == pytest.approx(240.0 / np.tan(np.radians(30.0)))
    assert k[0, 2] == pytest.approx(319.5) and k[1, 2] == pytest.approx(239.5)


def test_head_camera_moves_when_the_neck_is_loaded():
    plant = Plant(0, wheel="removed")
    oracle = Oracle(plant)
    plant.initial_posture()
    pos0, rot0 = oracle.camera_pose("torso")
    cmd = plant.sensors().lengths.copy()
    left = plant.muscle_names.index("left_trapezius_upper")
    cmd[left] -= 0.003  # the left upper trapezius pulls harder on the neck
    plant.command_lengths(cmd)
    plant.step(1.0)
    pos1, rot1 = oracle.camera_pose("torso")
    angle = np.degrees(np.arccos(np.clip((np.trace(rot0.T @ rot1) - 1.0) / 2.0, -1.0, 1.0)))
    assert angle > 0.3
    assert oracle.joint_angles()["neck_roll"] != 0.0
    # The ideal robot's head is rigid and its camera where the nominal model puts it.
    ideal = Plant(0, ideal=True, wheel="removed")
    assert "neck_roll" not in Oracle(ideal).joint_angles()


def test_initial_posture_settles_at_rest_at_4_kgf_and_its_error_comes_from_the_physics():
    plant = Plant(6, wheel="mounted")
    plant.initial_posture()
    oracle = Oracle(plant)
    state = oracle.calibration_state()
    assert state["speed"] < 0.02  # rad/s: at rest against the person's hands
    sensed = state["tensions"] + plant.deformation.muscle_units.tension_bias
    assert np.abs(sensed - 39.2266).max() < 3.0  # the tension loops hold 4 kgf on the sensors
    error = np.degrees(list(oracle.calibration_error().values()))
    assert 0.5 < np.sqrt(np.mean(error**2)) < 8.0  # a few degrees RMS, never drawn as such
    grips = oracle.grip_state()
    assert all(grips[s]["gripping"] for s in SIDES)


def test_ideal_robot_settles_where_the_software_assumes():
    plant = Plant(6, severity=0.0, wheel="removed")
    plant.initial_posture()
    error = np.degrees(list(Oracle(plant).calibration_error().values()))
    assert np.abs(error).max() < 0.2


def test_the_initial_posture_runs_once_per_plant():
    plant = Plant(0, wheel="removed")
    plant.initial_posture()
    with pytest.raises(InvalidInputError, match="once per plant"):
        plant.initial_posture()


@pytest.mark.parametrize(
    "seed, wheel, severity",
    [(0, "mounted", 1.0), (1, "removed", 1.0), (2, "mounted", 2.0), (3, "none", 0.0)],
)
def test_plants_step_without_mujoco_warnings(seed, wheel, severity):
    plant = Plant(seed, wheel=wheel, severity=severity)
    plant.initial_posture()
    plant.step(1.0)
    warnings = {int(i): int(w.number) for i, w in enumerate(plant.physics[1].warning) if w.number}
    assert not warnings, warnings


def test_the_compiled_refreshes_are_the_numpy_ones_bit_for_bit(monkeypatch):
    """Two plants of one seed, one refreshing its wire guides and muscle units with the
    compiled code and one with the NumPy formulations they replaced (sim_refresh_reference.py),
    end in the same state bit for bit (every array a checkpoint holds, the units' scratch
    included): holding the wheel, under new length commands (wires saturating at the tension
    limit) and under tension commands."""
    import sim_refresh_reference as reference
    from bodyimage.sim import actuator, routes, snapshot

    def run(guides_update, units_update):
        monkeypatch.setattr(routes.CompliantGuides, "update", guides_update)
        monkeypatch.setattr(actuator.MuscleUnits, "update", units_update)
        plant = Plant(3, wheel="mounted")
        plant.initial_posture()
        lengths = plant.sensors().lengths
        plant.step(0.5)
        plant.command_lengths(lengths - 0.004)
        plant.step(0.5)
        saturated = bool(plant.sensors().saturated.any())
        plant.command_tensions(np.full(len(lengths), 40.0))
        plant.step(0.3)
        state = snapshot.capture(plant)
        plant.close()
        return state, saturated

    compiled, saturated = run(routes.CompliantGuides.update, actuator.MuscleUnits.update)
    numpy_version, _ = run(reference.guides_update, reference.units_update)
    assert saturated  # the back-driving branch ran
    assert set(compiled) == set(numpy_version)
    for key, value in compiled.items():
        assert np.array_equal(value, numpy_version[key]), key
