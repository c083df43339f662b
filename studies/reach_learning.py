"""Learning on the reach task on a robot that is not Kengoro: the geometric and the learned body
image's hand error, seed by seed (docs/architecture.md, "Tasks").

For each seed, a learning run of ``--postures`` on the reach task of the robot of ``--robot``
(default the second test robot, Tern: one arm, a two-joint girdle, ten muscles), through the
same ``LearningRun`` as ``bodyimage learn --task reach``. Reported per seed: the geometric and the
learned image's hand error on the seed's evaluation postures (median, mm, measured with the
truth), the true joint error split, the teacher's hand error and the calibration error; and over
the seeds how many the learned image beats the geometric one on.

Run: python studies/reach_learning.py [--seeds 1,2,3,4,5] [--postures 150]
     [--robot tests/data/other_robot/other.toml] [--name reach_learning]
Writes benchmarks/results/<name>.json.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from common import write_result

os.environ.setdefault("MUJOCO_GL", "egl")
TERN = Path(__file__).resolve().parents[1] / "tests" / "data" / "other_robot" / "other.toml"


def one_seed(robot, seed: int, postures: int, cache: Path) -> dict:
    """One learning run on the reach task; its metrics' headline numbers."""
    from bodyimage.experiments.learning import LearningConfig, LearningRun

    config = LearningConfig(postures=postures, postures_per_round=max(postures // 6, 1))
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        result = LearningRun(seed, out, config, cache_dir=cache, robot=robot, task="reach").run()
        metrics = result.to_json()
    calibration = np.array(list(metrics["calibration_error_deg"].values()))
    return {
        "seed": seed,
        "geometric": metrics["geometric"],
        "learned": metrics["final"],
        "teacher_hand_error_mm_median": metrics["teacher_hand_error_mm"]["median"],
        "accepted": metrics["teacher_screening"]["accepted"],
        "calibration_error_deg_rms": float(np.sqrt(np.mean(calibration**2))),
        "seconds": time.perf_counter() - start,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1,2,3,4,5")
    parser.add_argument("--postures", type=int, default=150)
    parser.add_argument("--robot", type=Path, default=TERN)
    parser.add_argument("--name", default="reach_learning")
    args = parser.parse_args()
    from bodyimage.caches import pretraining_cache_dir
    from bodyimage.robot.model import RobotModel

    robot = RobotModel.from_file(args.robot)
    rows = []
    for seed in (int(s) for s in args.seeds.split(",")):
        rows.append(one_seed(robot, seed, args.postures, pretraining_cache_dir()))
        row = rows[-1]
        print(
            f"seed {seed}: geometric {row['geometric']['hand_error_mm_median']:.1f} mm -> "
            f"learned {row['learned']['hand_error_mm_median']:.1f} mm "
            f"(teacher {row['teacher_hand_error_mm_median']:.1f} mm)",
            flush=True,
        )
    better = sum(
        r["learned"]["hand_error_mm_median"] < r["geometric"]["hand_error_mm_median"] for r in rows
    )
    summary = {
        "robot": robot.name,
        "postures": args.postures,
        "seeds": rows,
        "learned_below_geometric": f"{better} of {len(rows)}",
        "geometric_mm_median": float(
            np.median([r["geometric"]["hand_error_mm_median"] for r in rows])
        ),
        "learned_mm_median": float(np.median([r["learned"]["hand_error_mm_median"] for r in rows])),
    }
    print(f"learned below geometric on {summary['learned_below_geometric']} seeds")
    print(write_result(args.name, summary))


if __name__ == "__main__":
    main()
