"""Posture generation for your own hand targets: the scapulohumeral-rhythm IK from Python.

    python examples/posture_for_your_targets.py

Targets are poses of a hand's grip site in the body frame (the chest: x forward, y left, z up),
metres, quaternions [w, x, y, z]; docs/formats.md has the same as a JSON file for `bodyimage ik`.
"""

import numpy as np

from bodyimage.posture import HandTarget, RhythmIK, failure_reason

ik = RhythmIK()  # A = 1/2.7, the paper's ratio; RhythmIK(ratio=0.5) for another
robot = ik.robot
targets = [
    HandTarget("left", [0.38, 0.185, -0.17], [0.6428, 0.0, -0.766, 0.0]),  # wheel grip, 9 o'clock
    HandTarget("right", [0.35, -0.15, -0.05]),  # position only
    HandTarget("left", [1.0, 0.2, 0.0]),  # 1 m ahead: out of reach
]
for i, target in enumerate(targets):
    result = ik.solve(target)
    if not result.converged:
        print(f"target {i}: not reached ({failure_reason(ik, target, result)})")
        continue
    angles = robot.as_dict(result.qpos, robot.arm_joints(target.side))
    shown = ", ".join(f"{name} {np.degrees(rad):+.1f} deg" for name, rad in angles.items())
    print(f"target {i} ({target.side} arm, rhythm scale {result.rhythm_scale:.2f}): {shown}")
