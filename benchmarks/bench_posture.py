"""Speed and solve rate of posture generation, against mink and ikpy on the same targets.

Targets: forward kinematics of random configurations of each arm (scapula at keyframe
``initial``, the other joints uniform in the middle 80% of their ranges), position and
orientation, body frame. Every solve starts from keyframe ``initial``.

Measured, one target at a time (median of per-target wall times):
- ``four_step``: the full scapulohumeral-rhythm procedure (RhythmIK.solve, limited to reach
  where the full rhythm leaves the target out of reach); ``four_step_strict`` the same without
  the reach limit (the procedure exactly as stated); ``four_step_python_iteration`` the same
  solves with the iteration as the Python loop before it was compiled (the baseline of the same
  run) and whether they gave the same postures;
- ``plain``: one HandIK solve with the scapula fixed (step 2 alone), default settings (1 µm,
  and the posture term settled);
- ``plain_same_tolerance``: the same solve with mink's stopping rule: done as soon as the hand
  is within the acceptance tolerance;
- ``batch``: the same solves through the vectorised ``solve_many`` (total time / targets);
- ``mink``: mink (FrameTask + PostureTask toward ``initial``, ConfigurationLimit, scapula and the
  other arm frozen) iterated until the hand is within the acceptance tolerance, the same
  tolerance that ``plain_same_tolerance`` uses with HandIK;
- ``ikpy``: ikpy's ``Chain.inverse_kinematics`` (position and full orientation,
  ``orientation_mode="all"``, its default least-squares optimizer and tolerances) on a chain
  generated from the MJCF (benchmarks/ikpy_chain.py: body frame to hand site, scapula held at
  ``initial``, one revolute link per other arm joint, bounds from the joint ranges), checked
  against MuJoCo's forward kinematics (``fk_check``: largest position and rotation differences
  over random configurations); starts from ``initial``; accepted by the same tolerance as the
  others. ``plain_speedup_vs_ikpy`` is ikpy's median over the plain solve's median on the same
  targets (the issue's floor: at least 100).

Run: ``python benchmarks/bench_posture.py [--targets N] [--mink-targets N] [--ikpy-targets N]``;
writes benchmarks/results/posture.json.
"""

from __future__ import annotations

import argparse
import platform
import time
from importlib import metadata
from pathlib import Path

import mujoco
import numpy as np

from bodyimage.io import atomic_write_json
from bodyimage.posture import HandIK, HandTarget, RhythmIK
from bodyimage.posture.target import fk_targets
from bodyimage.robot.model import RobotModel
from common import baseline
from ikpy_chain import arm_chain, fk_agreement

POS_TOL = 1e-4  # m: the acceptance tolerance of the issue (0.1 mm)
ORI_TOL = float(np.radians(0.1))  # rad (0.1°)
IKPY_FK_CHECKS = 200  # random configurations per arm, chain against MuJoCo's FK
OUT = Path(__file__).parent / "results" / "posture.json"


def scapula(side: str) -> tuple[str, ...]:
    return tuple(f"{side}_scapula_{a}" for a in ("roll", "pitch", "yaw"))


def hand_ok(robot: RobotModel, qpos: np.ndarray, t: HandTarget) -> bool:
    pos, rot = robot.site_pose(qpos, f"{t.side}_hand_grip")
    rel = t.rotation.T @ rot
    angle = np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0))
    return bool(np.linalg.norm(pos - t.position) <= POS_TOL and angle <= ORI_TOL)


def timed(fn, targets):
    times, results = [], []
    for t in targets:
        t0 = time.perf_counter()
        results.append(fn(t))
        times.append(time.perf_counter() - t0)
    return np.array(times), results


def timed_with_python_iteration(fn, targets):
    """:func:`timed` with the IK's iteration as the Python loop before it was compiled
    (tests/posture_dls_reference.py): the baseline of the same run."""
    from bodyimage.posture import schedule

    compiled = schedule.attempt
    schedule.attempt = baseline("posture_dls_reference").attempt
    try:
        return timed(fn, targets)
    finally:
        schedule.attempt = compiled


def summary(times: np.ndarray, ok: list[bool]) -> dict[str, float]:
    return {
        "solve_rate": float(np.mean(ok)),
        "median_ms": float(np.median(times) * 1e3),
        "mean_ms": float(np.mean(times) * 1e3),
        "p90_ms": float(np.percentile(times, 90) * 1e3),
    }


