"""Fault injection: learning with faulty camera frames and with gross outlier estimates.

Modes, each a 300-posture learning run (the default settings) per seed:

- ``clean``: no fault;
- ``corrupted``: a share (``--share``, 0.2) of the head camera's frames corrupted before the
  software sees them (``sim.camera_faults``: shift, zoom, occlusion, swapped id, blur, noise);
- ``corrupted-single-frame``: the same faults with one frame per estimate (no consensus,
  ``vision.consensus``): what the consensus buys;
- ``outliers``: six estimates of the left arm replaced by gross outliers after the vision step
  (+29° shoulder pitch or +17° wrist pitch, as in the issue that asked for the screening);
- ``clean-every-30``: the clean run evaluated every 30 postures instead of 25: no fault, the
  same method and targets; only the robot's history differs (an evaluation moves the arms
  through the evaluation postures, and the wires creep with what they carried). How far it
  lands from ``clean`` is how far a change that does not touch learning moves one run of one
  robot: the yardstick of the per-seed floor.

Reported per seed: the final hand error against the clean run's, the share of harmful corrupted
arm-frames (a hand pose moved by > 3 mm) that were rejected and the share of clean arm-frames
rejected (``experiments.frame_faults``). Floors: hand error within 20 % of the clean run,
>= 95 % of harmful frames rejected, <= 5 % of clean frames rejected; outliers: no worse than
clean + 1 mm.

Run: python studies/fault_injection.py [--seeds 0 1 2 3 4] [--modes ...] [--jobs 2]
Resumable: each run keeps its checkpoint in benchmarks/results/fault_injection/. Writes
benchmarks/results/fault_injection.json.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

from common import RESULTS, write_result

CACHE = RESULTS / "cache"
MODES = ("clean", "corrupted", "corrupted-single-frame", "outliers", "clean-every-30")
#: Postures whose left-arm estimate becomes an outlier (after the thresholds have settled).
OUTLIER_POSTURES = (40, 43, 46, 49, 52, 55)
FLOOR_HAND_RATIO = 1.2
FLOOR_HARMFUL_REJECTED = 0.95
FLOOR_CLEAN_REJECTED = 0.05
FLOOR_OUTLIER_MM = 1.0


def one(args: tuple[int, str, float]) -> dict:
    seed, mode, share = args
    import numpy as np
    import torch

    torch.set_num_threads(1)
    from dataclasses import replace

    from bodyimage.experiments.learning import LearningConfig, LearningObserver, LearningRun

    class Outliers(LearningObserver):
        """Makes the estimator return six gross outliers for the left arm."""

        looks = 0

        def after_look(self, est, posture):
            k, self.looks = self.looks, self.looks + 1
            hand = est.hands["left"]
            if k in OUTLIER_POSTURES and hand.joints is not None:
                joints = dict(hand.joints)
                odd = OUTLIER_POSTURES.index(k) % 2
                joint, error = ("left_shoulder_pitch", 29.0) if odd else ("left_wrist_pitch", 17.0)
                joints[joint] += float(np.radians(error))
                est.hands["left"] = replace(hand, joints=joints)
            return est

    config = LearningConfig(
        corrupt_frames=share if mode.startswith("corrupted") else 0.0,
        min_frames=1 if mode == "corrupted-single-frame" else LearningConfig.min_frames,
        postures_per_round=30 if mode == "clean-every-30" else LearningConfig.postures_per_round,
    )
    out = RESULTS / "fault_injection" / f"seed{seed}_{mode}"
    observers = [Outliers()] if mode == "outliers" else []
    run = LearningRun(seed, out, config, cache_dir=CACHE, observers=observers)
    # An outlier run cannot resume its injection count; it always starts afresh.
    return run.run(resume=mode != "outliers").to_json()


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument(
        "--modes", nargs="+", default=["clean", "corrupted", "outliers"], choices=MODES
    )
    parser.add_argument("--share", type=float, default=0.2)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    pretrain(RobotModel(), PretrainConfig(), CACHE)  # once, before the workers share the cache
    modes = ["clean"] + [m for m in args.modes if m != "clean"]
    jobs = [(s, m, args.share) for s in args.seeds for m in modes]
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = dict(zip([(s, m) for s, m, _ in jobs], pool.map(one, jobs), strict=True))
    table, checks = {}, []
    for seed in args.seeds:
        clean = runs[(seed, "clean")]["final"]["hand_error_mm_median"]
        row = {"clean_hand_error_mm": clean}
        for mode in modes:
            m = runs[(seed, mode)]
            hand = m["final"]["hand_error_mm_median"]
            frames = m["frames"]
            row[mode] = {
                "geometric_hand_error_mm": m["geometric"]["hand_error_mm_median"],
                "final_hand_error_mm": hand,
                "ratio_to_clean": hand / clean,
                "teacher_screening_rejected": m["teacher_screening"]["rejected"],
                "frames": frames,
            }
            if mode.startswith("corrupted"):
                row[mode]["meets_floors"] = {
                    "hand_error_within_20_percent": hand <= FLOOR_HAND_RATIO * clean,
                    "harmful_rejected_95_percent": (frames["share_harmful_rejected"] or 1.0)
                    >= FLOOR_HARMFUL_REJECTED,
                    "clean_rejected_5_percent": frames["share_clean_rejected"]
                    <= FLOOR_CLEAN_REJECTED,
                }
            if mode == "outliers":
                row[mode]["meets_floors"] = {"no_worse_than_clean_plus_1mm": hand <= clean + 1.0}
            if mode in ("corrupted", "outliers"):
                checks += list(row[mode]["meets_floors"].values())
            print(
                f"seed {seed} {mode:24s} hand {hand:5.1f} mm (clean {clean:5.1f}); harmful "
                f"rejected {frames['harmful_rejected']}/{frames['harmful']}; clean rejected "
                f"{frames['clean_rejected']}/{frames['clean']}"
            )
        table[str(seed)] = row
    result = {
        "share_corrupted": args.share,
        "postures": 300,
        "outlier_postures": list(OUTLIER_POSTURES),
        "seeds": table,
        "meets_floors": all(checks),
    }
    print(f"wrote {write_result('fault_injection', result)}")


if __name__ == "__main__":
    main()
