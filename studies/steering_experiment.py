"""Issue-7 experiment: steering on seeds 0-4 with the geometric and the learned body image.

Needs the learned body images of studies/learning_experiment.py (object-relative runs).
Run: python studies/steering_experiment.py [--seeds 0 1 2 3 4] [--jobs 2]
Writes benchmarks/results/steering.json (amplitude 10 deg before and after learning, and 30 deg
after learning) and each run's metrics and plot under benchmarks/results/steering/.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

from common import RESULTS, write_result

CACHE = RESULTS / "cache"


def one(args: tuple[int, str, float]) -> dict:
    seed, which, amplitude = args
    import torch

    torch.set_num_threads(1)
    from bodyimage.experiments.demo import steer_and_record
    from bodyimage.experiments.steering import SteeringConfig
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.body_image import BodyImage
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    robot = RobotModel()
    if which == "geometric":
        image = pretrain(robot, PretrainConfig(), CACHE)[0]
    else:
        image = BodyImage.load(RESULTS / "learning" / f"seed{seed}_object", robot)
    out = RESULTS / "steering" / f"seed{seed}_{which}_{amplitude:g}deg"
    result, _ = steer_and_record(
        seed, image, which, SteeringConfig(amplitude_deg=amplitude), out, None
    )
    return result.to_json()  # as its metrics.json, for the table


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    jobs = [
        (s, w, a)
        for s in args.seeds
        for w, a in (("geometric", 10.0), ("learned", 10.0), ("learned", 30.0))
    ]
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(one, jobs))
    table: dict = {}
    for (seed, which, amp), m in zip(jobs, runs, strict=True):
        table.setdefault(f"{which}_{amp:g}deg", {})[str(seed)] = m
    summary = {}
    for key, per_seed in table.items():
        ms = list(per_seed.values())
        summary[key] = {
            "grip_lost_seeds": [m["seed"] for m in ms if m["grip_lost"]],
            "wheel_angle_max_deg": [round(m["wheel_angle_max_deg"], 2) for m in ms],
            "wheel_angle_min_deg": [round(m["wheel_angle_min_deg"], 2) for m in ms],
            "tracking_rms_deg": [m["tracking_rms_deg"] for m in ms],
            "tension_min_N": [round(m["tension_min_N"], 1) for m in ms],
            "tension_max_N": [round(m["tension_max_N"], 1) for m in ms],
            "grip_peak_force_N": [m["grip_peak_force_N"] for m in ms],
        }
    print(write_result("steering", {"summary": summary, "runs": table}))
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
