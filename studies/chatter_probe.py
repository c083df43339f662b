"""Does an arm hold still when the learning loop looks at it? A probe of the simulated robot.

Runs the default learning run of ``--seed`` up to posture ``--posture`` and, at the moment the
head camera would take its frames, steps the plant one physics step at a time for ``--steps``
steps, recording the named joints' true angles and speeds (the simulator's truth, for this
probe only). Prints each joint's peak and RMS speed (deg/s), its peak-to-peak motion (deg) and
the dominant frequencies of its motion and of its speed (Hz), and records the measured
tensions; writes
benchmarks/results/chatter_probe.json. An arm whose frames never agree in a learning run
(``frames.clean_rejected_by.no_agreement`` in metrics.json) can be looked at this way.

With ``--count N`` it instead runs N postures and counts those at which a scapula or shoulder
roll joint moves faster than 50°/s when the frames are taken. ``--integrator`` builds the plant
with another MuJoCo integrator than its own (implicitfast), to tell a numerical vibration
from a physical one (semi-implicit Euler, ``euler``, vibrates).

Run: python studies/chatter_probe.py [--seed 4] [--posture 27]
     [--joints right_scapula_roll right_shoulder_roll] [--steps 200]
     [--count N] [--integrator euler|implicitfast|implicit|rk4]
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from common import RESULTS, use_integrator, write_result

os.environ.setdefault("MUJOCO_GL", "egl")


class Reached(Exception):
    """The run reached the posture to probe."""


#: Joints whose speed ``--count`` watches.
WATCHED = ("left_scapula_roll", "right_scapula_roll", "left_shoulder_roll", "right_shoulder_roll")
FAST_DEG_S = 50.0


def main() -> None:
    import torch

    from bodyimage.experiments.learning import LearningConfig, LearningObserver, LearningRun

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--posture", type=int, default=27)
    ap.add_argument("--joints", nargs="+", default=["right_scapula_roll", "right_shoulder_roll"])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--count", type=int, default=None, help="postures to count fast joints in")
    ap.add_argument("--integrator", default=None, help="default: the plant's own")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.integrator:
        use_integrator(args.integrator)
    if args.count:
        count(args)
        return
    record: dict = {}

    class Probe(LearningObserver):
        looks = 0

        def before_look(self, plant, posture):
            if self.looks == args.posture:
                model, data = plant.physics
                joints = [model.joint(name) for name in args.joints]
                angles, speeds = [], []
                for _ in range(args.steps):
                    plant.step(plant.timestep)
                    angles.append([np.degrees(data.qpos[j.qposadr[0]]) for j in joints])
                    speeds.append([np.degrees(data.qvel[j.dofadr[0]]) for j in joints])
                record.update(
                    angles=np.array(angles), speeds=np.array(speeds), dt=plant.timestep,
                    tensions=plant.sensors().tensions,
                )  # fmt: skip
                raise Reached
            self.looks += 1

    out = RESULTS / f"chatter_probe_run_seed{args.seed}_{args.integrator or 'own'}"
    try:
        run = LearningRun(args.seed, out, LearningConfig(), cache_dir=RESULTS / "cache",
                          observers=[Probe()])  # fmt: skip
        run.run()
    except Reached:
        pass
    if not record:
        raise SystemExit(f"The run ended before posture {args.posture}.")
    angles, speeds, dt = record["angles"], record["speeds"], record["dt"]
    freqs = np.fft.rfftfreq(len(angles), dt)
    result = {"seed": args.seed, "posture": args.posture, "steps": args.steps, "joints": {}}
    for i, name in enumerate(args.joints):
        motion = angles[:, i] - angles[:, i].mean()
        spectrum = np.abs(np.fft.rfft(motion))
        speed_spectrum = np.abs(np.fft.rfft(speeds[:, i] - speeds[:, i].mean()))
        result["joints"][name] = {
            "peak_speed_deg_s": float(np.abs(speeds[:, i]).max()),
            "rms_speed_deg_s": float(np.sqrt(np.mean(speeds[:, i] ** 2))),
            "peak_to_peak_deg": float(np.ptp(angles[:, i])),
            # The motion's largest component, and the speed's (a fast vibration dominates it).
            "dominant_frequency_hz": float(freqs[1:][np.argmax(spectrum[1:])]),
            "dominant_speed_frequency_hz": float(freqs[1:][np.argmax(speed_spectrum[1:])]),
        }
        print(name, {k: round(v, 2) for k, v in result["joints"][name].items()})
    result["tensions_N"] = np.round(record["tensions"], 1).tolist()
    print(f"wrote {write_result('chatter_probe', result)}")


def count(args) -> None:
    """The postures of a run at which a watched joint is fast when the frames are taken."""
    from bodyimage.experiments.learning import LearningConfig, LearningObserver, LearningRun

    fast: list[tuple[int, float]] = []

    class Count(LearningObserver):
        looks = 0

        def before_look(self, plant, posture):
            model, data = plant.physics
            dofs = [model.joint(name).dofadr[0] for name in WATCHED]
            speed = float(np.degrees(np.abs(data.qvel[dofs])).max())
            if speed > FAST_DEG_S:
                fast.append((self.looks, round(speed, 1)))
            self.looks += 1

    out = RESULTS / f"chatter_probe_run_seed{args.seed}_{args.integrator or 'own'}"
    config = LearningConfig(postures=args.count)
    run = LearningRun(args.seed, out, config, cache_dir=RESULTS / "cache", observers=[Count()])
    result = run.run()
    summary = {
        "seed": args.seed,
        "integrator": args.integrator or "the plant's own",
        "postures": args.count,
        "fast_postures": len(fast),
        "fast_threshold_deg_s": FAST_DEG_S,
        "fast": fast,
        "clean_frames_without_agreement": result.frames["clean_rejected_by"]["no_agreement"],
        "hand_error_mm_median": result.final.hand_error_mm_median,
    }
    print({k: v for k, v in summary.items() if k != "fast"})
    name = f"chatter_count_seed{args.seed}_{args.integrator or 'own'}"
    print(f"wrote {write_result(name, summary)}")


if __name__ == "__main__":
    main()
