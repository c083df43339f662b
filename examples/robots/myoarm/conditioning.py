"""How well MyoArm's muscle lengths determine its joint angles, along the humerus's elevation:
the reason for the pretraining domain in ``myoarm.toml`` (``body_image.domain_deg``).

For postures drawn as pretraining draws them over the joint ranges (the independent joints
uniform, the coupled ones on the equalities), the Jacobian of the group's 32 muscle lengths in
its 7 independent joints (central differences through the couplings, m/rad) and its smallest
singular value: the length change of the least visible joint motion. Where it falls, joint
angles are a poor function of muscle lengths (at shoulder_elv_r = 0 none: the plane of
elevation then turns nothing). Prints its median per 10° bin of ``shoulder_elv_r``, in mm/rad.

Usage: ``python conditioning.py [--robot myoarm.toml] [--postures 1500]`` (after
``write_model.py``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bodyimage.robot.model import RobotModel
from bodyimage.robot.muscles import GeometricMuscleModel
from bodyimage.selfimage.pretrain import PretrainConfig, sample_group_postures

HERE = Path(__file__).resolve().parent
#: The joint the postures are binned along, and the bin width, degrees.
ALONG, BIN_DEG = "shoulder_elv_r", 10
STEP = 1e-5  # rad, central differences


def smallest_singular_values(robot: RobotModel, q: np.ndarray, group: str) -> np.ndarray:
    """Smallest singular value (m/rad) of the group's muscle-length Jacobian in the arm's
    independent joints at each posture of ``q`` (N, nq)."""
    g = robot.groups[group]
    geo = GeometricMuscleModel(robot)
    coupled = {c.joint for c in robot.couplings(g.side)}
    free = robot.qpos_index([j for j in g.joints if j not in coupled])
    out = []
    for x in q:
        columns = []
        for i in free:
            plus, minus = x.copy(), x.copy()
            plus[i] += STEP
            minus[i] -= STEP
            ends = robot.satisfy_couplings(np.stack([plus, minus]))
            lengths = geo.lengths(ends, g.muscles)
            columns.append((lengths[0] - lengths[1]) / (2 * STEP))
        out.append(np.linalg.svd(np.array(columns).T, compute_uv=False)[-1])
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", type=Path, default=HERE / "myoarm.toml")
    parser.add_argument("--postures", type=int, default=1500)
    args = parser.parse_args()
    robot = RobotModel.from_file(args.robot)
    group = next(iter(robot.groups))
    # Over the joint ranges, not the description's narrowed domain: the domain is what this
    # measures.
    config = PretrainConfig.for_robot(robot, range_overrides=())
    q = sample_group_postures(
        robot, robot.groups[group], args.postures, "range", config, np.random.default_rng(5)
    )
    sigma = smallest_singular_values(robot, q, group) * 1e3
    along = np.degrees(q[:, robot.qpos_index([ALONG])[0]])
    print(f"smallest singular value of the {group} group's length Jacobian, mm/rad")
    print(f"{ALONG:>20s}  postures  median")
    for low in range(0, 180, BIN_DEG):
        hit = (along >= low) & (along < low + BIN_DEG)
        if hit.any():
            band = f"[{low}, {low + BIN_DEG})"
            print(f"{band:>20s}  {hit.sum():8d}  {np.median(sigma[hit]):6.1f}")


if __name__ == "__main__":
    main()
