"""Identify the hands' squeeze from the paper's observation: with the geometric body image a hand
comes off soon after the start, with the learned one the robot turns the wheel.

The squeeze is the finger motors' current limit, an operator's setting the paper does not report
(``sim/squeeze.py``). Over squeeze × severity, on identification robots never used for evaluation,
each robot is steered through the ±10° protocol with the geometric body image and, with
``--learned``, with the body image it learned in the default 300-posture run (learned once per
robot and severity, at the default squeeze: the wheel is removed while learning, so the squeeze
only acts in the initial posture). Per cell: the share of robots that lost the wheel (Wilson 95 %
interval, over the robots whose hands held through the set-up: a hand off in the initial
posture, before any body image acts, is counted apart) and when the first hand came off. The
identified squeeze is the largest at which the geometric body image loses the wheel on at least
80 % of the robots at the default severity (the paper's observation); the squeezes whose Wilson
interval contains 80 % are reported beside it.

Run: python studies/identify_grasp.py [--seeds ...] [--squeezes 8 10 12 15 20 25 30]
     [--severities 0.5 1 2] [--learned] [--jobs 2]
Resumable: each finished cell is kept in benchmarks/results/identify_grasp/.
Writes benchmarks/results/identify_grasp.json and identify_grasp.png, and copies the figure to
docs/ (README, the site) and to the package (the demo's report; tests/test_demo.py checks the
copies are equal).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from common import RESULTS, write_result

#: Identification robots: random.Random(26).sample(range(100000, 1000000), 10), sorted; never
#: used for evaluation.
SEEDS = (159514, 234083, 312601, 315124, 553464, 670440, 729939, 791522, 883591, 914039)
FOLDER = RESULTS / "identify_grasp"
ROOT = Path(__file__).resolve().parents[1]
#: Where else the phase diagram is shown: the docs (README, site) and the demo's report.
FIGURE_COPIES = (
    ROOT / "docs" / "identify_grasp.png",
    ROOT / "src" / "bodyimage" / "report" / "assets" / "identify_grasp.png",
)
SHARE = 0.8  # the paper: the hands come off (we ask it of 80 % of robots)


def _steer(job: tuple) -> dict:
    seed, severity, squeeze, which, cache = job
    out = FOLDER / "cells" / f"{which}_severity{severity:g}_squeeze{squeeze:g}_seed{seed}.json"
    if out.is_file():
        return json.loads(out.read_text())
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(1)
    from dataclasses import replace

    from bodyimage.experiments.demo import demo_configs
    from bodyimage.experiments.steering import run_steering
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.body_image import BodyImage
    from bodyimage.selfimage.pretrain import pretrain

    robot = RobotModel()
    learning, steering = demo_configs(False, severity)
    if which == "geometric":
        image, _ = pretrain(robot, cache_dir=Path(cache))
    else:
        folder = FOLDER / "learning" / f"severity{severity:g}_seed{seed}"
        if not (folder / "metrics.json").is_file():
            from bodyimage.experiments.learning import LearningRun

            LearningRun(seed, folder, learning, cache_dir=Path(cache), robot=robot).run(
                resume=(folder / "checkpoint").exists()
            )
        image = BodyImage.load(folder, robot)
    result, _ = run_steering(seed, image, replace(steering, grip_squeeze=squeeze), which)
    lost = result.grip_lost
    record = {
        "seed": seed,
        "severity": severity,
        "squeeze_N": squeeze,
        "body_image": which,
        "lost": result.lost_during_protocol,
        "lost_in_setup": lost is not None and lost.in_setup,
        "lost_at_s": None if lost is None else lost.at_s,
        "peak_opening_pull_N": result.peak_opening_pull,
        "wheel_min_deg": result.wheel_angle_min_deg,
        "wheel_max_deg": result.wheel_angle_max_deg,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record))
    return record


def _learn(job: tuple) -> None:
    """The learned body image of one robot and severity (the first squeeze's steering)."""
    seed, severity, squeezes, cache = job
    _steer((seed, severity, squeezes[0], "learned", cache))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    ap.add_argument("--squeezes", type=float, nargs="+", default=[8, 10, 12, 15, 20, 25, 30])
    ap.add_argument("--severities", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    ap.add_argument("--learned", action="store_true", help="also the learned body images")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cache", default=str(Path.home() / ".cache" / "bodyimage"))
    args = ap.parse_args()
    from bodyimage.experiments.statistics import wilson_interval

    kinds = ["geometric"] + (["learned"] if args.learned else [])
    with ProcessPoolExecutor(args.jobs) as pool:
        if args.learned:  # learning first (one run per robot), then every steering run
            learn = [(s, v, args.squeezes, args.cache) for v in args.severities for s in args.seeds]
            list(pool.map(_learn, learn))
        jobs = [
            (seed, severity, squeeze, which, args.cache)
            for which in kinds
            for severity in args.severities
            for squeeze in args.squeezes
            for seed in args.seeds
        ]
        records = list(pool.map(_steer, jobs))
    cells = {}
    for which in kinds:
        for severity in args.severities:
            for squeeze in args.squeezes:
                rows = [
                    r
                    for r in records
                    if r["body_image"] == which
                    and r["severity"] == severity
                    and r["squeeze_N"] == squeeze
                ]
                lost = [r for r in rows if r["lost"]]
                times = sorted(r["lost_at_s"] for r in lost)
                # A hand off in the set-up, before any body image acted, says nothing of it.
                held = len(rows) - sum(r["lost_in_setup"] for r in rows)
                cells[f"{which}|{severity:g}|{squeeze:g}"] = {
                    "body_image": which,
                    "severity": severity,
                    "squeeze_N": squeeze,
                    "robots": len(rows),
                    "lost_in_setup": len(rows) - held,
                    "robots_held_through_setup": held,
                    "lost": len(lost),
                    "share_lost": len(lost) / held if held else None,
                    "wilson_95": wilson_interval(len(lost), held) if held else None,
                    "first_off_median_s": times[len(times) // 2] if times else None,
                    "first_off_within_2s": sum(t <= 2.0 for t in times),
                }
    default = [c for c in cells.values() if c["body_image"] == "geometric" and c["severity"] == 1]
    meeting = [c["squeeze_N"] for c in default if (c["share_lost"] or 0.0) >= SHARE]
    consistent = [
        c["squeeze_N"]
        for c in default
        if c["wilson_95"] is not None and c["wilson_95"][0] <= SHARE <= c["wilson_95"][1]
    ]
    result = {
        "seeds": args.seeds,
        "squeezes_N": args.squeezes,
        "severities": args.severities,
        "share_required": SHARE,
        "identified_squeeze_N": max(meeting) if meeting else None,
        "consistent_squeezes_N": consistent,
        "cells": cells,
    }
    for c in cells.values():
        print(
            f"{c['body_image']:9s} severity {c['severity']:g} squeeze {c['squeeze_N']:4g} N: "
            f"lost {c['lost']}/{c['robots_held_through_setup']} (lost in the set-up "
            f"{c['lost_in_setup']}), first off (median) {c['first_off_median_s']}"
        )
    print(f"identified squeeze: {result['identified_squeeze_N']} N; consistent: {consistent}")
    plot(result, RESULTS / "identify_grasp.png")
    for copy in FIGURE_COPIES:  # the docs' and the demo report's: the same figure, kept equal
        shutil.copyfile(RESULTS / "identify_grasp.png", copy)
    print(f"wrote {write_result('identify_grasp', result)}")


def plot(result: dict, path: Path) -> None:
    """The phase diagram: share of robots losing the wheel over squeeze × severity, one panel per
    body image, the identified squeeze marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    kinds = [
        k
        for k in ("geometric", "learned")
        if any(c["body_image"] == k for c in result["cells"].values())
    ]
    sq, sev = result["squeezes_N"], result["severities"]
    fig, axes = plt.subplots(1, len(kinds), figsize=(5.4 * len(kinds), 3.8), squeeze=False)
    for ax, which in zip(axes[0], kinds, strict=True):
        grid = np.array(
            [
                [result["cells"][f"{which}|{v:g}|{s:g}"]["share_lost"] or 0.0 for s in sq]
                for v in sev
            ]
        )
        im = ax.imshow(grid, origin="lower", vmin=0, vmax=1, cmap="Reds", aspect="auto")
        ax.set_xticks(range(len(sq)), [f"{s:g}" for s in sq])
        ax.set_yticks(range(len(sev)), [f"{v:g}" for v in sev])
        ax.set_xlabel("squeeze (N)")
        ax.set_ylabel("severity")
        ax.set_title(f"{which} body image\nshare of robots that lost the wheel")
        for i in range(len(sev)):
            for j in range(len(sq)):
                ax.text(j, i, f"{grid[i, j]:.0%}", ha="center", va="center", fontsize=8)
        if result["identified_squeeze_N"] is not None:
            ax.axvline(sq.index(result["identified_squeeze_N"]), color="k", ls="--", lw=1)
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


if __name__ == "__main__":
    main()
