"""Bit-for-bit comparison of posture generation between two versions of the package.

``dump`` solves a fixed set of hand targets with whichever ``bodyimage`` is importable and saves
every number of the results (joint angles in rad, errors in m and rad, iteration and restart
counts, convergence flags, the rhythm's scapula commands and scale, Table I); ``compare`` reads
two dumps and prints the largest difference of each kind. Run the dump once with the version to
compare against on ``PYTHONPATH`` (for example ``git archive <commit> | tar -x -C /tmp/base``)::

    PYTHONPATH=/tmp/base/src python benchmarks/ik_equivalence.py dump /tmp/before.npz
    PYTHONPATH=src python benchmarks/ik_equivalence.py dump /tmp/after.npz
    python benchmarks/ik_equivalence.py compare /tmp/before.npz /tmp/after.npz

Targets (body frame): forward kinematics of random arm postures (pose and position only), poses
with a random orientation (mostly unreachable in orientation) and random points in a box around
the body (many out of reach); solved one by one, batched (``solve_many``), through the rhythm
procedure (one by one, batched, strict) and with non-default solver settings.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from bodyimage.posture import HandIK, HandTarget, RhythmIK, table1
from bodyimage.posture.target import fk_targets
from bodyimage.robot.model import RobotModel


def _scapula(side: str) -> tuple[str, ...]:
    return tuple(f"{side}_scapula_{a}" for a in ("roll", "pitch", "yaw"))


def _targets(robot: RobotModel) -> list[HandTarget]:
    pose, _ = fk_targets(robot, 200, seed=101)
    position, _ = fk_targets(robot, 60, seed=102, orientation=False)
    rng = np.random.default_rng(103)
    odd = []
    for i in range(60):
        side = ("left", "right")[i % 2]
        sign = 1.0 if side == "left" else -1.0
        pos = np.array([0.1, sign * 0.25, -0.1]) + rng.uniform(-0.45, 0.45, 3)
        quat = rng.normal(size=4) if i % 3 else None
        odd.append(HandTarget(side, pos, quat))
    return pose + position + odd


def _ik_arrays(prefix: str, results, out: dict[str, np.ndarray]) -> None:
    out[f"{prefix}.qpos"] = np.array([r.qpos for r in results])
    out[f"{prefix}.position_error"] = np.array([r.position_error for r in results])
    out[f"{prefix}.orientation_error"] = np.array(
        [np.nan if r.orientation_error is None else r.orientation_error for r in results]
    )
    out[f"{prefix}.converged"] = np.array([r.converged for r in results])
    out[f"{prefix}.iterations"] = np.array([r.iterations for r in results])
    out[f"{prefix}.restarts"] = np.array([r.restarts for r in results])


def _rhythm_arrays(prefix: str, results, out: dict[str, np.ndarray]) -> None:
    _ik_arrays(f"{prefix}.first", [r.fixed_scapula for r in results], out)
    _ik_arrays(f"{prefix}.final", [r.final for r in results], out)
    out[f"{prefix}.scale"] = np.array([r.rhythm_scale for r in results])
    out[f"{prefix}.commanded"] = np.array([list(r.scapula_commanded.values()) for r in results])
    out[f"{prefix}.clipped"] = np.array([len(r.clipped) for r in results])


def _flatten(prefix: str, obj, out: dict[str, np.ndarray]) -> None:
    if isinstance(obj, dict):
        for k, v in obj.items():
            _flatten(f"{prefix}.{k}", v, out)
    elif isinstance(obj, list) and obj and isinstance(obj[0], dict):
        for i, v in enumerate(obj):
            _flatten(f"{prefix}.{i}", v, out)
    elif isinstance(obj, bool | int | float) or (
        isinstance(obj, list) and all(isinstance(v, int | float) for v in obj)
    ):
        out[prefix] = np.asarray(obj, dtype=float)


def dump(path: str) -> None:
    """Solve every case and save the results to ``path`` (.npz)."""
    robot = RobotModel()
    targets = _targets(robot)
    ik = HandIK(robot)
    out: dict[str, np.ndarray] = {}
    frozen = _scapula("left") + _scapula("right")
    _ik_arrays("single", [ik.solve(t, frozen=_scapula(t.side)) for t in targets], out)
    _ik_arrays("single_free_home", [ik.solve(t, "home") for t in targets[::3]], out)
    _ik_arrays("batch", ik.solve_many(targets, frozen=frozen), out)
    _ik_arrays("batch_free_home", ik.solve_many(targets, "home"), out)
    starts = np.array([robot.keyframe("home" if i % 2 else "initial") for i in range(40)])
    _ik_arrays("batch_small", ik.solve_many(targets[-40:], starts), out)
    _ik_arrays("loop", ik.solve_many(targets[::4], frozen=frozen, vectorized=False), out)
    out["out_of_reach"] = np.array([ik.out_of_reach(t) for t in targets])
    rhythm = RhythmIK(ik)
    _rhythm_arrays("rhythm", [rhythm.solve(t) for t in targets], out)
    _rhythm_arrays("rhythm_batch", rhythm.solve_many(targets), out)
    strict = RhythmIK(ik, reach_limited=False)
    _rhythm_arrays("rhythm_strict", [strict.solve(t) for t in targets[::2]], out)
    other = HandIK(robot, posture_gain=0.5, posture_tolerance=np.inf, max_step=0.3)
    _ik_arrays("other_single", [other.solve(t) for t in targets[::2]], out)
    _ik_arrays("other_batch", other.solve_many(targets), out)
    nogain = HandIK(robot, posture_gain=0.0, max_iterations=25)
    _ik_arrays("nogain_single", [nogain.solve(t) for t in targets[::2]], out)
    _ik_arrays("nogain_batch", nogain.solve_many(targets), out)
    _flatten("table1", table1(RhythmIK(ik)), out)
    _flatten("table1_left", table1(RhythmIK(ik), side="left"), out)
    np.savez(path, **out)
    print(f"{len(targets)} targets, {len(out)} arrays -> {path}")


def compare(path_a: str, path_b: str) -> int:
    """Print the largest difference per array; exit status 1 if any exceeds 1e-12."""
    a, b = np.load(path_a), np.load(path_b)
    if set(a) != set(b):
        print("different arrays:", sorted(set(a) ^ set(b)))
        return 1
    worst = 0.0
    for key in sorted(a):
        x, y = a[key].astype(float), b[key].astype(float)
        if x.shape != y.shape:
            print(f"{key}: shapes {x.shape} vs {y.shape}")
            return 1
        same_nan = np.isnan(x) == np.isnan(y)
        diff = np.where(np.isnan(x) & np.isnan(y), 0.0, np.abs(x - y))
        d = float(np.max(diff, initial=0.0)) if same_nan.all() else np.inf
        worst = max(worst, d)
        if d > 0.0:
            print(f"{key}: max |difference| {d:.3e}")
    print(f"{len(a)} arrays compared; max |difference| over all: {worst:.3e}")
    return 0 if worst <= 1e-12 else 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("dump").add_argument("path")
    cmp = sub.add_parser("compare")
    cmp.add_argument("before")
    cmp.add_argument("after")
    args = parser.parse_args()
    if args.command == "dump":
        dump(args.path)
    else:
        sys.exit(compare(args.before, args.after))


if __name__ == "__main__":
    main()
