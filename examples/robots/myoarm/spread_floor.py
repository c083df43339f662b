"""Learning on MyoArm with and without the floor on the whitening's spread (the 0.5 mm of
``selfimage.network.LENGTH_SPREAD_FLOOR``): paired over seeds, the learned hand error.

For each seed, two learning runs of ``--postures`` on the reach task (``bodyimage learn --task
reach``'s ``LearningRun``), one pretrained with ``length_spread_floor=0`` (whitening to unit
spread in every direction, as before the floor), one with the default; the geometric and the
learned body image's hand error (median, mm, measured with the truth), and over the seeds the
paired difference (median, bootstrap 95 % interval, Wilcoxon signed-rank p).

Run: python examples/robots/myoarm/spread_floor.py [--seeds 0,1,...,9] [--postures 300]
     [--json PATH]   (after write_model.py; minutes per run)
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
HERE = Path(__file__).resolve().parent


def hand_errors(robot, seed: int, postures: int, floor: float | None, cache: Path) -> tuple:
    """(geometric, learned) median hand error (mm) of one learning run; ``floor`` None: the
    default."""
    from bodyimage.experiments.learning import LearningConfig, LearningRun
    from bodyimage.selfimage import PretrainConfig

    extra = {} if floor is None else {"length_spread_floor": floor}
    config = LearningConfig(postures=postures, postures_per_round=max(postures // 6, 1))
    pretraining = PretrainConfig.for_robot(robot, **extra)
    with tempfile.TemporaryDirectory() as out:
        run = LearningRun(
            seed, out, config, cache_dir=cache, robot=robot, task="reach",
            pretrain_config=pretraining,
        )  # fmt: skip
        metrics = run.run().to_json()
    return metrics["geometric"]["hand_error_mm_median"], metrics["final"]["hand_error_mm_median"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", type=Path, default=HERE / "myoarm.toml")
    parser.add_argument("--seeds", default="0,1,2,3,4,5,6,7,8,9")
    parser.add_argument("--postures", type=int, default=300)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    from scipy.stats import wilcoxon

    from bodyimage.caches import pretraining_cache_dir
    from bodyimage.robot.model import RobotModel

    robot = RobotModel.from_file(args.robot)
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = []
    for seed in seeds:
        without = hand_errors(robot, seed, args.postures, 0.0, pretraining_cache_dir())
        with_floor = hand_errors(robot, seed, args.postures, None, pretraining_cache_dir())
        rows.append({"seed": seed, "without": without, "with": with_floor})
        print(f"seed {seed}: learned {without[1]:.1f} mm without the floor, "
              f"{with_floor[1]:.1f} mm with it", flush=True)  # fmt: skip
    d = np.array([r["with"][1] - r["without"][1] for r in rows])
    rng = np.random.default_rng(0)
    boot = [np.median(rng.choice(d, len(d))) for _ in range(10_000)]
    summary = {
        "robot": robot.name, "postures": args.postures, "seeds": rows,
        "paired_learned_difference_mm": {
            "median": float(np.median(d)),
            "bootstrap_95": [float(x) for x in np.percentile(boot, [2.5, 97.5])],
            "better": int((d < 0).sum()),
            "wilcoxon_p": float(wilcoxon(d).pvalue) if len(d) > 1 else None,
        },
    }  # fmt: skip
    print(json.dumps(summary["paired_learned_difference_mm"]))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2) + "\n")


if __name__ == "__main__":
    main()
