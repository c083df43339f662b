"""Would averaging the body image's weights make one robot's runs agree? A probe, not a setting.

Two runs per seed that differ only in how often they evaluate themselves (every 25 postures,
the default, and every 30: the yardstick of ``studies/fault_injection.py``) end with body
images several mm apart. Each run here records the body image after every network update
(``LearningRun(after_update=...)``; the runs are the default ones, unchanged); afterwards the
final image and the averages of the last K updates' weights (Polyak averaging) are evaluated on
one freshly built robot of the seed (the seed's evaluation postures; hand error, median, mm).
Reported per seed and K: both runs' errors and their gap; summed up: the mean gap and the mean
error over the runs.

Run: python studies/weight_averaging.py [--seeds 0 1 2 3 4] [--k 10 33] [--jobs 2]
A run whose snapshots are saved in benchmarks/results/weight_averaging/ is not run again. Writes
benchmarks/results/weight_averaging.json.
"""

from __future__ import annotations

import argparse
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from common import RESULTS, write_result

FOLDER = RESULTS / "weight_averaging"
CACHE = RESULTS / "cache"
MODES = {"every-25": 25, "every-30": 30}


def record(job: tuple[int, str]) -> str:
    """One default learning run with its weights after every update saved; the folder."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(1)
    from bodyimage.experiments.learning import LearningConfig, LearningRun

    seed, mode = job
    out = FOLDER / f"seed{seed}_{mode}"
    if (out / "snapshots.pt").exists():
        return str(out)
    snapshots = []
    config = LearningConfig(postures_per_round=MODES[mode])
    LearningRun(
        seed,
        out,
        config,
        cache_dir=CACHE,
        after_update=lambda image, report: snapshots.append(image.state_dict()),
    ).run()
    torch.save(snapshots, out / "snapshots.pt")
    return str(out)


def averaged(folder, robot, k: int):
    """The run's final body image with each parameter the mean of its last ``k`` values."""
    import torch

    from bodyimage.selfimage.body_image import BodyImage

    snapshots = torch.load(folder / "snapshots.pt")
    image = BodyImage.load(folder, robot)  # its servo offsets and normalisation
    for group, net in image.networks.items():
        state = net.state_dict()  # the buffers (normalisation) as they are
        for name, _ in net.named_parameters():
            state[name] = torch.stack([s[f"{group}.{name}"] for s in snapshots[-k:]]).mean(dim=0)
        net.load_state_dict(state)
    image.mark_changed()
    return image


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--k", type=int, nargs="+", default=[10, 33])
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    from bodyimage.experiments.learning import LearningRun
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    robot = RobotModel()
    pretrain(robot, PretrainConfig.for_robot(robot), CACHE)
    jobs = [(s, m) for s in args.seeds for m in MODES]
    with ProcessPoolExecutor(args.jobs) as pool:
        list(pool.map(record, jobs))
    ks = [1, *args.k]
    table: dict = {}
    for seed in args.seeds:
        run = LearningRun(seed, FOLDER / "eval", cache_dir=CACHE)
        targets, thetas = run.evaluation_set()
        row: dict = {}
        for k in ks:
            errors = {}
            for mode in MODES:
                image = averaged(FOLDER / f"seed{seed}_{mode}", robot, k)
                plant = run.new_plant()
                errors[mode] = run.evaluate(plant, image, targets, thetas)["hand_error_mm_median"]
                plant.close()
            a, b = errors.values()
            row[f"last_{k}"] = {**errors, "gap_mm": abs(a - b)}
        table[str(seed)] = row
        print(seed, {k: {m: round(x, 2) for m, x in v.items()} for k, v in row.items()}, flush=True)
    summary = {
        f"last_{k}": {
            "mean_gap_mm": float(np.mean([table[s][f"last_{k}"]["gap_mm"] for s in table])),
            "mean_hand_error_mm": float(
                np.mean([table[s][f"last_{k}"][m] for s in table for m in MODES])
            ),
        }
        for k in ks
    }
    print(summary)
    print(f"wrote {write_result('weight_averaging', {'seeds': table, 'summary': summary})}")


if __name__ == "__main__":
    main()
