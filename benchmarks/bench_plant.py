"""Speed of the plant: real-time factor with both arms and the wheel, against bare mj_step.

The plant after the initial-posture procedure, hands holding the mounted wheel by contact,
holding its length commands; 20 s of simulated time through ``Plant.step`` (muscle-unit
refreshes with creep and capstan friction, servo integral action, grip monitoring), then the
same number of bare ``mj_step`` calls on a copy of the same compiled model and state. One core.

Writes ``benchmarks/results/plant.json``. Floor: real-time factor >= 30.
"""

from __future__ import annotations

import copy
import time

import mujoco

from bodyimage.sim import Plant
from bodyimage.sim.oracle import Oracle
from common import pin_one_core, write_result

SIM_SECONDS = 20.0
REPEATS = 3
FLOOR_RTF = 30.0


def main() -> None:
    pin_one_core()
    plant = Plant(0, wheel="mounted")
    plant.initial_posture()
    grips = Oracle(plant).grip_state()
    steps = int(round(SIM_SECONDS / plant.timestep))
    plant_times, bare_times = [], []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        plant.step(SIM_SECONDS)
        plant_times.append(time.perf_counter() - t0)
        model, data = (copy.copy(x) for x in plant.physics)
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        bare_times.append(time.perf_counter() - t0)
    t_plant, t_bare = min(plant_times), min(bare_times)
    result = {
        "sim_seconds": SIM_SECONDS,
        "timestep_s": plant.timestep,
        "steps": steps,
        "wheel": "mounted",
        "gripping": {side: bool(g["gripping"]) for side, g in grips.items()},
        "plant_wall_s": t_plant,
        "bare_mj_step_wall_s": t_bare,
        "real_time_factor": SIM_SECONDS / t_plant,
        "bare_real_time_factor": SIM_SECONDS / t_bare,
        "us_per_step_plant": 1e6 * t_plant / steps,
        "us_per_step_bare": 1e6 * t_bare / steps,
        "plant_cost_vs_bare": t_plant / t_bare,
        "floor_real_time_factor": FLOOR_RTF,
        "meets_floor": SIM_SECONDS / t_plant >= FLOOR_RTF,
        "repeats": REPEATS,
    }
    print(
        f"plant: {result['real_time_factor']:.1f}x real time "
        f"({result['us_per_step_plant']:.1f} us/step); bare mj_step "
        f"{result['bare_real_time_factor']:.1f}x ({result['us_per_step_bare']:.1f} us/step); "
        f"cost {result['plant_cost_vs_bare']:.2f}x bare"
    )
    print(f"wrote {write_result('plant', result)}")


if __name__ == "__main__":
    main()
