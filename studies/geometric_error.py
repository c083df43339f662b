"""Hand error of the actual robot commanded with the geometric model's muscle lengths.

For seeds 0–4 (and the ideal robot as a reference): the initial-posture procedure, then 50
postures around the steering grip (keyframe ``initial`` with every arm joint moved by up to ±6°
at the scapula and ±12° elsewhere, the same postures for every seed), each commanded as the
geometric model's muscle lengths l_geo(θ*) and servo angles θ*, held 1.5 s. The error is the
ground-truth distance between the reached ``hand_grip`` and where the geometric model puts it
at θ*, in the body frame. Nothing is tuned: this reports what the deformations do.

Writes ``benchmarks/results/geometric_error.json``.
"""

from __future__ import annotations

import time

import numpy as np

from bodyimage.robot.model import SIDES, RobotModel
from bodyimage.robot.muscles import GeometricMuscleModel
from bodyimage.sim import Plant
from bodyimage.sim.oracle import Oracle
from common import pin_one_core, write_result

N_POSTURES = 50
SEEDS = (0, 1, 2, 3, 4)
HOLD = 1.5  # s per posture
SCAPULA_RANGE = np.radians(6.0)
OTHER_RANGE = np.radians(12.0)


def postures(robot: RobotModel, n: int = N_POSTURES) -> np.ndarray:
    """The evaluation postures (nominal qpos), the same for every seed."""
    rng = np.random.default_rng(2024)
    q0 = robot.keyframe("initial")
    lim = robot.joint_limits()
    out = np.repeat(q0[None], n, axis=0)
    for side in SIDES:
        for name in robot.arm_joints(side):
            i = robot.qpos_index(name)[0]
            span = SCAPULA_RANGE if "scapula" in name else OTHER_RANGE
            out[:, i] = np.clip(q0[i] + rng.uniform(-span, span, n), lim[i, 0], lim[i, 1])
    return out


def run(seed: int, ideal: bool, qs: np.ndarray, geo: GeometricMuscleModel) -> dict:
    plant = Plant(seed, ideal=ideal, wheel="removed")
    oracle = Oracle(plant)
    robot = plant.robot
    plant.initial_posture(rng_placement=not ideal)
    servo_idx = robot.qpos_index([j for s in SIDES for j in robot.servo_joints(s)])
    arm_idx = robot.qpos_index(
        [j for s in SIDES for j in robot.arm_joints(s) if j not in robot.servo_joints(s)]
    )
    hand_err, joint_err, t_min, t_max, n_sat, speed = [], [], np.inf, -np.inf, 0, 0.0
    for q in qs:
        plant.command_lengths(geo.lengths(q))
        plant.command_servos(q[servo_idx])
        plant.step(HOLD)
        s = plant.sensors()
        t_min, t_max = min(t_min, float(s.tensions.min())), max(t_max, float(s.tensions.max()))
        n_sat += int(s.saturated.sum())
        for side in SIDES:
            want, _ = robot.site_pose(q, f"{side}_hand_grip")
            got, _ = oracle.hand_pose(side)
            hand_err.append(1e3 * float(np.linalg.norm(got - want)))
        joint_err.append(oracle.qpos_nominal_order()[arm_idx] - q[arm_idx])
        speed = max(speed, float(np.abs(oracle.joint_velocities_nominal_order()).max()))
    hand = np.array(hand_err)
    jerr = np.degrees(np.array(joint_err))
    return {
        "seed": seed,
        "ideal": ideal,
        "hand_error_mm": {
            "median": float(np.median(hand)),
            "mean": float(hand.mean()),
            "p90": float(np.percentile(hand, 90)),
            "max": float(hand.max()),
        },
        "joint_error_deg_rms": float(np.sqrt(np.mean(jerr**2))),
        "tension_min_N": t_min,
        "tension_max_N": t_max,
        "saturated_readings": n_sat,
        "max_joint_speed_at_hold_end_deg_s": float(np.degrees(speed)),
    }


def main() -> None:
    pin_one_core()
    robot = RobotModel()
    geo = GeometricMuscleModel(robot)
    qs = postures(robot)
    t0 = time.perf_counter()
    results = [run(s, False, qs, geo) for s in SEEDS]
    ideal = run(0, True, qs, geo)
    for r in results + [ideal]:
        h = r["hand_error_mm"]
        print(
            f"seed {r['seed']}{' ideal' if r['ideal'] else ''}: hand error median "
            f"{h['median']:.1f} mm, p90 {h['p90']:.1f}, max {h['max']:.1f}; joints "
            f"{r['joint_error_deg_rms']:.2f} deg RMS; tensions {r['tension_min_N']:.0f}.."
            f"{r['tension_max_N']:.0f} N; at rest within "
            f"{r['max_joint_speed_at_hold_end_deg_s']:.2f} deg/s"
        )
    path = write_result(
        "geometric_error",
        {
            "protocol": {
                "postures": N_POSTURES,
                "hold_s": HOLD,
                "scapula_range_deg": float(np.degrees(SCAPULA_RANGE)),
                "other_range_deg": float(np.degrees(OTHER_RANGE)),
                "wheel": "removed",
                "command": "geometric muscle lengths l_geo(theta*) and servo angles theta*",
            },
            "seeds": results,
            "ideal": ideal,
            "wall_time_s": time.perf_counter() - t0,
        },
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
