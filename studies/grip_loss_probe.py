"""How a hand comes off the wheel: the grip's load in the last second before the loss.

For each seed: the default 300-posture learning run at ``--severity`` (kept in
benchmarks/results/grip_loss_probe/seed<S>_severity<V>/learn, resumable), then the ±10° steering
protocol with the learned body image. For a hand that came off, the steering trace's grip
columns (truth, docs/formats.md) over the last ``--window`` seconds before the loss, against
what the hand holds (``sim/hand.py``): the opening pull against the 25 N squeeze, the torque
about the grip site against the ~0.7 N m at which the hand rolls about the tube, the force
against the ~45–50 N at which it slides, the slip along the rim and the grip site's distance
to the rim (the grip counts as lost beyond ``LOST_DISTANCE``). Which limit was crossed first
names the mechanism.

Before that, for the severity sweep's ten robots at severities 1, 2 and ``--severity``: how far
each hand's grip site sits from the rim's centre line when the initial posture has been set up.

Run: python studies/grip_loss_probe.py --seeds 227083 514269 614919 --severity 3
Writes benchmarks/results/grip_loss_probe.json.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from common import RESULTS, write_result

#: What one closed hand holds (sim/hand.py, module docstring): N, N m, N.
SQUEEZE_N = 25.0
ROLL_TORQUE_NM = 0.68
SLIDE_FORCE_N = 45.0


def probe(seed: int, severity: float, window_s: float, cache: Path) -> dict:
    from bodyimage.experiments.demo import demo_configs
    from bodyimage.experiments.learning import LearningRun
    from bodyimage.experiments.steering import run_steering
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.body_image import BodyImage
    from bodyimage.sim.wheel import LOST_DISTANCE

    learning, steering = demo_configs(False, severity)
    folder = RESULTS / "grip_loss_probe" / f"seed{seed}_severity{severity:g}" / "learn"
    robot = RobotModel()
    if not (folder / "metrics.json").is_file():
        LearningRun(seed, folder, learning, cache_dir=cache, robot=robot).run(
            resume=(folder / "checkpoint").exists()
        )
    image = BodyImage.load(folder, robot)
    result, trace = run_steering(seed, image, steering, body_image_name="learned")
    trace.table.write(folder.parent / "steering_trace.csv")
    rows = trace.table.rows
    t = np.array([r["time_s"] for r in rows])
    out: dict = {"seed": seed, "severity": severity, "lost": {}, "hands": {}}
    for side in robot.arms:

        def col(name: str, s: str = side) -> np.ndarray:
            return np.array([r[f"{name}.{s}"] for r in rows], dtype=float)

        holding = col("grip_true") > 0.5
        lost_at = None
        if holding.any() and not holding[-1]:
            last = int(np.flatnonzero(holding)[-1])
            lost_at = float(t[last])
        end = lost_at if lost_at is not None else float(t[-1])
        near = (t > end - window_s) & (t <= end) & holding
        limits = {
            "opening_pull_N": (col("grip_opening_pull_true_N"), SQUEEZE_N),
            "torque_Nm": (col("grip_torque_true_Nm"), ROLL_TORQUE_NM),
            "force_N": (col("grip_force_true_N"), SLIDE_FORCE_N),
            "rim_distance_mm": (col("grip_rim_distance_true_mm"), 1000.0 * LOST_DISTANCE),
        }
        hand = {"lost_at_s": lost_at, "peak_slip_mm": float(col("grip_slip_true_mm")[near].max())}
        first = {}
        for name, (values, limit) in limits.items():
            hand[f"peak_{name}"] = float(values[near].max())
            hand[f"limit_{name}"] = limit
            over = np.flatnonzero(near & (values > limit))
            if len(over):
                first[name] = float(t[over[0]])
        hand["limits_crossed_at_s"] = first
        hand["first_crossed"] = min(first, key=first.get) if first else None
        out["hands"][side] = hand
    out["lost"] = {s: h["lost_at_s"] for s, h in out["hands"].items() if h["lost_at_s"] is not None}
    out["learned_hand_error_mm"] = json.loads((folder / "metrics.json").read_text())["final"][
        "hand_error_mm_median"
    ]
    lost = result.grip_lost
    out["first_lost"] = None if lost is None else {"side": lost.side, "at_s": lost.at_s}
    print(json.dumps(out))
    return out


def setup_offsets(seeds: list[int], severities: list[float]) -> dict:
    """Per severity and seed, each hand's grip site to the rim's centre line (mm) when the
    initial-posture procedure has ended, before any body image acts (truth)."""
    from bodyimage.robot.model import RobotModel
    from bodyimage.sim.oracle import Oracle
    from bodyimage.sim.plant import Plant

    robot = RobotModel()
    out: dict = {}
    for severity in severities:
        rows = {}
        for seed in seeds:
            plant = Plant(seed, severity=severity, wheel="mounted", robot=robot)
            plant.initial_posture()
            oracle = Oracle(plant)
            rows[str(seed)] = {s: 1000.0 * oracle.hand_rim_distance(s) for s in robot.arms}
            plant.close()
        every = [v for r in rows.values() for v in r.values()]
        out[f"{severity:g}"] = {"mm": rows, "min": min(every), "max": max(every)}
        print(f"severity {severity:g}: hand to rim after the set-up {min(every):.1f}-"
              f"{max(every):.1f} mm")  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[227083, 514269, 614919])
    ap.add_argument("--severity", type=float, default=3.0)
    ap.add_argument("--window", type=float, default=1.0, help="seconds before the loss")
    ap.add_argument(
        "--setup-seeds",
        type=int,
        nargs="+",
        default=[105669, 227083, 235096, 281981, 331391, 456286, 514269, 549983, 614919, 814588],
        help="robots whose hands are measured after the set-up (the severity sweep's)",
    )
    ap.add_argument("--cache", default=str(Path.home() / ".cache" / "bodyimage"))
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    setup = setup_offsets(args.setup_seeds, [1.0, 2.0, args.severity])
    runs = [probe(s, args.severity, args.window, Path(args.cache)) for s in args.seeds]
    result = {"window_s": args.window, "setup_hand_to_rim": setup, "runs": runs}
    print(f"wrote {write_result('grip_loss_probe', result)}")


if __name__ == "__main__":
    main()
