"""Where the learned body image's millimetres go: an error budget, measured with the truth.

For each seed, on the same evaluation postures (the seed's fixed set) and a freshly built robot
(the robot a learned image is later steered on), it measures:

- ``online``: online learning at ``--postures`` (default 100, 300, 1000): the learning run's own
  final row (its robot after the run) and the image on a fresh robot;
- ``a_repeatability``: the robot itself: the main run's robot (``--main`` postures, 300) as its
  checkpoint left it and a fresh one, under identical commands (``run_to_run.same_commands``);
- ``b_truth_fit``: the same networks fitted offline, from the geometric image, to the *true*
  joint angles of the run's postures: what the representation can do. Its prediction error on
  held-out postures (the last 20 %) against the truth, and its hand error on a fresh robot;
- ``c_teacher_fit``: the same offline fit on the teacher's labels of a ``--teacher-postures``
  run (10x the main one by default): what the teacher allows; and on the main run's labels;
- ``e_controller``: what the controller leaves: the image's own estimate after each move
  against θ* (RMS over the learned joints, deg), open loop and with the ``closed-loop``
  condition's refinements;
- ``f_parts``: what each learned part does at the hand: the learned networks with the servo
  offsets set back to zero, and the geometric networks with the learned offsets.

Each hand error is the median over the evaluation targets (mm); every row also has the true
joint error split into the part that moves the hand and the null space. The offline fits use
L-BFGS on all the labels with a prior (the weights' squared distance to the geometric image's)
and stop early on held-out labels (the last 20 % of postures). Truth is read here for the
analysis only.

Run: python studies/learning_budget.py [--seeds 0,1] [--postures 100,300,1000]
     [--teacher-postures 3000] [--closed-loop] [--name learning_budget]
Writes benchmarks/results/<name>.json and <name>.png.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from common import RESULTS, write_result

os.environ.setdefault("MUJOCO_GL", "egl")
HELD_OUT = 0.2


def method(closed_loop: bool) -> dict:
    """The learning settings of the paper's open-loop moves or of the sweep's ``closed-loop``
    condition (its refinements)."""
    from bodyimage.experiments.learning import LearningConfig
    from bodyimage.experiments.sweep import CONDITIONS

    if closed_loop:
        return dict(CONDITIONS["closed-loop"].learning)
    return {"closed_loop": False, "refinements": LearningConfig.refinements}


def measure(run, image, closed_loop: bool) -> dict:
    """The image on a fresh robot at the seed's evaluation postures (truth: analysis only)."""
    from bodyimage.control.controller import BodyImageController

    robot = run.robot
    cfg = run.config
    run.config = replace(cfg, **method(closed_loop))
    targets, thetas = run.evaluation_set()
    plant = run.new_plant()
    controller = BodyImageController(image, robot)
    learned = robot.qpos_index(robot.learned_joint_names)
    own = []
    for theta in thetas:
        run.move(plant, controller, theta)
        s = plant.sensors()
        own.append(image.joint_angles_qpos(s.lengths, s.tensions)[learned] - theta[learned])
    plant.close()
    plant = run.new_plant()
    metrics = run.evaluate(plant, image, targets, thetas)
    plant.close()
    run.config = cfg
    own_rms = np.sqrt(np.mean(np.square(own)))
    metrics["own_estimate_vs_command_deg_rms"] = float(np.degrees(own_rms))
    return {k: round(v, 3) for k, v in metrics.items()}


def offline_fit(image, robot, lengths, tensions, labels, valid, prior: float = 1e-5):
    """Fit every group network of ``image`` (in place) to (lengths, tensions) → labels (qpos,
    rad) of the ``valid`` samples (N, groups); early stopping on the last 20 % of samples.
    Returns the held-out RMS per group (deg) at the kept weights."""
    import torch

    from bodyimage.selfimage.network import DTYPE

    held = {}
    split = int(round(len(lengths) * (1 - HELD_OUT)))
    for k, (name, net) in enumerate(image.networks.items()):
        g = robot.groups[name]
        mi, qi = robot.muscle_index(g.muscles), robot.qpos_index(g.joints)
        rows = np.flatnonzero(valid[:, k])
        parts = []
        for r in (rows[rows < split], rows[rows >= split]):
            z = net.normalise(
                torch.as_tensor(lengths[r][:, mi], dtype=DTYPE),
                torch.as_tensor(tensions[r][:, mi], dtype=DTYPE),
            ).detach()
            parts.append((z, torch.as_tensor(labels[r][:, qi], dtype=DTYPE)))
        held[name] = round(float(np.degrees(np.sqrt(_fit_group(net, *parts, prior)))), 3)
    image.mark_changed()
    return held


