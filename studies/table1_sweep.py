"""The paper's Table I over many hand targets and rhythm ratios: distributions, not one row.

For each hand target (the rim's grip points turned within ±30°, offset up to 25 mm and tilted up
to 8°, both hands: the learning run's task targets) and each rhythm ratio A, the four-step rhythm
IK; against its step 2 (the scapula fixed at the initial posture) it records how much smaller the
glenohumeral roll and yaw and the elbow angle are with the scapula (deg, positive: the scapula
takes a share of the motion) and the holding tensions of the arm muscles (the tension QP on the
geometric moment arms, gravity only: sum and largest, N). Targets any stage misses are counted
and left out. The paper reports one posture (GH 4.9°/8.9° → 2.5°/5.8°, elbow −102.2° → −95.4°).

Run: python studies/table1_sweep.py [--targets 200] [--ratios 0.2857 0.3704 0.4348 0.5]
Writes benchmarks/results/table1_sweep.json and table1_sweep.png.
"""

from __future__ import annotations

import argparse

import numpy as np

from common import RESULTS, pin_one_core, write_result

RATIOS = (1 / 3.5, 1 / 2.7, 1 / 2.3, 1 / 2)
JOINTS = ("shoulder_roll", "shoulder_yaw", "elbow_pitch")


def holding_tensions(controller, qpos: np.ndarray, side: str) -> tuple[float, float]:
    """Sum and largest tension (N) of ``side``'s arm muscles holding ``qpos`` (gravity only)."""
    robot = controller.robot
    cmd = controller.command(qpos)
    arm = [i for i, n in enumerate(robot.muscle_names) if n.startswith(f"{side}_")]
    t = cmd.tensions[arm]
    return float(t.sum()), float(t.max())


def main() -> None:
    pin_one_core()
    from bodyimage.control.controller import BodyImageController
    from bodyimage.experiments.learning import LearningConfig, task_targets
    from bodyimage.posture.ik import HandIK
    from bodyimage.posture.rhythm import RhythmIK
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    parser = argparse.ArgumentParser()
    parser.add_argument("--targets", type=int, default=200, help="target pairs (two hands each)")
    parser.add_argument("--ratios", type=float, nargs="+", default=list(RATIOS))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    robot = RobotModel()  # one robot for the solvers, the body image and the names
    controller = BodyImageController(pretrain(robot, PretrainConfig(), RESULTS / "cache")[0])
    ik = HandIK(robot)
    pairs = task_targets(np.random.default_rng(args.seed), args.targets, LearningConfig())
    per_ratio = {}
    for ratio in args.ratios:
        rhythm = RhythmIK(ik, ratio=ratio)
        rows, missed = [], 0
        for pair in pairs:
            for side in robot.arms:
                result = rhythm.solve(pair[side])
                if not (result.fixed_scapula.converged and result.final.converged):
                    missed += 1
                    continue
                fixed, final = result.fixed_scapula.qpos, result.final.qpos
                row = {"rhythm_scale": result.rhythm_scale}
                for j in JOINTS:
                    i = robot.qpos_index(f"{side}_{j}")[0]
                    row[f"{j}_reduction_deg"] = float(np.degrees(abs(fixed[i]) - abs(final[i])))
                row["tension_sum_fixed_N"], row["tension_max_fixed_N"] = holding_tensions(
                    controller, fixed, side
                )
                row["tension_sum_rhythm_N"], row["tension_max_rhythm_N"] = holding_tensions(
                    controller, final, side
                )
                rows.append(row)
        keys = [k for k in rows[0] if k != "rhythm_scale"]
        per_ratio[f"{ratio:.4f}"] = {
            "solved": len(rows),
            "missed": missed,
            "rhythm_limited_share": float(np.mean([r["rhythm_scale"] < 1.0 for r in rows])),
            **{
                k: {
                    "median": float(np.median([r[k] for r in rows])),
                    "q25": float(np.quantile([r[k] for r in rows], 0.25)),
                    "q75": float(np.quantile([r[k] for r in rows], 0.75)),
                }
                for k in keys
            },
            "gh_and_elbow_smaller_share": float(
                np.mean([all(r[f"{j}_reduction_deg"] > 0 for j in JOINTS) for r in rows])
            ),
        }
        print(f"A = {ratio:.4f}: {per_ratio[f'{ratio:.4f}']}", flush=True)
    out = write_result(
        "table1_sweep", {"targets": 2 * args.targets, "seed": args.seed, "ratios": per_ratio}
    )
    plot(per_ratio, RESULTS / "table1_sweep.png")
    print(out)


def plot(per_ratio: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ratios = [float(r) for r in per_ratio]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), dpi=120)
    for j, marker in zip(JOINTS, "osd", strict=True):
        med = [v[f"{j}_reduction_deg"]["median"] for v in per_ratio.values()]
        lo = [
            m - v[f"{j}_reduction_deg"]["q25"] for m, v in zip(med, per_ratio.values(), strict=True)
        ]
        hi = [
            v[f"{j}_reduction_deg"]["q75"] - m for m, v in zip(med, per_ratio.values(), strict=True)
        ]
        axes[0].errorbar(ratios, med, yerr=[lo, hi], fmt=f"{marker}-", capsize=3, label=j)
    axes[0].axhline(0.0, color="0.5", lw=0.8)
    axes[0].set_xlabel("rhythm ratio A")
    axes[0].set_ylabel("smaller with the scapula (deg; median, IQR)")
    axes[0].legend(fontsize=8)
    for key, label in (("tension_sum_fixed_N", "scapula fixed"),
                       ("tension_sum_rhythm_N", "with the rhythm")):  # fmt: skip
        med = [v[key]["median"] for v in per_ratio.values()]
        axes[1].plot(ratios, med, "o-", label=label)
    axes[1].set_ylim(0.0, 1.2 * max(v["tension_sum_fixed_N"]["median"] for v in per_ratio.values()))
    axes[1].set_xlabel("rhythm ratio A")
    axes[1].set_ylabel("holding tensions, arm, sum (N; median)")
    axes[1].legend(fontsize=8)
    fig.suptitle("Table I over many hand targets: the scapula's share of the motion")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == "__main__":
    main()
