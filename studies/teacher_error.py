"""The teacher's own hand error on a sweep's robots, by re-running their learning runs.

A sweep's learning runs written before learning recorded the teacher's hand error
(``teacher_hand_error_mm`` in metrics.json) lack it. The runs are deterministic, so this script
runs the learning of each robot of a sweep folder's condition again, with the sweep's settings,
and reports per robot: the teacher's hand error (median over the used estimates, mm; truth),
the learned hand error, and whether the re-run's final hand error equals the sweep's record
(it must: the same seed gives the same run). The learned hand error over the teacher's is the
issue's floor (≤ 1.5, and ≤ 5 mm).

Run: python studies/teacher_error.py SWEEP_FOLDER [--condition paper] [--jobs 2]
Writes benchmarks/results/teacher_error.json (runs kept in benchmarks/results/teacher_error/).
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from common import RESULTS, write_result


def one(job: tuple[int, float, int, str, str]) -> dict:
    seed, severity, postures, condition, cache = job
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(1)
    from dataclasses import replace

    from bodyimage.experiments.demo import demo_configs
    from bodyimage.experiments.learning import LearningRun
    from bodyimage.experiments.sweep import CONDITIONS

    config, _ = demo_configs(False, severity)
    config = replace(config, postures=postures, **CONDITIONS[condition].learning)
    folder = RESULTS / "teacher_error" / f"{condition}_severity{severity:g}_seed{seed}"
    metrics = folder / "metrics.json"
    if metrics.is_file():
        return json.loads(metrics.read_text())
    return LearningRun(seed, folder, config, cache_dir=Path(cache)).run().to_json()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", type=Path)
    ap.add_argument("--condition", default="paper")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cache", default=str(Path.home() / ".cache" / "bodyimage"))
    args = ap.parse_args()
    cells = sorted((args.sweep / "cells").glob(f"{args.condition}_severity*_seed*.json"))
    records = [json.loads(p.read_text()) for p in cells]
    records = [r for r in records if r.get("status") == "ok"]
    jobs = [
        (r["seed"], r["severity"], r["settings"]["postures"], args.condition, args.cache)
        for r in records
    ]
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(one, jobs))
    rows = []
    for record, run in zip(records, runs, strict=True):
        teacher = run["teacher_hand_error_mm"]["median"]
        learned = run["final"]["hand_error_mm_median"]
        rows.append({
            "seed": record["seed"],
            "severity": record["severity"],
            "teacher_hand_error_mm": teacher,
            "learned_hand_error_mm": learned,
            "learned_over_teacher": learned / teacher,
            "same_as_sweep": learned == record["learned"]["hand_error_mm"],
        })  # fmt: skip
        print(rows[-1])
    import numpy as np

    def median(key: str) -> float:
        return float(np.median([r[key] for r in rows]))

    result = {
        "sweep": str(args.sweep),
        "condition": args.condition,
        "robots": rows,
        "median_teacher_hand_error_mm": median("teacher_hand_error_mm"),
        "median_learned_hand_error_mm": median("learned_hand_error_mm"),
        "median_learned_over_teacher": median("learned_over_teacher"),
        "all_same_as_sweep": all(r["same_as_sweep"] for r in rows),
    }
    print(f"wrote {write_result('teacher_error', result)}")


if __name__ == "__main__":
    main()