def _fit_group(net, train, test, prior: float) -> float:
    """L-BFGS on ``train`` (z, θ) with the prior, keeping the weights of the lowest mean squared
    error on ``test`` (rad², returned)."""
    import torch

    scale, centre = net.output_scale.detach(), net.output_centre.detach()
    params = list(net.parameters())
    start = [p.detach().clone() for p in params]

    def mse(z, y) -> torch.Tensor:
        return ((net.forward_normalised(z) * scale + centre - y) ** 2).mean()

    opt = torch.optim.LBFGS(params, lr=1.0, max_iter=25, history_size=50,
                            line_search_fn="strong_wolfe")  # fmt: skip

    def closure():
        opt.zero_grad()
        loss = mse(*train) + prior * sum(
            ((p - q) ** 2).sum() for p, q in zip(params, start, strict=True)
        )
        loss.backward()
        return loss

    with torch.no_grad():
        best = (float(mse(*test)), [p.detach().clone() for p in params])
    for _ in range(12):
        opt.step(closure)
        with torch.no_grad():
            err = float(mse(*test))
        if err < best[0]:
            best = (err, [p.detach().clone() for p in params])
    with torch.no_grad():
        for p, q in zip(params, best[1], strict=True):
            p.copy_(q)
    return best[0]


def true_qpos(folder: Path, robot) -> np.ndarray:
    from bodyimage.trace import Trace

    rows = Trace.read(folder / "trace.csv").rows
    return np.array([[r[f"joint_true_rad.{j}"] for j in robot.joint_names] for r in rows])


def budget_of_seed(seed: int, args, work: Path, progress) -> dict:
    from run_to_run import same_commands

    from bodyimage.experiments.learning import TEACHER_FILE, LearningConfig, LearningRun
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.body_image import BodyImage
    from bodyimage.selfimage.learning import TeacherData
    from bodyimage.selfimage.pretrain import pretrain

    robot = RobotModel()
    config = LearningConfig(
        eval_postures=args.eval_postures,
        postures_per_round=min(25, args.main),
        **method(args.closed_loop),
    )
    cache = Path(args.cache).expanduser()
    out: dict = {"seed": seed, "online": {}}
    folders = {}
    for n in sorted(set(args.postures) | {args.teacher_postures, args.main}):
        folder = work / f"seed{seed}_p{n}"
        folders[n] = folder
        run = LearningRun(seed, folder, replace(config, postures=n), cache_dir=cache, robot=robot)
        if not (folder / "metrics.json").is_file():
            progress(f"seed {seed}: learning {n} postures")
            run.run()
        metrics = json.loads((folder / "metrics.json").read_text())
        image = BodyImage.load(folder, robot)
        out["online"][str(n)] = {
            "own_robot": {k: round(v, 3) for k, v in metrics["final"].items()},
            "fresh_robot": measure(run, image, args.closed_loop),
        }
    main = folders[args.main]
    run = LearningRun(seed, main, config, cache_dir=cache, robot=robot)
    geometric, _ = pretrain(robot, run.pretrain_config, cache)
    learned = BodyImage.load(main, robot)
    out["geometric"] = measure(run, geometric, args.closed_loop)
    progress(f"seed {seed}: repeatability")
    _, thetas = run.evaluation_set()
    out["a_repeatability"] = same_commands(run, {"after_learning": main}, learned, robot, thetas)
    teacher = TeacherData.load(main / TEACHER_FILE, robot)
    progress(f"seed {seed}: offline fits")
    fit = geometric.copy()
    held = offline_fit(fit, robot, teacher.lengths, teacher.tensions, true_qpos(main, robot),
                       np.ones_like(teacher.valid))  # fmt: skip
    out["b_truth_fit"] = {
        "held_out_vs_truth_deg_rms": held,
        "fresh_robot": measure(run, fit, args.closed_loop),
    }
    for tag, folder in (("main", main), ("long", folders[args.teacher_postures])):
        data = TeacherData.load(folder / TEACHER_FILE, robot)
        fit = geometric.copy()
        fit.servo_offsets[:] = BodyImage.load(folder, robot).servo_offsets
        held = offline_fit(fit, robot, data.lengths, data.tensions, data.qpos, data.valid)
        out.setdefault("c_teacher_fit", {})[tag] = {
            "postures": len(data),
            "held_out_vs_labels_deg_rms": held,
            "fresh_robot": measure(run, fit, args.closed_loop),
        }
    progress(f"seed {seed}: controller and parts")
    out["e_controller"] = {
        "open_loop": measure(run, learned, False),
        "closed_loop": measure(run, learned, True),
    }
    no_offsets = learned.copy()
    no_offsets.servo_offsets[:] = 0.0
    offsets_only = geometric.copy()
    offsets_only.servo_offsets[:] = learned.servo_offsets
    out["f_parts"] = {
        "networks_without_servo_offsets": measure(run, no_offsets, args.closed_loop),
        "servo_offsets_on_geometric_networks": measure(run, offsets_only, args.closed_loop),
    }
    return out


