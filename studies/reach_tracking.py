"""Issue-27 experiment: the reach task's tracking on Tern, the geometric against the learned
body image (docs/architecture.md, "Tasks", "Reaching").

Per seed: learn on the reach task (``learn --task reach``, 150 postures by default), then track
the moving hand target (``steer --task reach``) with the geometric and with the learned body
image. A seed whose learning folder already holds a metrics.json is not learned again.
Run: python studies/reach_tracking.py [--seeds 1 2 3 4 5] [--postures 150] [--jobs 2]
Writes benchmarks/results/reach_tracking.json (per seed, and the paired learned − geometric
differences) and each run's folder under benchmarks/results/reach_tracking/.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from common import RESULTS, write_result

CACHE = RESULTS / "cache"
ROBOT = Path(__file__).resolve().parents[1] / "tests" / "data" / "other_robot" / "other.toml"
FIGURES = ("median", "rms", "max")


def one(args: tuple[int, int]) -> dict:
    """Learn on seed ``seed`` (unless done) and track with both body images; their metrics."""
    seed, postures = args
    import torch

    torch.set_num_threads(1)
    from bodyimage.experiments.learning import LearningConfig, LearningRun
    from bodyimage.experiments.reaching import ReachingConfig, reach_and_record
    from bodyimage.io import json_loads
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.body_image import BodyImage
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    robot = RobotModel.from_file(ROBOT)
    folder = RESULTS / "reach_tracking" / f"seed{seed}"
    learned = folder / "learn"
    if (learned / "metrics.json").is_file():
        learning = json_loads((learned / "metrics.json").read_bytes())
    else:
        config = LearningConfig(postures=postures)
        run = LearningRun(seed, learned, config, cache_dir=CACHE, robot=robot, task="reach")
        learning = run.run().to_json()
    images = {
        "geometric": pretrain(robot, PretrainConfig.for_robot(robot), CACHE)[0],
        "learned": BodyImage.load(learned, robot),
    }
    out = {"learning": {k: learning[k] for k in ("geometric", "final")}}
    for which, image in images.items():
        name = "geometric" if which == "geometric" else str(learned)
        result, _ = reach_and_record(seed, image, name, ReachingConfig(), folder / which)
        out[which] = result.to_json()
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--postures", type=int, default=150)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    from bodyimage.experiments.statistics import paired_difference

    with ProcessPoolExecutor(args.jobs) as pool:
        done = pool.map(one, [(s, args.postures) for s in args.seeds])
        runs = dict(zip(args.seeds, done, strict=True))
    per_seed = {
        str(seed): {
            which: {f: round(run[which]["hand_error_mm"][f], 2) for f in FIGURES}
            for which in ("geometric", "learned")
        }
        for seed, run in runs.items()
    }
    summary = {
        f"hand_error_mm_{f}": {
            "geometric": [per_seed[str(s)]["geometric"][f] for s in args.seeds],
            "learned": [per_seed[str(s)]["learned"][f] for s in args.seeds],
            "learned_minus_geometric": paired_difference(
                [per_seed[str(s)]["geometric"][f] for s in args.seeds],
                [per_seed[str(s)]["learned"][f] for s in args.seeds],
            ),
        }
        for f in FIGURES
    }
    # The learning run's own evaluation (settled postures), before and after, mm.
    summary["learning_hand_error_mm_median"] = {
        str(s): {k: runs[s]["learning"][k]["hand_error_mm_median"] for k in ("geometric", "final")}
        for s in args.seeds
    }
    settings = {"seeds": args.seeds, "postures": args.postures, "robot": "tern"}
    print(write_result("reach_tracking", {"settings": settings, "summary": summary, "runs": runs}))
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
