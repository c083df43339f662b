"""Why two learning runs of one robot end apart: the robot, or the learning?

Reads two finished learning runs of the same seed (folders of ``bodyimage learn`` or of
``studies/fault_injection.py``, e.g. its ``clean`` and ``corrupted`` runs) and measures:

- ``fresh_plant``: each run's final body image on the same freshly built robot (the seed's
  evaluation postures): hand error per arm, median mm, and the mean hand offset (mm, body frame);
- ``teacher_fit``: each body image against each run's teacher data (its last ``--last`` samples
  per group): mean and RMS of prediction − teacher, deg, per group. An image that fits its own
  run's teacher data but not the other's says the two runs' teacher data disagree;
- ``robot_relation``: one fixed body image (the first run's) against the simulator's true joint
  angles on each run's postures (from the trace): mean prediction − truth per joint, deg, in
  windows of ``--window`` postures. The image is the same function in both columns, so a
  difference between the runs is a difference of the robot: the same lengths and tensions
  meaning other joint angles (the wires' creep and hysteresis, the guides' give), which depend
  on the postures the run visited and in what order.

- ``same_commands``: the robot itself. Each run's robot as its checkpoint left it (the plant's
  complete state: wire creep, hysteresis, guides, servos) and a freshly built one are sent the
  same muscle-length and servo commands (the first run's body image at each evaluation
  posture, one command each, no refinement, held 2 s); the true joint angles and hand positions
  they end in are compared. A difference here is the robot's memory of its history alone.

Truth is read from the traces and the simulator for this analysis only.

Run: python studies/run_to_run.py RUN_A RUN_B [--seed S] [--last 100] [--window 60]
     [--name run_to_run]
Writes benchmarks/results/<name>.json.
"""

from __future__ import annotations

import argparse
import io
import json
import os
from pathlib import Path

import numpy as np

from common import RESULTS, write_result

os.environ.setdefault("MUJOCO_GL", "egl")


def columns(trace: dict, prefix: str, names) -> np.ndarray:
    return np.stack([trace[f"{prefix}.{n}"] for n in names], axis=1)


def fresh_plant(run, image, robot, targets, thetas) -> dict:
    """Hand error per arm on a freshly built robot (truth, for this analysis)."""
    from bodyimage.control.controller import BodyImageController
    from bodyimage.sim.oracle import Oracle

    plant = run.new_plant()
    controller, oracle = BodyImageController(image, robot), Oracle(plant)
    offsets: dict[str, list] = {s: [] for s in robot.arms}
    for pair, theta in zip(targets, thetas, strict=True):
        run.move(plant, controller, theta)
        for side, target in pair.items():
            offsets[side].append(1000.0 * (oracle.hand_pose(side)[0] - target.position))
    plant.close()
    return {
        side: {
            "hand_error_mm_median": float(np.median(np.linalg.norm(v, axis=1))),
            "mean_offset_mm": np.mean(v, axis=0).round(2).tolist(),
        }
        for side, v in offsets.items()
    }


def settle_under(plant, commands, robot, oracle) -> tuple[np.ndarray, np.ndarray]:
    """Hold each (lengths, servo angles) command for 2 s; the true learned-joint angles (rad)
    and hand positions (m) it ends in, one row per command (hands: both arms in order)."""
    joints, hands = [], []
    learned = robot.qpos_index(robot.learned_joint_names)
    for lengths, servos in commands:
        plant.command_servos(servos)
        plant.command_lengths(lengths)
        plant.step(2.0)
        joints.append(oracle.qpos_nominal_order()[learned])
        hands.append(np.concatenate([oracle.hand_pose(s)[0] for s in robot.arms]))
    return np.array(joints), np.array(hands)


