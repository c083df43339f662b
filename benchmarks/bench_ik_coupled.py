"""Speed and reach of the coupled rhythm procedure against the paper's four steps.

Targets: forward kinematics of postures within the joint ranges and exactly on the rhythm (each
arm joint outside the scapula uniform in its range, a partner's narrowed to where A × it keeps
its scapula joint within range; each coupled scapula joint A × its partner; the other scapula
joints at keyframe ``initial``), position and orientation, body frame. Robots: Kengoro and the
second test robot with the issue's narrow ±30° wrist (``tests/data/other_robot`` edited).
Measured one target at a time from keyframe ``initial``: the median wall time of
``RhythmIK.solve`` with ``procedure="paper"`` (the four steps, the default) and ``"coupled"``,
and how many targets each reaches within 0.1 mm and 0.1° by forward kinematics.

Run: ``python benchmarks/bench_ik_coupled.py [--targets N]``; writes
benchmarks/results/ik_coupled.json.
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

import numpy as np

from bodyimage.io import atomic_write_json
from bodyimage.posture import HandIK, HandTarget, RhythmIK
from bodyimage.robot.model import RobotModel

ROOT = Path(__file__).resolve().parents[1]
OTHER = ROOT / "tests" / "data" / "other_robot"
OUT = Path(__file__).parent / "results" / "ik_coupled.json"
POS_TOL = 1e-4  # m
ORI_TOL = float(np.radians(0.1))  # rad


def narrow_wrist(folder: Path) -> RobotModel:
    """The second test robot with both wrist joints' ranges ±30°."""
    xml = (OTHER / "other.xml").read_text()
    xml = re.sub(r'(<joint name="wrist_(turn|bend)"[^>]*range=")[^"]*"', r'\1-30 30"', xml)
    (folder / "narrow.xml").write_text(xml)
    toml = (OTHER / "other.toml").read_text().replace('model = "other.xml"', 'model = "narrow.xml"')
    (folder / "narrow.toml").write_text(toml)
    return RobotModel.from_file(folder / "narrow.toml")


def rhythm_targets(robot: RobotModel, n: int, seed: int) -> list[HandTarget]:
    """``n`` targets of postures within the ranges and on the rhythm, the arms in turn."""
    rng = np.random.default_rng(seed)
    ratio, base, out = robot.rhythm_ratio, robot.keyframe("initial"), []
    for i in range(n):
        side = robot.arms[i % len(robot.arms)]
        free = [j for j in robot.arm_joints(side) if j not in robot.scapula_joints(side)]
        lim = {j: list(r) for j, r in zip(free, robot.joint_limits(free), strict=True)}
        for scap, partner in robot.rhythm_pairs(side):
            lo, hi = sorted(robot.joint_limits([scap])[0] / ratio)
            lim[partner] = [max(lim[partner][0], lo), min(lim[partner][1], hi)]
        q = base.copy()
        for j in free:
            q[robot.qpos_index([j])[0]] = rng.uniform(*lim[j])
        for scap, partner in robot.rhythm_pairs(side):
            q[robot.qpos_index([scap])[0]] = ratio * q[robot.qpos_index([partner])[0]]
        pos, rot = robot.site_pose(q, robot.hand_site(side))
        out.append(HandTarget.from_pose(side, pos, rot))
    return out


def reached(robot: RobotModel, t: HandTarget, q: np.ndarray) -> bool:
    pos, rot = robot.site_pose(q, robot.hand_site(t.side))
    cos = (np.trace(t.rotation.T @ rot) - 1.0) / 2.0
    ori = float(np.arccos(np.clip(cos, -1.0, 1.0)))
    return float(np.linalg.norm(pos - t.position)) <= POS_TOL and ori <= ORI_TOL


def measure(robot: RobotModel, targets: list[HandTarget]) -> dict:
    ik = HandIK(robot)
    out = {"targets": len(targets)}
    for procedure in ("paper", "coupled"):
        rhythm = RhythmIK(ik, procedure=procedure)
        rhythm.solve(targets[0])  # compiled code loaded, caches warm
        times, ok = [], []
        for t in targets:
            start = time.perf_counter()
            result = rhythm.solve(t)
            times.append(time.perf_counter() - start)
            ok.append(result.converged and reached(robot, t, result.qpos))
        out[procedure] = {
            "median_ms": float(np.median(times) * 1e3),
            "p90_ms": float(np.percentile(times, 90) * 1e3),
            "reached": int(sum(ok)),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=400)
    parser.add_argument("--seed", type=int, default=28)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        robots = {"kengoro": RobotModel(), "narrow_wrist": narrow_wrist(Path(tmp))}
        summary = {
            name: measure(robot, rhythm_targets(robot, args.targets, args.seed))
            for name, robot in robots.items()
        }
    OUT.parent.mkdir(exist_ok=True)
    atomic_write_json(OUT, summary)
    for name, row in summary.items():
        for procedure in ("paper", "coupled"):
            r = row[procedure]
            print(
                f"{name:13s} {procedure:8s} reached {r['reached']}/{row['targets']}, "
                f"median {r['median_ms']:.3f} ms, p90 {r['p90_ms']:.3f} ms"
            )


if __name__ == "__main__":
    main()
