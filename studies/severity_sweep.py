"""The paper's experiment over severities and robots: does the geometric body image lose the
wheel, and does the learned one keep it?

Each cell (severity, seed): learn the self-body image online from vision (object-relative, the
paper's method) with the wheel removed; steer ±10° with the geometric body image and with the
learned one. Recorded per cell: the geometric body image's hand and joint error and the learned
one's (evaluation set of the learning run), the calibration error of the initial-posture
procedure (RMS over the muscle-driven joints, from the oracle), for each steering run whether and
when a hand came off, peak grip force, reached wheel angles, tracking RMS and tension range.

Run: python studies/severity_sweep.py [--severities 0 0.5 1 1.5 2] [--seeds 0 ... 9]
     [--postures 300] [--workers 2] [--name severity_sweep]
Cells already in benchmarks/results/<name>/cells/ are kept (the sweep resumes); a failed cell is
recorded with its error. Writes benchmarks/results/<name>.json (every cell and, per severity, the
share of robots that lost the wheel before and after learning) and <name>.png.
"""

from __future__ import annotations

import argparse
import json
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from common import RESULTS, write_result

CACHE = RESULTS / "cache"


def cell_path(name: str, severity: float, seed: int) -> Path:
    return RESULTS / name / "cells" / f"severity{severity:g}_seed{seed}.json"


def _steer_summary(m: dict) -> dict:
    return {
        "grip_lost": m["grip_lost"],
        # Lost before the protocol's start: during the initial posture, which no body image
        # takes part in.
        "grip_lost_in_setup": bool(m["grip_lost"] and m["grip_lost_at_s"] < 0),
        "grip_lost_at_s": m["grip_lost_at_s"],
        "grip_lost_side": m["grip_lost_side"],
        "wheel_angle_min_deg": m["wheel_angle_min_deg"],
        "wheel_angle_max_deg": m["wheel_angle_max_deg"],
        "tracking_rms_deg": m["tracking_rms_deg"],
        "grip_peak_force_N": max(m["grip_peak_force_N"].values()),
        # Against the 25 N squeeze that a larger pull overcomes (absent in cells run before the
        # grip monitor measured it).
        "grip_peak_opening_pull_N": max(m.get("grip_peak_opening_pull_N", {"-": None}).values()),
        "tension_min_N": m["tension_min_N"],
        "tension_max_N": m["tension_max_N"],
    }


def run_cell(args: tuple[str, float, int, int]) -> dict:
    """One (severity, seed) cell; written to its own JSON file."""
    name, severity, seed, postures = args
    import torch

    torch.set_num_threads(1)
    from bodyimage.experiments.learning import LearningConfig, LearningRun
    from bodyimage.experiments.steering import SteeringConfig, run_steering
    from bodyimage.io import atomic_write_json
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.body_image import BodyImage
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    out = {"severity": severity, "seed": seed, "postures": postures}
    try:
        robot = RobotModel()
        geometric = pretrain(robot, PretrainConfig(), CACHE)[0]
        steering = SteeringConfig(amplitude_deg=10.0, severity=severity)
        before, _ = run_steering(seed, geometric, steering)
        folder = RESULTS / name / "learning" / f"severity{severity:g}_seed{seed}"
        learning = LearningRun(
            seed, folder, LearningConfig(postures=postures, severity=severity), cache_dir=CACHE
        ).run()
        learned = BodyImage.load(folder, robot)
        after, _ = run_steering(seed, learned, steering, str(folder))
        calib_rms, calib_max = before.calibration_error_rms_deg(robot)
        out.update(
            calibration_error_deg_rms=calib_rms,
            calibration_error_deg_max=calib_max,
            geometric_hand_error_mm=learning.geometric.hand_error_mm_median,
            geometric_joint_error_deg=learning.geometric.joint_error_deg_rms,
            learned_hand_error_mm=learning.final.hand_error_mm_median,
            learned_joint_error_deg=learning.final.joint_error_deg_rms,
            before=_steer_summary(before.to_json()),
            after=_steer_summary(after.to_json()),
            error=None,
        )
    except Exception as exc:  # noqa: BLE001 - a failed cell is recorded, the sweep goes on
        out["error"] = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}"
    atomic_write_json(cell_path(name, severity, seed), out)
    return out


