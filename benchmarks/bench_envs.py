"""Real-time factor of the Gymnasium environments under random actions, without the image.

Random actions from a seeded action space, episodes restarted when they end; the factor is
simulated time over the wall-clock time of the steps (resets, which build a robot and run its
initial posture, are timed apart). For comparison across machine loads, the plant alone holding
its commands is timed in the same run (``plant_holding_real_time_factor``). One core. Writes
benchmarks/results/bench_envs.json (``--integrator NAME``: the plants built with another MuJoCo
integrator, as ``studies/chatter_probe.py`` does; then bench_envs_<name>.json).
"""

from __future__ import annotations

import argparse
import os
import time

from common import pin_one_core, write_result


def rollout(env_id: str, steps: int) -> dict:
    import gymnasium as gym

    import bodyimage.envs  # noqa: F401  (registers the environments)

    env = gym.make(env_id)
    env.action_space.seed(0)
    dt = env.unwrapped.control_dt
    step_time = reset_time = 0.0
    resets = 0
    t = time.perf_counter()
    env.reset(seed=0)
    reset_time += time.perf_counter() - t
    resets += 1
    for _ in range(steps):
        action = env.action_space.sample()
        t = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        step_time += time.perf_counter() - t
        if terminated or truncated:
            t = time.perf_counter()
            env.reset()
            reset_time += time.perf_counter() - t
            resets += 1
    # The plant alone at the same time, holding its commands (the machine's speed now).
    env.reset(seed=0)
    t = time.perf_counter()
    env.unwrapped.plant.step(2.0)
    plant_factor = 2.0 / (time.perf_counter() - t)
    env.close()
    return {
        "plant_holding_real_time_factor": plant_factor,
        "steps": steps,
        "control_dt_s": dt,
        "step_wall_s": step_time,
        "real_time_factor": steps * dt / step_time,
        "step_ms": 1000.0 * step_time / steps,
        "resets": resets,
        "reset_s_mean": reset_time / resets,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--integrator", default=None, help="default: the plant's own")
    args = ap.parse_args()
    if args.integrator:
        from common import use_integrator

        use_integrator(args.integrator)
    pin_one_core()
    steps = int(os.environ.get("BENCH_ENV_STEPS", "1000"))
    results = {
        env_id: rollout(env_id, steps) for env_id in ("bodyimage/Steering-v0", "bodyimage/Reach-v0")
    }
    for env_id, r in results.items():
        print(
            f"{env_id}: {r['real_time_factor']:.1f}x real time ({r['step_ms']:.2f} ms a "
            f"{1000 * r['control_dt_s']:.0f} ms step), {r['resets']} resets of "
            f"{r['reset_s_mean']:.2f} s; the plant alone {r['plant_holding_real_time_factor']:.1f}x"
        )
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    name = "bench_envs" if not args.integrator else f"bench_envs_{args.integrator}"
    path = write_result(name, {"load_average_1min": load, "environments": results})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
