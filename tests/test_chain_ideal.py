"""The whole control chain on the ideal robot: rhythm IK -> geometric body image -> plant."""

import numpy as np
import pytest

from bodyimage.control.controller import BodyImageController
from bodyimage.experiments.learning import LearningConfig, task_targets
from bodyimage.loop import PostureSolver, move_to
from bodyimage.robot.model import SIDES, RobotModel
from bodyimage.sim.oracle import Oracle
from bodyimage.sim.plant import Plant
from selfimage_helpers import cache_dir, pretrained


@pytest.fixture(scope="module")
def geometric(request):
    robot = RobotModel()
    return robot, pretrained(robot, cache_dir(request))


def test_ideal_robot_reaches_hand_targets_within_3mm(geometric):
    robot, image = geometric
    plant = Plant(0, ideal=True, wheel="removed")
    plant.initial_posture(rng_placement=False)  # the ideal check: no person's placement error
    oracle = Oracle(plant)
    controller = BodyImageController(image, robot)
    posture = PostureSolver(robot)
    rng = np.random.default_rng(4)
    errors, tensions = [], []
    for pair in task_targets(rng, 6, LearningConfig(offset_m=0.015, wheel_range_deg=15)):
        theta = posture.solve(pair)
        assert theta is not None
        cmd = move_to(plant, controller, theta, 1.2)
        assert cmd.feasible  # planned tensions within [t_min, t_max]
        lo, hi = controller.limits.minimum, controller.limits.maximum
        assert cmd.tensions.min() >= lo - 1e-6 and cmd.tensions.max() <= hi + 1e-6
        for side in SIDES:
            pos, _ = oracle.hand_pose(side)
            errors.append(1000 * np.linalg.norm(pos - pair[side].position))
        tensions.append(oracle.true_tensions())
    plant.close()
    assert max(errors) < 3.0, errors
    assert np.max(tensions) <= 300.0  # never at the muscle unit's limit