def summarise(cells: list[dict], severities: list[float]) -> dict:
    summary = {}
    for sev in severities:
        ok = [c for c in cells if c["severity"] == sev and c.get("error") is None]
        if not ok:
            continue

        def lost(c: dict, key: str) -> bool:
            run = c[key]
            return bool(run["grip_lost"] and run["grip_lost_at_s"] >= 0)

        def share(key: str, cs=ok) -> float:
            return float(np.mean([lost(c, key) for c in cs]))

        def med(key: str, cs=ok) -> float:
            return float(np.median([c[key] for c in cs]))

        summary[f"{sev:g}"] = {
            "robots": len(ok),
            "lost_before_share": share("before"),
            "lost_after_share": share("after"),
            "lost_before_seeds": [c["seed"] for c in ok if lost(c, "before")],
            "lost_after_seeds": [c["seed"] for c in ok if lost(c, "after")],
            "lost_in_setup_seeds": [
                c["seed"] for c in ok if c["before"]["grip_lost"] and not lost(c, "before")
            ],
            "calibration_error_deg_rms_median": med("calibration_error_deg_rms"),
            "geometric_hand_error_mm_median": med("geometric_hand_error_mm"),
            "geometric_joint_error_deg_median": med("geometric_joint_error_deg"),
            "learned_hand_error_mm_median": med("learned_hand_error_mm"),
            "peak_opening_pull_N_median": {
                key: float(np.median(pulls))
                if (
                    pulls := [
                        c[key]["grip_peak_opening_pull_N"]
                        for c in ok
                        if c[key].get("grip_peak_opening_pull_N") is not None
                    ]
                )
                else None
                for key in ("before", "after")
            },  # fmt: skip
            "after_wheel_min_deg_max": max(c["after"]["wheel_angle_min_deg"] for c in ok),
            "after_wheel_max_deg_min": min(c["after"]["wheel_angle_max_deg"] for c in ok),
            # None: a robot had no moment with both hands on the wheel.
            "after_tracking_rms_deg_max": None
            if any(c["after"]["tracking_rms_deg"] is None for c in ok)
            else max(c["after"]["tracking_rms_deg"] for c in ok),
            "after_tension_range_N": [
                min(c["after"]["tension_min_N"] for c in ok),
                max(c["after"]["tension_max_N"] for c in ok),
            ],
            "failed_cells": sum(
                1 for c in cells if c["severity"] == sev and c.get("error") is not None
            ),
        }
    return summary


def plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sev = [float(k) for k in summary]
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=120)
    ax.plot(
        sev,
        [100 * v["lost_before_share"] for v in summary.values()],
        "o-",
        label="geometric body image (before learning)",
    )
    ax.plot(
        sev,
        [100 * v["lost_after_share"] for v in summary.values()],
        "s-",
        label="learned body image (after 300 postures)",
    )
    n = max(v["robots"] for v in summary.values())
    ax.set_xlabel("severity (0 = ideal robot, 1 = default: the physical estimates)")
    ax.set_ylabel(f"robots that lose the wheel (%, of {n})")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3)
    ax.legend(loc="center right", fontsize=8)
    ax.set_title("Steering ±10°: a hand comes off the rim after the start")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--severities", type=float, nargs="+", default=[0, 0.5, 1, 1.5, 2])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--postures", type=int, default=300)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--name", default="severity_sweep")
    args = parser.parse_args()
    jobs, cells = [], []
    for sev in args.severities:
        for seed in args.seeds:
            p = cell_path(args.name, sev, seed)
            if p.is_file():
                c = json.loads(p.read_text())
                if c.get("postures") == args.postures and c.get("error") is None:
                    cells.append(c)
                    continue
            jobs.append((args.name, sev, seed, args.postures))
    print(f"{len(cells)} cells kept, {len(jobs)} to run")
    with ProcessPoolExecutor(args.workers) as pool:
        futures = [pool.submit(run_cell, j) for j in jobs]
        for k, f in enumerate(as_completed(futures), 1):
            c = f.result()
            cells.append(c)
            tag = (
                "FAILED"
                if c.get("error")
                else (
                    f"before lost {c['before']['grip_lost']}, after lost {c['after']['grip_lost']}"
                )
            )
            print(
                f"[{k}/{len(jobs)}] severity {c['severity']:g} seed {c['seed']}: {tag}", flush=True
            )
    cells.sort(key=lambda c: (c["severity"], c["seed"]))
    summary = summarise(cells, args.severities)
    out = write_result(args.name, {"seeds": args.seeds, "summary": summary, "cells": cells})
    plot(summary, RESULTS / f"{args.name}.png")
    print(out)
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
