"""Identify the default severity from the paper's one observation of the real robot.

The paper (§V): with its geometric body image Kengoro's hand "comes off the handle immediately
after the start" of the ±10° protocol. Here: the geometric body image steers ±10° on robots of a
grid of severities (identification seeds, used for nothing else); the identified severity is the
smallest one on the grid at which at least ``--share`` of the robots lose the wheel after the
start (a robot that loses it during the initial posture does not count as the observation). The
magnitudes of ``sim/deform.py`` are physical estimates; this says how far the real robot was from
its geometric model in their units, and is what ``DEFAULT_SEVERITY`` records.

Run: python studies/identify_severity.py [--severities 0.5 1 1.5 2 3] [--seeds 100 ... 109]
     [--share 0.8] [--workers 2]
Writes benchmarks/results/identify_severity.json.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from common import RESULTS, write_result

CACHE = RESULTS / "cache"


def steer_geometric(args: tuple[float, int]) -> dict:
    severity, seed = args
    import torch

    torch.set_num_threads(1)
    from bodyimage.experiments.steering import SteeringConfig, run_steering
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    image = pretrain(RobotModel(), PretrainConfig(), CACHE)[0]
    r, _ = run_steering(seed, image, SteeringConfig(amplitude_deg=10.0, severity=severity))
    # A hand lost before the protocol's start (t < 0: during the initial posture) is not the
    # paper's observation, whose robot held the wheel until the start.
    lost = r.grip_lost
    return {
        "severity": severity,
        "seed": seed,
        "grip_lost": r.lost_during_protocol,
        "grip_lost_in_setup": lost is not None and lost.in_setup,
        "grip_lost_at_s": None if lost is None else lost.at_s,
        "grip_lost_side": None if lost is None else lost.side,
        "grip_peak_force_N": r.peak_grip_force,
        "grip_peak_opening_pull_N": r.peak_opening_pull,
        "wheel_angle_deg": [r.wheel_angle_min_deg, r.wheel_angle_max_deg],
        "calibration_error_deg_rms": r.calibration_error_rms_deg()[0],
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--severities", type=float, nargs="+", default=[0.5, 1, 1.5, 2, 3])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(100, 110)))
    parser.add_argument("--share", type=float, default=0.8)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [(s, seed) for s in args.severities for seed in args.seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        runs = []
        for r in pool.map(steer_geometric, jobs):
            runs.append(r)
            print(f"severity {r['severity']:g} seed {r['seed']}: lost {r['grip_lost']}", flush=True)
    per = {}
    for sev in args.severities:
        rs = [r for r in runs if r["severity"] == sev]
        per[f"{sev:g}"] = {
            "lost_share": float(np.mean([r["grip_lost"] for r in rs])),
            "lost_in_setup_share": float(np.mean([r["grip_lost_in_setup"] for r in rs])),
            "lost_at_s": [r["grip_lost_at_s"] for r in rs],
            "calibration_error_deg_rms_median": float(
                np.median([r["calibration_error_deg_rms"] for r in rs])
            ),
            "grip_peak_force_N_median": float(np.median([r["grip_peak_force_N"] for r in rs])),
            # Against the 25 N squeeze that a larger pull along the opening direction overcomes.
            "grip_peak_opening_pull_N_median": float(
                np.median([r["grip_peak_opening_pull_N"] for r in rs])
            ),
        }
    identified = next(
        (s for s in args.severities if per[f"{s:g}"]["lost_share"] >= args.share), None
    )
    result = {
        "seeds": args.seeds,
        "share": args.share,
        "identified_severity": identified,
        "per_severity": per,
        "runs": runs,
    }
    print(write_result("identify_severity", result))
    print(json.dumps({"identified_severity": identified, "per_severity": per}, indent=1))


if __name__ == "__main__":
    main()
