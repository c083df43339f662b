"""Issue-6 experiment: online learning on seeds 0-4, object-relative vs camera-relative.

Modes: ``object`` (the method), ``camera`` (camera-relative teacher data) and
``object-no-servo`` (the method without the servo-offset calibration, an ablation).
Run: python studies/learning_experiment.py [--seeds 0 1 2 3 4] [--modes ...] [--jobs 2]
Writes benchmarks/results/learning.json and each run's folder under benchmarks/results/learning/.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

from common import RESULTS, write_result

CACHE = RESULTS / "cache"
MODES = ("object", "camera", "object-no-servo")


def one(args: tuple[int, str]) -> dict:
    seed, mode = args
    import torch

    torch.set_num_threads(1)
    from bodyimage.experiments.learning import LearningConfig, LearningRun

    out = RESULTS / "learning" / f"seed{seed}_{mode}"
    config = LearningConfig(
        relative_to="camera" if mode == "camera" else "object",
        servo_calibration=mode != "object-no-servo",
    )
    return LearningRun(seed, out, config, cache_dir=CACHE).run(resume=True).to_json()


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument(
        "--modes", nargs="+", default=["object", "camera"], choices=MODES, metavar="MODE"
    )
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    pretrain(RobotModel(), PretrainConfig(), CACHE)  # once, before the workers share the cache
    jobs = [(s, m) for m in args.modes for s in args.seeds]
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(one, jobs))
    table = {}
    for (seed, mode), m in zip(jobs, runs, strict=True):
        geo, fin = m["geometric"]["hand_error_mm_median"], m["final"]["hand_error_mm_median"]
        table.setdefault(mode, {})[str(seed)] = {
            "geometric_hand_error_mm": geo,
            "final_hand_error_mm": fin,
            "reduction_percent": 100.0 * (1.0 - fin / geo),
            "geometric_joint_error_deg": m["geometric"]["joint_error_deg_rms"],
            "final_joint_error_deg": m["final"]["joint_error_deg_rms"],
            "curve_mm": [r["hand_error_mm_median"] for r in m["rounds"]],
        }
    previous = RESULTS / "learning.json"
    if previous.is_file():  # keep the modes of earlier invocations
        old = json.loads(previous.read_text()).get("runs", {})
        table = {**{k: v for k, v in old.items() if k not in table}, **table}
    print(write_result("learning", {"postures": runs[0]["postures"], "runs": table}))
    print(json.dumps(table, indent=1))


if __name__ == "__main__":
    main()
