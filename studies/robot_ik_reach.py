"""Posture generation on any robot description: FK targets back through ``bodyimage ik``.

Random reachable postures of each arm (scapula at keyframe ``initial``, every other arm joint
uniform in the middle 80 % of its range, ``posture.target.fk_targets``), their hand poses by
forward kinematics, then the command line's rhythm IK (``bodyimage --robot FILE ik``); each
result's joint angles go through forward kinematics again and count as reached within 0.1 mm
and 0.1 deg. Writes ``benchmarks/results/robot_ik_reach_<robot>.json``::

    python studies/robot_ik_reach.py --robot tests/data/other_robot/other.toml --targets 1000
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bodyimage.posture.target import fk_targets
from bodyimage.robot.model import RobotModel

RESULTS = Path(__file__).parent / "results"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", type=Path, default=None, help="robot description (TOML)")
    parser.add_argument("--targets", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()
    robot = RobotModel() if args.robot is None else RobotModel.from_file(args.robot)
    targets, _ = fk_targets(robot, args.targets, seed=args.seed)
    entries = [
        {"arm": t.side, "position": t.position.tolist(), "quaternion": t.quaternion.tolist()}
        for t in targets
    ]
    with tempfile.TemporaryDirectory() as tmp:
        path, out = Path(tmp) / "targets.json", Path(tmp) / "result.json"
        path.write_text(json.dumps({"format_version": 1, "targets": entries}))
        command = [sys.executable, "-m", "bodyimage"]
        if args.robot is not None:
            command += ["--robot", str(args.robot)]
        start = time.perf_counter()
        subprocess.run([*command, "ik", "--input", str(path), "-o", str(out)], check=True)
        seconds = time.perf_counter() - start
        results = json.loads(out.read_text())["results"]
    position_mm, orientation_deg = [], []
    for target, record in zip(targets, results, strict=True):
        q = robot.as_qpos(record["joint_angles_rad"])
        pos, rot = robot.site_pose(q, robot.hand_site(target.side))
        position_mm.append(1000.0 * float(np.linalg.norm(pos - target.position)))
        cos = (np.trace(target.rotation.T @ rot) - 1.0) / 2.0
        orientation_deg.append(float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))))
    reached = [p <= 0.1 and o <= 0.1 for p, o in zip(position_mm, orientation_deg, strict=True)]
    summary = {
        "robot": robot.name,
        "description": None if args.robot is None else str(args.robot),
        "targets": len(targets),
        "seed": args.seed,
        "reached": int(sum(reached)),
        "reached_share": float(np.mean(reached)),
        "converged": int(sum(r["converged"] for r in results)),
        "rhythm_limited": int(sum(r["rhythm_scale"] < 1.0 for r in results)),
        "position_error_mm_max": float(max(position_mm)),
        "orientation_error_deg_max": float(max(orientation_deg)),
        "seconds": seconds,
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"robot_ik_reach_{robot.name}.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
