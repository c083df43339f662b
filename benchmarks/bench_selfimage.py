"""Speed of the body-image control step and of one online-learning update; pretraining accuracy.

Measured (torch single-threaded, median of per-call wall times):
- ``control_step``: one control step for both arms, ``BodyImageController.command`` (holding
  tensions by QP + body-image inverse for the four groups, servo targets);
- ``ik_both_arms``: the rhythm IK (``bodyimage.posture.RhythmIK``) for a left and a right hand
  target around the grip (hand poses of postures about keyframe ``initial``), if available;
- ``control_step_with_ik``: the two together, the full step of the issue;
- ``update``: one ``selfimage.learning.update`` exactly as the learning loop runs it
  (``experiments.learning.ONLINE_UPDATE``: 30 Adam steps per group, every 3 postures, so 3 new
  teacher samples per group on top of earlier ones, with geometric replay, Adam's state
  carried over), over the 100
  updates of a 300-posture run (warm: the first, cold call is reported apart);
- ``update_baseline_autograd``: the same updates on the same data with the training step as
  autograd and ``torch.optim.Adam`` computed it before issue 16 (tests/
  selfimage_learning_reference.py), update by update beside the other, and whether the two
  runs' networks end identical (``update_identical_to_autograd``).
Also the pretraining held-out RMS error on the geometric model (task region and ranges).

Run: ``python benchmarks/bench_selfimage.py [--targets N] [--cache DIR]``; writes
benchmarks/results/selfimage.json.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
import torch

from bodyimage.control import BodyImageController
from bodyimage.io import atomic_write_json
from bodyimage.robot.model import RobotModel
from bodyimage.robot.muscles import GeometricMuscleModel
from bodyimage.selfimage import (
    PretrainConfig,
    Replay,
    TeacherData,
    evaluate_geometric,
    pretrain,
    pretraining_domain,
    update,
)
from common import baseline  # noqa: E402

reference = baseline("selfimage_learning_reference").train_stacked

OUT = Path(__file__).parent / "results" / "selfimage.json"
CONTROL_FLOOR_MS = 2.0
UPDATE_FLOOR_MS = 50.0
UPDATE_FLOOR_MS_FAST = 10.0  # issue 16: with results identical to the autograd update


def task_postures(robot: RobotModel, n: int, seed: int, std: float = 0.15) -> np.ndarray:
    lim = pretraining_domain(robot)
    q = robot.keyframe("initial") + np.random.default_rng(seed).normal(0, std, (n, robot.model.nq))
    return np.clip(q, lim[:, 0], lim[:, 1])


def timed(fn, *args, **kwargs) -> float:
    start = time.perf_counter()
    fn(*args, **kwargs)
    return (time.perf_counter() - start) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=200)
    parser.add_argument("--cache", type=Path, default=OUT.parent / "cache")
    parser.add_argument("--output", type=Path, default=OUT)
    args = parser.parse_args()
    torch.set_num_threads(1)
    robot = RobotModel()
    start = time.perf_counter()
    image, report = pretrain(robot, PretrainConfig(), cache_dir=args.cache)
    pretrain_s = time.perf_counter() - start
    accuracy = evaluate_geometric(image)
    controller = BodyImageController(image)
    postures = task_postures(robot, args.targets, seed=1)

    control = [timed(controller.command, q) for q in postures[:20]]  # warm-up
    control = [timed(controller.command, q) for q in postures]

    ik_note = "bodyimage.posture.RhythmIK, left then right target, each from keyframe 'initial'"
    try:
        from bodyimage.posture import HandIK, HandTarget, RhythmIK
    except ImportError:
        ik_ms, full_ms, ik_note = None, None, "bodyimage.posture not available: IK not included"
    else:
        rhythm = RhythmIK(HandIK(robot))
        targets = [
            [
                HandTarget.from_pose(s, *robot.site_pose(q, f"{s}_hand_grip"))
                for s in ("left", "right")
            ]
            for q in postures
        ]

        def step(pair):
            left = rhythm.solve(pair[0])
            right = rhythm.solve(pair[1], initial=left.qpos)
            return controller.command(right.qpos)

        def ik(pair):
            left = rhythm.solve(pair[0])
            return rhythm.solve(pair[1], initial=left.qpos)

        for pair in targets[:10]:
            step(pair)
        ik_ms = [timed(ik, pair) for pair in targets]
        full_ms = [timed(step, pair) for pair in targets]

    # Online learning as the loop runs it (synthetic teacher data: geometric lengths + 3 mm),
    # and beside it, on the same data, the update as autograd and torch.optim.Adam computed it
    # (tests/selfimage_learning_reference.py), update by update, so both see the same machine.
    from bodyimage.experiments.learning import ONLINE_UPDATE, LearningConfig

    per_update = LearningConfig().update_every
    geo = GeometricMuscleModel(robot)
    rng = np.random.default_rng(2)
    runs = {
        name: {"image": image.copy(), "replay": Replay.from_pretraining(robot),
               "teacher": TeacherData.for_robot(robot), "adam": {}, "ms": [], "train": train}
        for name, train in (("update", None), ("autograd", reference))
    }  # fmt: skip
    cold = None
    for r in range(LearningConfig().postures // per_update):
        q = task_postures(robot, per_update, seed=100 + r)
        t = rng.uniform(20.0, 250.0, (per_update, robot.model.ntendon))
        for run in runs.values():
            run["teacher"].append(geo.lengths(q) + 0.003, t, q, round_=r)
            ms = timed(update, run["image"], run["teacher"], run["replay"], ONLINE_UPDATE,
                       optimizer_state=run["adam"], stacked_trainer=run["train"])  # fmt: skip
            if r == 0 and run["train"] is not reference:
                cold = ms
            elif r > 0:
                run["ms"].append(ms)
    upd = runs["update"]["ms"]
    identical = all(
        torch.equal(a, b)
        for g in robot.groups
        for a, b in zip(runs["update"]["image"].networks[g].parameters(),
                        runs["autograd"]["image"].networks[g].parameters(), strict=True)
    )  # fmt: skip

    def stats(values):
        if values is None:
            return None
        return {"median_ms": float(np.median(values)), "p95_ms": float(np.percentile(values, 95))}

    result = {
        "machine": {"python": platform.python_version(), "torch": torch.__version__,
                    "cpu_count": __import__("os").cpu_count(), "torch_threads": 1},
        "control_step": stats(control),
        "ik_both_arms": stats(ik_ms),
        "control_step_with_ik": stats(full_ms),
        "ik_note": ik_note,
        "update": {**stats(upd), "cold_first_ms": cold, "new_samples": per_update,
                   "adam_steps_per_group": ONLINE_UPDATE.max_steps,
                   "teacher_samples_at_end": len(runs["update"]["teacher"])},
        "update_baseline_autograd": stats(runs["autograd"]["ms"]),
        "update_identical_to_autograd": identical,
        "floors": {"control_step_ms": CONTROL_FLOOR_MS, "update_ms": UPDATE_FLOOR_MS,
                   "update_ms_issue_16": UPDATE_FLOOR_MS_FAST},
        "meets_floors": {
            "control_step": float(np.median(full_ms if full_ms else control)) <= CONTROL_FLOOR_MS,
            "update": float(np.median(upd)) <= UPDATE_FLOOR_MS,
            "update_issue_16": float(np.median(upd)) <= UPDATE_FLOOR_MS_FAST and identical,
        },
        "pretraining": {
            "seconds": pretrain_s,
            "cached": report.cached,
            "heldout_rms_deg": accuracy,
            "train_rms_deg": report.train_rms_deg,
        },
    }  # fmt: skip
    atomic_write_json(args.output, result)
    print(f"wrote {args.output}")
    for key in ("control_step", "ik_both_arms", "control_step_with_ik"):
        print(key, result[key])
    print("update", result["update"])
    print("update, autograd baseline", result["update_baseline_autograd"])
    print("identical to the autograd update:", identical)
    print("pretraining RMS deg", {k: v["all"] for k, v in accuracy.items()})


if __name__ == "__main__":
    main()
