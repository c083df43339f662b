"""Why averaging the online-learned weights did not pay: the average of the weights against the
average of the functions.

One default learning run (the paper's procedure) keeps the networks' weights after every
update. At the last update ``k`` it compares, on all the run's accepted teacher samples (labels
from vision, no truth) and on the same samples' true joint angles (truth, for the analysis
only):

- the last iterate;
- the weights averaged over the last ``window`` iterates (what ``LearningConfig.average_window``
  gives, without its lag from earlier updates);
- the predictions of those iterates averaged (an ensemble over time: what averaging would do if
  the network were linear in its weights);

and how far the weights moved over the window (RMS over the parameters, relative to their RMS).

Run: python studies/averaging_probe.py [--seed 3036] [--postures 150] [--window 30]
Writes benchmarks/results/averaging_probe.json.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from common import RESULTS, write_result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=3036)
    ap.add_argument("--postures", type=int, default=150)
    ap.add_argument("--window", type=int, default=30)
    ap.add_argument("--cache", default=str(Path.home() / ".cache" / "bodyimage"))
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    from bodyimage.experiments.learning import LearningConfig, LearningRun
    from bodyimage.selfimage.averaging import average_into

    iterates = []
    folder = RESULTS / f"averaging_probe_seed{args.seed}"
    run = LearningRun(
        args.seed,
        folder,
        LearningConfig(postures=args.postures, postures_per_round=args.postures),
        cache_dir=Path(args.cache),
        after_update=lambda image, report: iterates.append(image.copy()),
    )
    run.run()
    from bodyimage.selfimage.learning import TeacherData
    from bodyimage.trace import TRACE_FILE, read_trace

    robot = run.robot
    teacher = TeacherData.load(folder / "teacher_data.npz", robot)
    trace = read_trace(folder / TRACE_FILE)  # one row per posture, as the teacher data
    window = iterates[-args.window :]
    average = window[0].copy()
    for k, image in enumerate(window[1:], start=2):
        average_into(average, image, 1.0 / k)
    out = {"seed": args.seed, "postures": args.postures, "updates": len(iterates),
           "window": len(window), "groups": {}}  # fmt: skip
    for name, group in robot.groups.items():
        samples, idx = teacher.group_samples(robot, name)
        true = np.stack([trace[f"joint_true_rad.{j}"][idx] for j in group.joints], axis=1)

        def predict(image, s=samples, g=name):
            return image.group_angles(g, s.lengths, s.tensions)

        last = predict(window[-1])
        ensemble = np.mean([predict(im) for im in window], axis=0)
        averaged = predict(average)

        def rms_deg(a, b):
            return float(np.degrees(np.sqrt(np.mean((a - b) ** 2))))

        with torch.no_grad():
            w_first = torch.cat([p.flatten() for p in window[0].networks[name].parameters()])
            w_last = torch.cat([p.flatten() for p in window[-1].networks[name].parameters()])
        out["groups"][name] = {
            "samples": int(len(samples)),
            "to_labels_deg": {"last": rms_deg(last, samples.angles),
                              "weight_average": rms_deg(averaged, samples.angles),
                              "prediction_average": rms_deg(ensemble, samples.angles)},
            "to_truth_deg": {"last": rms_deg(last, true),
                             "weight_average": rms_deg(averaged, true),
                             "prediction_average": rms_deg(ensemble, true)},
            "weight_change_over_window_relative": float(
                (w_last - w_first).norm() / w_first.norm()
            ),
        }  # fmt: skip
        print(name, out["groups"][name])
    print(f"wrote {write_result('averaging_probe', out)}")


if __name__ == "__main__":
    main()
