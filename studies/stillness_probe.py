"""Does the robot hold still when the head camera looks? Frame-to-frame hand motion per severity.

On one robot (the wheel removed after the initial posture, the geometric body image), for
``--postures`` random learning targets: command the posture as a learning run does (1 s, two
refinements of 0.5 s), wait ``--wait`` s more, then take three head-camera frames 33 ms apart
(``vision.consensus.FRAME_INTERVAL``). Per pair of consecutive frames and arm: how far the hand
pose that vision gives moved (object-relative, mm) and how far the true hand moved (truth, for
the analysis). Two frames count as agreeing within 1.5 mm (``ConsensusConfig``).

Run: python studies/stillness_probe.py [--seed 614919] [--severity 1 3] [--wait 0 3]
Writes benchmarks/results/stillness_probe.json.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from common import write_result


def measure(seed: int, severity: float, wait: float, postures: int, cache: Path) -> dict:
    from bodyimage.control.controller import BodyImageController
    from bodyimage.experiments.learning import LearningConfig, task_targets
    from bodyimage.loop import PostureSolver, move_to
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.pretrain import pretrain
    from bodyimage.sim.oracle import Oracle
    from bodyimage.sim.plant import Plant
    from bodyimage.vision.consensus import FRAME_INTERVAL, ConsensusConfig
    from bodyimage.vision.estimator import JointAngleEstimator, MarkerLayout

    robot = RobotModel()
    image, _ = pretrain(robot, cache_dir=cache)
    config = LearningConfig(severity=severity)
    plant = Plant(seed, severity=severity, wheel="removed", robot=robot)
    plant.initial_posture()
    controller = BodyImageController(image, robot)
    estimator = JointAngleEstimator(robot, MarkerLayout.nominal(robot), 960, 720)
    oracle, solver, rng = Oracle(plant), PostureSolver(robot), np.random.default_rng(1)
    seen, true = [], []
    for _ in range(postures):
        theta = solver.solve(task_targets(rng, 1, config, sides=robot.arms)[0])
        if theta is None:
            continue
        move_to(plant, controller, theta, config.settle_s, config.refinements, config.refine_s)
        plant.step(wait)
        frames = []
        for k in range(3):
            if k:
                plant.step(FRAME_INTERVAL)
            poses = estimator.observe(plant.camera_image(960, 720)).hands
            frames.append({s: (poses[s].pose, oracle.hand_pose(s)[0]) for s in robot.arms})
        for a, b in zip(frames[:-1], frames[1:], strict=True):
            for side in robot.arms:
                (pa, ta), (pb, tb) = a[side], b[side]
                if pa is not None and pb is not None:
                    seen.append(1000.0 * float(np.linalg.norm(pa[:3, 3] - pb[:3, 3])))
                    true.append(1000.0 * float(np.linalg.norm(ta - tb)))
    plant.close()
    tolerance = 1000.0 * ConsensusConfig().position_tolerance
    out = {
        "seed": seed,
        "severity": severity,
        "wait_s": wait,
        "pairs": len(seen),
        "seen_mm": {"median": float(np.median(seen)), "p90": float(np.percentile(seen, 90))},
        "true_mm": {
            "median": float(np.median(true)),
            "p90": float(np.percentile(true, 90)),
            "max": float(np.max(true)),
        },
        "pairs_beyond_tolerance": int(np.sum(np.array(seen) > tolerance)),
    }
    print(out)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=614919)
    ap.add_argument("--severity", type=float, nargs="+", default=[1.0, 3.0])
    ap.add_argument("--wait", type=float, nargs="+", default=[0.0, 3.0])
    ap.add_argument("--postures", type=int, default=12)
    ap.add_argument("--cache", default=str(Path.home() / ".cache" / "bodyimage"))
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    runs = [
        measure(args.seed, severity, wait, args.postures, Path(args.cache))
        for severity in args.severity
        for wait in args.wait
    ]
    print(f"wrote {write_result('stillness_probe', {'runs': runs})}")


if __name__ == "__main__":
    main()