def _bars(seed: dict) -> list[tuple[str, float]]:
    """(label, hand error on a fresh robot, mm) of one seed's budget, in the figure's order."""

    def hand(row: dict) -> float:
        return row["hand_error_mm_median"]

    bars = [("geometric", hand(seed["geometric"]))]
    bars += [(f"online {n}", hand(v["fresh_robot"])) for n, v in seed["online"].items()]
    bars.append(("(b) truth fit", hand(seed["b_truth_fit"]["fresh_robot"])))
    bars += [
        (f"(c) teacher fit, {v['postures']}", hand(v["fresh_robot"]))
        for v in seed["c_teacher_fit"].values()
    ]
    bars.append(("(e) open loop", hand(seed["e_controller"]["open_loop"])))
    bars.append(("(e) closed loop", hand(seed["e_controller"]["closed_loop"])))
    parts = seed["f_parts"]
    bars.append(("(f) no servo offsets", hand(parts["networks_without_servo_offsets"])))
    bars.append(("(f) offsets only", hand(parts["servo_offsets_on_geometric_networks"])))
    return bars


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [_bars(s) for s in result["seeds"]]
    labels = [name for name, _ in rows[0]]
    fig, ax = plt.subplots(figsize=(10, 4.8))
    width = 0.8 / len(rows)
    x = np.arange(len(labels))
    for k, (s, r) in enumerate(zip(result["seeds"], rows, strict=True)):
        ax.bar(x + k * width, [v for _, v in r], width, label=f"seed {s['seed']}")
    ax.set_xticks(x + 0.4 - width / 2, labels, rotation=35, ha="right")
    ax.set_ylabel("hand error on a fresh robot, median (mm)")
    ax.set_title("Error budget of the learned body image")
    ax.legend(loc="upper center")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    import torch

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--postures", default="100,300,1000")
    ap.add_argument("--main", type=int, default=300, help="postures of the main run")
    ap.add_argument("--teacher-postures", type=int, default=3000)
    ap.add_argument("--closed-loop", action="store_true", help="closed-loop refinements")
    ap.add_argument("--eval-postures", type=int, default=30)
    ap.add_argument("--cache", default="~/.cache/bodyimage")
    ap.add_argument("--work", default=None, help="folder of the learning runs (kept; reused)")
    ap.add_argument("--name", default="learning_budget")
    args = ap.parse_args()
    args.postures = [int(x) for x in args.postures.split(",")]
    torch.set_num_threads(1)
    work = Path(args.work) if args.work else RESULTS / f"{args.name}_runs"
    start = time.time()
    seeds = []
    for seed in (int(x) for x in args.seeds.split(",")):
        seeds.append(budget_of_seed(seed, args, work, lambda m: print(m, flush=True)))
        result = {"closed_loop": args.closed_loop, "seeds": seeds, "seconds": time.time() - start}
        path = write_result(args.name, result)
    plot(result, RESULTS / f"{args.name}.png")
    print(path)


if __name__ == "__main__":
    main()