def same_commands(run, runs: dict[str, Path], image, robot, thetas) -> dict:
    """The runs' robots (from their checkpoints) and a fresh one under identical commands."""
    from bodyimage.checkpoint import read_checkpoint
    from bodyimage.control.controller import BodyImageController
    from bodyimage.experiments.learning import PLANT_FILE
    from bodyimage.sim.oracle import Oracle

    controller = BodyImageController(image, robot)
    commands = []
    for theta in thetas:
        cmd = controller.command(theta)
        commands.append((cmd.lengths, cmd.servo_angles))
    ends = {}
    for name, folder in {**runs, "fresh": None}.items():
        plant = run.new_plant()
        if folder is not None:
            _, files = read_checkpoint(folder)
            with np.load(io.BytesIO(files[PLANT_FILE])) as z:
                plant.restore({k: z[k] for k in z.files})
        ends[name] = settle_under(plant, commands, robot, Oracle(plant))
        plant.close()
    out = {}
    names = list(ends)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            dj = np.degrees(ends[a][0] - ends[b][0])
            gap = (ends[a][1] - ends[b][1]).reshape(len(thetas), -1, 3)
            dh = 1000.0 * np.linalg.norm(gap, axis=2)
            out[f"{a} vs {b}"] = {
                "joint_difference_deg_rms": float(np.sqrt(np.mean(dj**2))),
                "joint_difference_deg_max": float(np.abs(dj).max()),
                "hand_difference_mm_median": float(np.median(dh)),
                "hand_difference_mm_max": float(dh.max()),
            }
    return out


def main() -> None:
    from bodyimage.experiments.learning import LearningRun
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.body_image import BodyImage
    from bodyimage.selfimage.learning import TeacherData
    from bodyimage.trace import TRACE_FILE, read_trace

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs=2, type=Path)
    ap.add_argument("--seed", type=int, default=None, help="default: the runs' metrics.json")
    ap.add_argument("--last", type=int, default=100)
    ap.add_argument("--window", type=int, default=60)
    ap.add_argument("--name", default="run_to_run", help="result file name (no .json)")
    args = ap.parse_args()
    robot = RobotModel()
    seeds = {json.loads((r / "metrics.json").read_text())["seed"] for r in args.runs}
    if args.seed is None and len(seeds) != 1:
        raise SystemExit(f"The runs are of different seeds ({sorted(seeds)}).")
    seed = args.seed if args.seed is not None else seeds.pop()
    names = [r.name for r in args.runs]
    images = {n: BodyImage.load(r, robot) for n, r in zip(names, args.runs, strict=True)}
    teachers = {
        n: TeacherData.load(r / "teacher_data.npz", robot)
        for n, r in zip(names, args.runs, strict=True)
    }
    traces = {n: read_trace(r / TRACE_FILE) for n, r in zip(names, args.runs, strict=True)}
    run = LearningRun(seed, args.runs[0], cache_dir=RESULTS / "cache")
    targets, thetas = run.evaluation_set()

    result: dict = {"seed": seed, "runs": [str(r) for r in args.runs], "fresh_plant": {}}
    for n, image in images.items():
        result["fresh_plant"][n] = fresh_plant(run, image, robot, targets, thetas)
        print(n, "fresh plant", result["fresh_plant"][n], flush=True)

    fit: dict = {}
    for g in robot.groups:
        for n, image in images.items():
            for m, teacher in teachers.items():
                s, _ = teacher.group_samples(robot, g)
                e = np.degrees(
                    image.group_angles(g, s.lengths[-args.last :], s.tensions[-args.last :])
                    - s.angles[-args.last :]
                )
                fit[f"{g}: image {n} on teacher {m}"] = {
                    "mean_deg": e.mean(axis=0).round(3).tolist(),
                    "rms_deg": float(np.sqrt(np.mean(e**2))),
                }
    result["teacher_fit"] = fit

    reference = images[names[0]]
    relation: dict = {"image": names[0], "window_postures": args.window, "groups": {}}
    for g, group in robot.groups.items():
        mi = robot.muscle_index(group.muscles)
        per_run = {}
        for n, tr in traces.items():
            lengths = columns(tr, "length_measured_m", robot.muscle_names)[:, mi]
            tensions = columns(tr, "tension_N", robot.muscle_names)[:, mi]
            truth = columns(tr, "joint_true_rad", group.joints)
            e = np.degrees(reference.group_angles(g, lengths, tensions) - truth)
            per_run[n] = [
                e[i : i + args.window].mean(axis=0).round(2).tolist()
                for i in range(0, len(e), args.window)
            ]
        relation["groups"][g] = {"joints": list(group.joints), **per_run}
    result["robot_relation"] = relation
    for g, v in relation["groups"].items():
        print(g, {n: v[n][-1] for n in names}, flush=True)
    runs = dict(zip(names, args.runs, strict=True))
    result["same_commands"] = same_commands(run, runs, reference, robot, thetas)
    for pair, v in result["same_commands"].items():
        print(pair, {k: round(x, 2) for k, x in v.items()}, flush=True)
    print(f"wrote {write_result(args.name, result)}")


if __name__ == "__main__":
    main()
