"""Are the teacher samples the screening rejects wrong? A probe with the simulator's truth.

Runs the default learning run of ``--seed`` (``--postures``, clean frames) and logs every
screening decision of every arm with an estimate: the two residuals the screening computes
(against the body image's prediction and against the command, deg), their thresholds at that
moment, the verdict, and the estimate's true errors (the largest absolute joint error over the
arm's learned joints, deg, and the distance of the estimated hand from the true one, mm,
against the simulator's truth: for this probe only; the screening never sees it). Prints the
true errors of the accepted and of the rejected estimates. Writes
benchmarks/results/screening_probe_seed<seed>.json.

Run: python studies/screening_probe.py [--seed 2] [--postures 300]
"""

from __future__ import annotations

import argparse

import numpy as np

from common import RESULTS, write_result


def main() -> None:
    import torch

    from bodyimage.experiments.learning import LearningConfig, LearningObserver, LearningRun

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--postures", type=int, default=300)
    args = ap.parse_args()
    torch.set_num_threads(1)
    log: list[dict] = []

    class Probe(LearningObserver):
        def screened(self, event) -> None:
            if not event.estimated:
                return
            side, q_est = event.side, event.q_est
            learned = run.robot.qpos_index(
                [j for g in run.robot.groups.values() if g.side == side for j in g.joints]
            )
            truth = event.oracle.qpos_nominal_order()
            after = {c: t.values[-1] for c, t in event.screen.thresholds.items()}
            hand_est = run.robot.site_pose(q_est, run.robot.hand_site(side))[0]
            hand_true = event.oracle.hand_pose(side)[0]
            log.append(
                {
                    "side": side,
                    "accepted": bool(event.accepted),
                    "true_error_deg": float(
                        np.degrees(np.abs(q_est[learned] - truth[learned]).max())
                    ),
                    "hand_error_mm": float(1000 * np.linalg.norm(hand_est - hand_true)),
                    "residual_deg": {c: float(np.degrees(v)) for c, v in after.items()},
                    "threshold_deg": {
                        c: float(np.degrees(v)) for c, v in event.limits_before.items()
                    },
                }
            )

    out = RESULTS / f"screening_probe_run_seed{args.seed}"
    config = LearningConfig(postures=args.postures)
    run = LearningRun(args.seed, out, config, cache_dir=RESULTS / "cache", observers=[Probe()])
    result = run.run()
    err = np.array([e["true_error_deg"] for e in log])
    acc = np.array([e["accepted"] for e in log])
    hand = np.array([e["hand_error_mm"] for e in log])

    def stats(x: np.ndarray) -> dict:
        if not len(x):
            return {"n": 0}
        return {
            "n": int(len(x)),
            "median": float(np.median(x)),
            "p90": float(np.percentile(x, 90)),
            "max": float(x.max()),
        }

    summary = {
        "seed": args.seed,
        "postures": args.postures,
        "final_hand_error_mm_median": result.final.hand_error_mm_median,
        "true_error_accepted_deg": stats(err[acc]),
        "true_error_rejected_deg": stats(err[~acc]),
        "hand_error_accepted_mm": stats(hand[acc]),
        "hand_error_rejected_mm": stats(hand[~acc]),
        "decisions": log,
    }
    print({k: v for k, v in summary.items() if k != "decisions"})
    print(f"wrote {write_result(f'screening_probe_seed{args.seed}', summary)}")


if __name__ == "__main__":
    main()
