"""The paper's ratio rhythm on MyoArm's upward rotation against the model's own rhythm (README.md,
"With the paper's ratio").

Targets: hand poses (position and orientation, body frame) of postures of the original model
(``myoarm.toml``): its independent joints drawn around keyframe ``initial`` (σ 0.3 rad),
clipped to their ranges narrowed by the couplings, the coupled joints on the model's equalities
(as ``tests/test_myoarm.py``'s ``postures``). Solved one at a time from ``initial`` with
``myoarm_ratio.toml`` (``myoarm_upward.xml``: ``acromioclavicular_r3_r = A × shoulder_elv_r``,
A = 1/2.7 unless ``--ratio``; ``unrothum_r3_r = −acromioclavicular_r3_r``), both procedures, and
with ``myoarm.toml``'s coupled procedure (the model's rhythm, ``acromioclavicular_r3_r = 0.396 ×
shoulder_elv_r``). For each: the targets reached to 0.1 mm / 0.1° (forward kinematics), the
median solve time, the failure reasons (:func:`bodyimage.posture.results.failure_reason`), the
largest deviation of a final posture from its model's equalities and (ratio) from the rhythm;
and for each ratio procedure, on the targets both it and the model's coupled solve reach, the
differences of the upward rotation and the shoulder angles between the two solutions (deg,
median and largest of their magnitudes).

Usage: ``python ratio_vs_model.py [--targets 200] [--seed 0] [--ratio A] [--json PATH]
[--folder DIR]`` (after ``write_model.py`` and ``write_model.py --girdle upward``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections import Counter
from pathlib import Path

import numpy as np

from bodyimage.exceptions import BodyImageError
from bodyimage.posture import HandIK, HandTarget, RhythmIK
from bodyimage.posture.results import failure_reason
from bodyimage.robot.model import RobotModel

HERE = Path(__file__).resolve().parent
POS_TOL, ORI_TOL = 1e-4, math.radians(0.1)  # m, rad
#: The angles compared: the scapula's upward rotation, then the shoulder's.
ANGLES = ("acromioclavicular_r3_r", "elv_angle_r", "shoulder_elv_r", "shoulder_rot_r")


def postures(robot: RobotModel, n: int, seed: int) -> np.ndarray:
    """``n`` full qpos (rad) on the model's equalities: the independent joints drawn around
    keyframe ``initial`` (σ 0.3 rad), clipped to their ranges narrowed by the couplings."""
    rng = np.random.default_rng(seed)
    names, lim = robot.arm_joints("right"), robot.coupled_limits("right")
    deps = {c.joint for c in robot.couplings("right")}
    q0 = robot.keyframe("initial")
    q = np.tile(q0, (n, 1))
    for k, j in enumerate(names):
        if j not in deps:
            i = robot.qpos_index([j])[0]
            q[:, i] = np.clip(q0[i] + rng.normal(0.0, 0.3, n), *lim[k])
    return robot.satisfy_couplings(q)


def reaches(robot: RobotModel, q: np.ndarray, target: HandTarget) -> bool:
    """Whether the hand at ``q`` is within 0.1 mm and 0.1° of ``target`` (forward kinematics)."""
    pos, rot = robot.site_pose(q, "hand_grip")
    angle = math.acos(min(1.0, (np.trace(target.rotation.T @ rot) - 1.0) / 2.0))
    return bool(np.linalg.norm(pos - target.position) <= POS_TOL and angle <= ORI_TOL)


def run(rhythm: RhythmIK, targets: list[HandTarget]) -> dict:
    """Solve every target; the summary (module docstring) and the final postures (rad)."""
    robot, results, times = rhythm.robot, [], []
    for t in targets:
        t0 = time.perf_counter()
        results.append(rhythm.solve(t))
        times.append(time.perf_counter() - t0)
    q = np.array([r.qpos for r in results])
    ok = [r.converged and reaches(robot, r.qpos, t) for r, t in zip(results, targets, strict=True)]
    reasons = Counter(failure_reason(rhythm, t, r) for r, t in zip(results, targets, strict=True))
    reasons.pop(None, None)
    out = {
        "reached": int(sum(ok)),
        "median_solve_ms": float(np.median(times) * 1e3),
        "failures": dict(sorted(reasons.items())),
        "max_equality_deviation_rad": float(np.abs(q - robot.satisfy_couplings(q.copy())).max()),
    }
    for scapula, partner in rhythm.pairs["right"] if not rhythm.model_rhythm_arms else ():
        a, b = robot.qpos_index([scapula, partner])
        off = np.abs(q[:, a] - rhythm.ratio * q[:, b])
        out["max_rhythm_deviation_deg"] = float(np.degrees(off.max()))
    return {**out, "_ok": np.array(ok), "_q": q}


def differences(robot: RobotModel, ratio: dict, model: dict) -> dict:
    """|ratio − model| of :data:`ANGLES` (deg) on the targets both reach: median and largest."""
    both = ratio["_ok"] & model["_ok"]
    idx = robot.qpos_index(list(ANGLES))
    diff = np.degrees(np.abs(ratio["_q"][both][:, idx] - model["_q"][both][:, idx]))
    return {
        "targets": int(both.sum()),
        **{j: {"median_deg": float(np.median(diff[:, k])), "max_deg": float(diff[:, k].max())}
           for k, j in enumerate(ANGLES)},
    }  # fmt: skip


def load(path: Path) -> RobotModel:
    """The robot description at ``path``; exits with a line saying what is missing."""
    try:
        return RobotModel.from_file(path)
    except BodyImageError as exc:  # the model files are written by write_model.py
        raise SystemExit(f"{exc} Write the models first (README.md, Set up).") from None


def main(argv: list[str] | None = None) -> dict:
    """Run the comparison (module docstring) on the command line's ``argv``; the document."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ratio", type=float, help="rhythm ratio A (default: the description's)")
    parser.add_argument("--json", type=Path, metavar="PATH", help="also write the numbers as JSON")
    parser.add_argument("--folder", type=Path, default=HERE,
                        help="where myoarm.toml, myoarm_ratio.toml and their models are "
                        "(default: beside this script)")  # fmt: skip
    args = parser.parse_args(argv)
    original = load(args.folder / "myoarm.toml")
    upward = load(args.folder / "myoarm_ratio.toml")
    targets = [HandTarget.from_pose("right", *original.site_pose(q, "hand_grip"))
               for q in postures(original, args.targets, args.seed)]  # fmt: skip
    model = run(RhythmIK(HandIK(original), procedure="coupled"), targets)
    ik = HandIK(upward)
    rhythms = {p: RhythmIK(ik, ratio=args.ratio, procedure=p) for p in ("paper", "coupled")}
    ratio = {p: run(r, targets) for p, r in rhythms.items()}
    coef = next(c for c in original.couplings("right") if c.joint == ANGLES[0]).coefficients[1]
    doc = {
        "targets": args.targets,
        "seed": args.seed,
        "ratio": rhythms["paper"].ratio,
        "model_ratio": coef,
        "model_coupled": {k: v for k, v in model.items() if not k.startswith("_")},
        "ratio_procedures": {
            p: {**{k: v for k, v in r.items() if not k.startswith("_")},
                "vs_model_coupled": differences(upward, r, model)}
            for p, r in ratio.items()
        },
    }  # fmt: skip
    print_tables(doc)
    if args.json is not None:
        args.json.write_text(json.dumps(doc, indent=2) + "\n")
        print(f"wrote {args.json}")
    return doc