def mink_solver(robot: RobotModel, orientation_cost: float, max_iterations: int):
    import mink

    ref = robot.keyframe("initial")
    limits = [mink.ConfigurationLimit(robot.model)]
    posture = mink.PostureTask(robot.model, cost=1e-3)
    posture.set_target(ref)
    tasks = {
        side: mink.FrameTask(f"{side}_hand_grip", "site", 1.0, orientation_cost)
        for side in ("left", "right")
    }
    frozen = {}
    for side in ("left", "right"):
        moving = set(robot.qpos_index(robot.arm_joints(side)[3:]).tolist())
        fixed = [i for i in range(robot.model.nv) if i not in moving]
        frozen[side] = [mink.DofFreezingTask(robot.model, dof_indices=fixed)]
    torso = robot.body_id("torso")

    def solve(t: HandTarget):
        cfg = mink.Configuration(robot.model, ref.copy())
        r_wb = cfg.data.xmat[torso].reshape(3, 3)
        task = tasks[t.side]
        task.set_target(
            mink.SE3.from_rotation_and_translation(
                mink.SO3.from_matrix(r_wb @ t.rotation), cfg.data.xpos[torso] + r_wb @ t.position
            )
        )
        for it in range(1, max_iterations + 1):  # noqa: B007 - returned below
            v = mink.solve_ik(
                cfg, [task, posture], 1.0, "daqp", limits=limits, constraints=frozen[t.side]
            )
            cfg.integrate_inplace(v, 1.0)
            err = task.compute_error(cfg)
            if np.linalg.norm(err[:3]) <= POS_TOL and np.linalg.norm(err[3:]) <= ORI_TOL:
                break
        return cfg.q.copy(), it

    return solve


