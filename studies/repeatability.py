"""Does one robot give one answer? Five learning runs per robot that differ only in when they
stop to evaluate themselves and in the replay's random draws.

Each run is the default 300-posture learning run of its seed (``--method``: the default
settings, ``paper`` or ``closed-loop``, as the sweep's conditions), with ``postures_per_round``
and ``replay_seed`` from :data:`SCHEDULES`: the same robot, the same targets in the same order,
the same vision. Reported per seed: each run's final hand error (the learning run's own
evaluation, median mm), the largest over the smallest (floor: ≤ 1.25 on each robot), and the
same for the final image on one freshly built robot (``learning_budget.measure``).

Run: python studies/repeatability.py [--seeds ...] [--method closed-loop] [--jobs 2]
Resumable: each finished run is kept in benchmarks/results/repeatability_<method>/.
Writes benchmarks/results/repeatability_<method>.json.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from common import RESULTS, write_result

#: (postures between evaluations, replay seed offset) of the five runs of a seed.
SCHEDULES = ((25, 0), (30, 1), (50, 2), (60, 3), (100, 4))
FLOOR_RATIO = 1.25
#: Five seeds this repository had not used before, drawn at random (Python's random.Random(25)
#: over 100000-999999).
SEEDS = (116083, 495273, 905816, 984418, 984512)


def one(job: tuple[int, int, int, str, str]) -> dict:
    seed, per_round, replay, method, cache = job
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(1)
    from dataclasses import replace

    from learning_budget import measure

    from bodyimage.experiments.demo import demo_configs
    from bodyimage.experiments.learning import LearningRun
    from bodyimage.experiments.sweep import CONDITIONS
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.body_image import BodyImage

    config, _ = demo_configs(False)
    if method != "default":
        config = replace(config, **CONDITIONS[method].learning)
    config = replace(config, postures_per_round=per_round, replay_seed=seed + replay)
    folder = RESULTS / f"repeatability_{method}" / f"seed{seed}_every{per_round}"
    robot = RobotModel()
    run = LearningRun(seed, folder, config, cache_dir=Path(cache), robot=robot)
    if (folder / "metrics.json").is_file() and (folder / "fresh.json").is_file():
        return json.loads((folder / "fresh.json").read_text())
    result = run.run(resume=(folder / "checkpoint").exists())
    fresh = measure(run, BodyImage.load(folder, robot), config.closed_loop)
    record = {
        "seed": seed,
        "postures_per_round": per_round,
        "replay_seed": seed + replay,
        "final_hand_error_mm": result.final.hand_error_mm_median,
        "geometric_hand_error_mm": result.geometric.hand_error_mm_median,
        "fresh_robot": fresh,
    }
    (folder / "fresh.json").write_text(json.dumps(record))
    return record


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    ap.add_argument("--method", default="default", help="default, or a sweep condition's name")
    ap.add_argument("--runs", type=int, default=len(SCHEDULES), help="runs per seed (≤ 5)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cache", default=str(Path.home() / ".cache" / "bodyimage"))
    args = ap.parse_args()
    jobs = [
        (seed, per_round, replay, args.method, args.cache)
        for seed in args.seeds
        for per_round, replay in SCHEDULES[: args.runs]
    ]
    with ProcessPoolExecutor(args.jobs) as pool:
        records = list(pool.map(one, jobs))
    table = {}
    for seed in args.seeds:
        rows = [r for r in records if r["seed"] == seed]
        own = [r["final_hand_error_mm"] for r in rows]
        fresh = [r["fresh_robot"]["hand_error_mm_median"] for r in rows]
        table[str(seed)] = {
            "runs": rows,
            "final_hand_error_mm": own,
            "ratio_largest_to_smallest": max(own) / min(own),
            "fresh_robot_hand_error_mm": fresh,
            "fresh_robot_ratio": max(fresh) / min(fresh),
        }
        print(
            f"seed {seed}: final {[round(x, 2) for x in own]} ratio {max(own) / min(own):.2f}; "
            f"fresh robot {[round(x, 2) for x in fresh]} ratio {max(fresh) / min(fresh):.2f}"
        )
    ratios = [t["ratio_largest_to_smallest"] for t in table.values()]
    result = {
        "method": args.method,
        "schedules": [list(s) for s in SCHEDULES[: args.runs]],
        "seeds": table,
        "floor_ratio": FLOOR_RATIO,
        "robots_within_floor": sum(r <= FLOOR_RATIO for r in ratios),
    }
    print(f"wrote {write_result(f'repeatability_{args.method}', result)}")


if __name__ == "__main__":
    main()
