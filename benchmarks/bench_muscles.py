"""Benchmark: geometric muscle lengths and moment arms for 100k postures on one core.

Floor (issue 2): at least 100k postures/s for lengths.
Run: python benchmarks/bench_muscles.py  ->  benchmarks/results/muscles.json
"""

from __future__ import annotations

import time

import numpy as np

from common import pin_one_core, write_result


def main(n: int = 100_000) -> dict:
    pin_one_core()
    from bodyimage.robot.model import RobotModel
    from bodyimage.robot.muscles import GeometricMuscleModel

    robot = RobotModel()
    muscles = GeometricMuscleModel(robot)
    lim = robot.joint_limits()
    q = np.random.default_rng(0).uniform(lim[:, 0], lim[:, 1], size=(n, robot.model.nq))
    muscles.lengths(q[:1000])  # warm-up
    t0 = time.perf_counter()
    muscles.lengths(q)
    t_len = time.perf_counter() - t0
    t0 = time.perf_counter()
    muscles.lengths_and_moment_arms(q)
    t_arm = time.perf_counter() - t0
    result = {
        "postures": n,
        "muscles": robot.model.ntendon,
        "lengths_s": t_len,
        "lengths_postures_per_s": n / t_len,
        "lengths_and_moment_arms_s": t_arm,
        "lengths_and_moment_arms_postures_per_s": n / t_arm,
        "floor_lengths_postures_per_s": 100_000,
        "meets_floor": n / t_len >= 100_000,
    }
    path = write_result("muscles", result)
    print(f"lengths: {n / t_len:,.0f} postures/s; with moment arms: {n / t_arm:,.0f} postures/s")
    print(f"wrote {path}")
    return result


if __name__ == "__main__":
    main()