def ikpy_solver(robot: RobotModel):
    """ikpy on each arm's chain from the MJCF, from keyframe ``initial``; returns the solver and
    the chains' FK check against MuJoCo (largest errors over both arms)."""
    ref = robot.keyframe("initial")
    chains = {side: arm_chain(robot, side) for side in robot.arms}
    checks = [fk_agreement(robot.model, c, IKPY_FK_CHECKS, seed=1) for c in chains.values()]
    fk_check = {
        "configurations_per_arm": IKPY_FK_CHECKS,
        "max_position_error_m": max(p for p, _ in checks),
        "max_rotation_error_rad": max(r for _, r in checks),
    }

    def solve(t: HandTarget):
        arm = chains[t.side]
        vector = arm.chain.inverse_kinematics(
            t.position,
            target_orientation=t.rotation,
            orientation_mode="all",
            initial_position=arm.chain_vector(ref),
        )
        return arm.qpos(vector, ref)

    return solve, fk_check


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=400, help="number of targets")
    parser.add_argument("--mink-targets", type=int, default=100, help="targets solved by mink")
    parser.add_argument("--ikpy-targets", type=int, default=100, help="targets solved by ikpy")
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()

    robot = RobotModel()
    targets, _ = fk_targets(robot, args.targets, args.seed)
    ik = HandIK(robot)
    rhythm = RhythmIK(ik)
    strict = RhythmIK(ik, reach_limited=False)
    ik_loose = HandIK(
        robot, position_tolerance=POS_TOL, orientation_tolerance=ORI_TOL, posture_tolerance=np.inf
    )

    # Warm up (imports, caches), then measure.
    for t in targets[:10]:
        rhythm.solve(t)
    four_t, four_r = timed(rhythm.solve, targets)
    python_t, python_r = timed_with_python_iteration(rhythm.solve, targets)
    strict_t, strict_r = timed(strict.solve, targets)
    plain_t, plain_r = timed(lambda t: ik.solve(t, frozen=scapula(t.side)), targets)
    loose_t, loose_r = timed(lambda t: ik_loose.solve(t, frozen=scapula(t.side)), targets)

    frozen_all = scapula("left") + scapula("right")
    t0 = time.perf_counter()
    batch_plain = ik.solve_many(targets, frozen=frozen_all)
    batch_plain_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    batch_four = rhythm.solve_many(targets)
    batch_four_s = time.perf_counter() - t0

    sub = targets[: args.mink_targets]
    mink_solve = mink_solver(robot, ik.orientation_weight, max_iterations=500)
    mink_solve(sub[0])
    mink_t, mink_r = timed(mink_solve, sub)
    n = len(sub)

    ik_sub = targets[: args.ikpy_targets]
    ikpy_solve, ikpy_fk = ikpy_solver(robot)
    ikpy_solve(ik_sub[0])
    ikpy_t, ikpy_r = timed(ikpy_solve, ik_sub)
    n_ikpy = len(ik_sub)

    results = {
        "targets": len(targets),
        "mink_targets": n,
        "ikpy_targets": n_ikpy,
        "acceptance_tolerance": {"position_m": POS_TOL, "orientation_rad": ORI_TOL},
        "hand_ik_tolerance": {
            "position_m": ik.position_tolerance,
            "orientation_rad": ik.orientation_tolerance,
        },
        "four_step": {
            **summary(
                four_t,
                [hand_ok(robot, r.final.qpos, t) for r, t in zip(four_r, targets, strict=True)],
            ),
            "first_stage_solve_rate": float(
                np.mean(
                    [
                        hand_ok(robot, r.fixed_scapula.qpos, t)
                        for r, t in zip(four_r, targets, strict=True)
                    ]
                )
            ),
            "clipped_rate": float(np.mean([bool(r.clipped) for r in four_r])),
            "reach_limited_rate": float(np.mean([r.reach_limited for r in four_r])),
        },
        "four_step_python_iteration": {
            **summary(python_t, [r.converged for r in python_r]),
            "identical_postures": all(
                np.array_equal(a.final.qpos, b.final.qpos)
                for a, b in zip(four_r, python_r, strict=True)
            ),
            "note": "the same solves with the iteration as the Python loop before it was "
            "compiled (tests/posture_dls_reference.py)",
        },
        "four_step_strict": summary(
            strict_t,
            [hand_ok(robot, r.final.qpos, t) for r, t in zip(strict_r, targets, strict=True)],
        ),
        "plain": summary(
            plain_t, [hand_ok(robot, r.qpos, t) for r, t in zip(plain_r, targets, strict=True)]
        ),
        "plain_same_tolerance": summary(
            loose_t, [hand_ok(robot, r.qpos, t) for r, t in zip(loose_r, targets, strict=True)]
        ),
        "mink": {
            **summary(
                mink_t, [hand_ok(robot, q, t) for (q, _), t in zip(mink_r, sub, strict=True)]
            ),
            "median_iterations": float(np.median([it for _, it in mink_r])),
            "solver": "daqp",
        },
        "ikpy": {
            **summary(ikpy_t, [hand_ok(robot, q, t) for q, t in zip(ikpy_r, ik_sub, strict=True)]),
            "optimizer": "least_squares (ikpy's default options)",
            "fk_check": ikpy_fk,
        },
        "batch": {
            "plain_ms_per_target": batch_plain_s / len(targets) * 1e3,
            "plain_solve_rate": float(
                np.mean(
                    [hand_ok(robot, r.qpos, t) for r, t in zip(batch_plain, targets, strict=True)]
                )
            ),
            "four_step_ms_per_target": batch_four_s / len(targets) * 1e3,
            "four_step_solve_rate": float(
                np.mean(
                    [
                        hand_ok(robot, r.final.qpos, t)
                        for r, t in zip(batch_four, targets, strict=True)
                    ]
                )
            ),
        },
        "plain_on_mink_targets_median_ms": float(np.median(plain_t[:n]) * 1e3),
        "plain_same_tolerance_on_mink_targets_median_ms": float(np.median(loose_t[:n]) * 1e3),
        "four_step_on_mink_targets_median_ms": float(np.median(four_t[:n]) * 1e3),
        "plain_on_ikpy_targets_median_ms": float(np.median(plain_t[:n_ikpy]) * 1e3),
    }
    mink_ms = results["mink"]["median_ms"]
    results["speedup_vs_mink"] = {
        "plain_same_tolerance": mink_ms / results["plain_same_tolerance_on_mink_targets_median_ms"],
        "plain": mink_ms / results["plain_on_mink_targets_median_ms"],
        "four_step": mink_ms / results["four_step_on_mink_targets_median_ms"],
        "plain_batch_amortised": mink_ms / results["batch"]["plain_ms_per_target"],
    }
    results["plain_speedup_vs_ikpy"] = (
        results["ikpy"]["median_ms"] / results["plain_on_ikpy_targets_median_ms"]
    )
    results["four_step_speedup_vs_python_iteration"] = (
        results["four_step_python_iteration"]["median_ms"] / results["four_step"]["median_ms"]
    )
    results["floors"] = {
        "four_step_median_ms_issue_16": 0.2,
        "four_step_median_ms": 1.0,
        "speedup_vs_mink": 10.0,
        "solve_rate": 0.995,
        "plain_speedup_vs_ikpy": 100.0,
    }
    results["meets_floors"] = {
        "four_step_median_ms_issue_16": results["four_step"]["median_ms"] <= 0.2,
        "four_step_10x_mink": results["speedup_vs_mink"]["four_step"] >= 10.0,
        "four_step_median_ms": results["four_step"]["median_ms"] <= 1.0,
        "four_step_solve_rate": results["four_step"]["solve_rate"] >= 0.995,
        "speedup_plain": results["speedup_vs_mink"]["plain"] >= 10.0,
        "speedup_plain_same_tolerance": results["speedup_vs_mink"]["plain_same_tolerance"] >= 10.0,
        "plain_at_least_100x_ikpy": results["plain_speedup_vs_ikpy"] >= 100.0,
    }
    results["environment"] = {
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "mink": metadata.version("mink"),
        "ikpy": metadata.version("ikpy"),
        "numpy": np.__version__,
        "cpus": __import__("os").cpu_count(),
    }
    atomic_write_json(OUT, results)
    print(f"four-step: {results['four_step']}")
    print(f"four-step, Python iteration: {results['four_step_python_iteration']}")
    print(f"four-step, strict rhythm: {results['four_step_strict']}")
    print(f"plain: {results['plain']}")
    print(f"plain (same tolerance as mink): {results['plain_same_tolerance']}")
    print(f"mink: {results['mink']}")
    print(f"ikpy: {results['ikpy']}")
    print(f"batch (amortised per target): {results['batch']}")
    print(f"speed-up vs mink: {results['speedup_vs_mink']}")
    print(f"plain speed-up vs ikpy: {results['plain_speedup_vs_ikpy']:.1f}")
    print(f"meets floors: {results['meets_floors']}")
    print(f"wrote {OUT.name}")


if __name__ == "__main__":
    main()
