"""Cost model of the loop: where a learning posture and a second of steering spend their time.

The stages are the library's own functions, wrapped with timers for the run (exclusive time: a
stage inside another is counted once, in the inner one): physics (``Plant.step``), rendering
(``Plant.camera_image``), detection (``MarkerDetector.detect``), the estimation IK
(``JointAngleEstimator.solve``), posture generation (``PostureSolver.solve``), the body-image
inverse (``BodyImageController.command``), screening, the network update, checkpoints and
outputs, and everything else (``other``: the loop itself, sensors, metrics, traces). The learning
run's evaluation rounds are timed as their own stages (``evaluation/...``), apart from the
per-posture cost.

Growth: the per-posture time of each stage in blocks of postures against the postures seen, and a
log-log slope per stage (0: constant; 1: linear in the run's length), so that a regression shows.

    python benchmarks/bench_loop.py [--postures 120] [--seed 0]

Writes ``benchmarks/results/loop.json`` and ``benchmarks/results/loop.png``. One core.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from common import RESULTS, pin_one_core, write_result


class StageTimer:
    """Exclusive wall time per stage of wrapped callables (nested stages subtract)."""

    def __init__(self):
        self.totals: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._stack: list[list] = []  # [stage, start, time spent in inner stages]
        self.prefix = ""

    def wrap(self, owner, name: str, stage: str) -> None:
        real = getattr(owner, name)
        timer = self

        def timed(*args, **kwargs):
            label = timer.prefix + stage
            timer._stack.append([label, time.perf_counter(), 0.0])
            try:
                return real(*args, **kwargs)
            finally:
                label, start, inner = timer._stack.pop()
                spent = time.perf_counter() - start
                timer.totals[label] = timer.totals.get(label, 0.0) + spent - inner
                timer.calls[label] = timer.calls.get(label, 0) + 1
                if timer._stack:
                    timer._stack[-1][2] += spent

        setattr(owner, name, timed)

    @contextmanager
    def under(self, prefix: str):
        """Stages called inside are named ``prefix + stage``."""
        old, self.prefix = self.prefix, prefix
        try:
            yield
        finally:
            self.prefix = old

    def snapshot(self) -> dict[str, float]:
        return dict(self.totals)


def instrument(timer: StageTimer) -> None:
    import bodyimage.experiments.learning as learning
    from bodyimage.control.controller import BodyImageController
    from bodyimage.selfimage.screening import TeacherScreen
    from bodyimage.sim.plant import Plant
    from bodyimage.vision.detection import MarkerDetector
    from bodyimage.vision.estimator import JointAngleEstimator

    timer.wrap(Plant, "step", "physics")
    timer.wrap(Plant, "camera_image", "render")
    timer.wrap(MarkerDetector, "detect", "detection")
    timer.wrap(JointAngleEstimator, "solve", "estimation IK")
    timer.wrap(learning.PostureSolver, "solve", "posture IK")
    timer.wrap(BodyImageController, "command", "body-image inverse")
    timer.wrap(TeacherScreen, "check", "screening")
    timer.wrap(learning, "update", "network update")
    timer.wrap(learning.LearningRun, "_checkpoint", "checkpoint")
    timer.wrap(learning.LearningRun, "_write_outputs", "outputs")
    evaluate = learning.LearningRun.evaluate

    def evaluation(self, *args, **kwargs):
        with timer.under("evaluation/"):
            return evaluate(self, *args, **kwargs)

    learning.LearningRun.evaluate = evaluation


def learning_costs(timer: StageTimer, seed: int, postures: int, block: int) -> dict:
    from bodyimage.experiments.learning import LearningConfig, LearningRun

    config = LearningConfig(postures=postures, postures_per_round=postures)
    marks: list[tuple[int, float, dict]] = []

    def progress(done: int, total: int, note: str) -> None:
        if note.startswith("round") and done % block == 0:
            marks.append((done, time.perf_counter(), timer.snapshot()))

    with tempfile.TemporaryDirectory() as tmp:
        run = LearningRun(seed, Path(tmp) / "run", config, cache_dir=RESULTS / "cache")
        run.progress = progress
        start = time.perf_counter()
        run.run()
        wall = time.perf_counter() - start
    # Per-posture cost of each stage, block by block (the evaluation rounds excluded).
    blocks = []
    for (n0, t0, s0), (n1, t1, s1) in zip(marks, marks[1:], strict=False):
        stages = {k: (s1.get(k, 0.0) - s0.get(k, 0.0)) / (n1 - n0) for k in s1}
        stages = {k: v for k, v in stages.items() if not k.startswith("evaluation/")}
        stages["other"] = (t1 - t0) / (n1 - n0) - sum(stages.values())
        blocks.append({"postures_seen": n1, "seconds_per_posture": stages})
    return {"postures": postures, "wall_s": wall, "totals_s": timer.snapshot(), "blocks": blocks}


def steering_costs(timer: StageTimer, seed: int) -> dict:
    from bodyimage.experiments.steering import SteeringConfig, run_steering
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    image, _ = pretrain(RobotModel(), PretrainConfig(), RESULTS / "cache")
    config = SteeringConfig()
    before = timer.snapshot()
    start = time.perf_counter()
    with timer.under("steering/"):
        run_steering(seed, image, config)
    wall = time.perf_counter() - start
    after = timer.snapshot()
    stages = {k: after[k] - before.get(k, 0.0) for k in after if k.startswith("steering/")}
    stages["steering/other"] = wall - sum(stages.values())
    per_second = {k.removeprefix("steering/"): v / config.duration for k, v in stages.items()}
    return {"protocol_s": config.duration, "wall_s": wall, "seconds_per_sim_second": per_second}


def slopes(blocks: list[dict]) -> dict[str, float]:
    """Log-log slope of each stage's per-posture time against the postures seen."""
    if len(blocks) < 2:
        return {}
    n = np.log([b["postures_seen"] for b in blocks])
    out = {}
    for stage in blocks[-1]["seconds_per_posture"]:
        t = np.array([b["seconds_per_posture"].get(stage, 0.0) for b in blocks])
        if np.all(t > 0):
            out[stage] = float(np.polyfit(n, np.log(t), 1)[0])
    return out


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    blocks = result["learning"]["blocks"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    n = [b["postures_seen"] for b in blocks]
    for stage in sorted(blocks[-1]["seconds_per_posture"]):
        t = [max(b["seconds_per_posture"].get(stage, 0.0), 1e-6) for b in blocks]
        ax.loglog(n, [1000 * x for x in t], marker="o", label=stage)
    ax.set_xlabel("postures seen")
    ax.set_ylabel("time per posture (ms)")
    ax.set_title("Where a learning posture spends its time")
    ax.legend(fontsize=8, ncol=2)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--postures", type=int, default=120)
    parser.add_argument("--block", type=int, default=20, help="Postures per growth block.")
    args = parser.parse_args()
    pin_one_core()
    import torch

    torch.set_num_threads(1)
    timer = StageTimer()
    instrument(timer)
    learning = learning_costs(timer, args.seed, args.postures, args.block)
    learning["slopes"] = slopes(learning["blocks"])
    steering = steering_costs(timer, args.seed)
    result = {"seed": args.seed, "learning": learning, "steering": steering}
    last = learning["blocks"][-1]["seconds_per_posture"]
    print(f"learning: {sum(last.values()) * 1000:.0f} ms a posture at {args.postures} postures")
    for stage, t in sorted(last.items(), key=lambda kv: -kv[1]):
        slope = learning["slopes"].get(stage)
        grow = "" if slope is None else f"  (log-log slope {slope:+.2f})"
        print(f"  {stage:20s} {t * 1000:8.1f} ms{grow}")
    print(f"steering: {steering['wall_s'] / steering['protocol_s']:.2f} s a simulated second")
    for stage, t in sorted(steering["seconds_per_sim_second"].items(), key=lambda kv: -kv[1]):
        print(f"  {stage:20s} {t * 1000:8.1f} ms")
    plot(result, RESULTS / "loop.png")
    print(f"wrote {write_result('loop', result)} and {RESULTS / 'loop.png'}")


if __name__ == "__main__":
    main()