def print_tables(doc: dict) -> None:
    """The summary of :func:`main`'s document, as two small text tables."""
    print(f"{doc['targets']} targets (seed {doc['seed']}); A = {doc['ratio']:.4f} against the "
          f"model's {doc['model_ratio']:.3f}")  # fmt: skip
    print(f"{'solve':28s} {'reached':>7s} {'median ms':>9s} {'equality dev rad':>16s} "
          f"{'rhythm dev deg':>14s}  failures")  # fmt: skip
    rows = [("myoarm.toml coupled", doc["model_coupled"])]
    rows += [(f"myoarm_ratio.toml {p}", r) for p, r in doc["ratio_procedures"].items()]
    for label, r in rows:
        rhythm = r.get("max_rhythm_deviation_deg")
        print(f"{label:28s} {r['reached']:7d} {r['median_solve_ms']:9.2f} "
              f"{r['max_equality_deviation_rad']:16.2e} "
              f"{'-' if rhythm is None else f'{rhythm:.3f}':>14s}  "
              f"{', '.join(f'{k} {v}' for k, v in r['failures'].items()) or '-'}")  # fmt: skip
    print("ratio solution - myoarm.toml coupled, |difference| on the targets both reach (deg):")
    print(f"{'':28s} {'targets':>7s} " + " ".join(f"{j:>24s}" for j in ANGLES))
    for p, r in doc["ratio_procedures"].items():
        d = r["vs_model_coupled"]
        cells = " ".join(f"{d[j]['median_deg']:10.3f} / {d[j]['max_deg']:9.3f}".rjust(24)
                         for j in ANGLES)  # fmt: skip
        print(f"{'ratio ' + p + ' (median / max)':28s} {d['targets']:7d} {cells}")


if __name__ == "__main__":
    main()
