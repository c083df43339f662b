"""Does an arm hold still when the learning loop looks at it? A probe of the simulated robot.

Runs the default learning run of ``--seed`` up to posture ``--posture`` and, at the moment the
head camera would take its frames, steps the plant one physics step at a time for ``--steps``
steps, recording the named joints' true angles and speeds (the simulator's truth, for this
probe only). Prints each joint's peak and RMS speed (deg/s), its peak-to-peak motion (deg) and
the dominant frequencies of its motion and of its speed (Hz), and records the measured
tensions; writes
benchmarks/results/chatter_probe.json. An arm whose frames never agree in a learning run
(``frames.clean_rejected_by.no_agreement`` in metrics.json) can be looked at this way.

Run: python benchmarks/chatter_probe.py [--seed 4] [--posture 27]
     [--joints right_scapula_roll right_shoulder_roll] [--steps 200]
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from common import RESULTS, write_result

os.environ.setdefault("MUJOCO_GL", "egl")


class Reached(Exception):
    """The run reached the posture to probe."""


def main() -> None:
    import torch

    from bodyimage.experiments.learning import LearningConfig, LearningRun

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--posture", type=int, default=27)
    ap.add_argument("--joints", nargs="+", default=["right_scapula_roll", "right_shoulder_roll"])
    ap.add_argument("--steps", type=int, default=200)
    args = ap.parse_args()
    torch.set_num_threads(1)
    record: dict = {}

    class Probe(LearningRun):
        looks = 0

        def _look(self, plant, consensus, corruptor):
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
            return super()._look(plant, consensus, corruptor)

    out = RESULTS / "chatter_probe_run"
    try:
        Probe(args.seed, out, LearningConfig(), cache_dir=RESULTS / "cache").run()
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


if __name__ == "__main__":
    main()
