"""The whole control chain on the ideal robot: rhythm IK -> geometric body image -> plant."""

import numpy as np
import pytest
import torch

from bodyimage.control.controller import BodyImageController
from bodyimage.experiments.learning import LearningConfig, PostureSolver, move_to, task_targets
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


def stretching_wires(image, compliance: float):
    """``image`` made to read the lengths as wires that stretch under tension, as a learned image
    does: f(l, t) = f_geo(l − compliance · t) (compliance in m/N), folded into each network's
    tension weights and hidden bias."""
    with torch.no_grad():
        for net in image.networks.values():
            n = net.n_muscles
            t_l = net.input_transform[:n, :n]
            t_t = torch.diagonal(net.input_transform[n:, n:])
            mean_t = net.input_mean[n:]
            w_l = net.hidden.weight[:, :n] @ t_l  # per metre of length
            net.hidden.weight[:, n:] -= compliance * w_l / t_t
            net.hidden.bias -= compliance * w_l @ mean_t
    image.mark_changed()
    return image


def test_closed_loop_refinements_bring_the_images_estimate_to_the_target(geometric):
    """An image whose answer depends on the tensions (wires that stretch 1 mm per 100 N) leaves
    its own estimate off θ* after open-loop refinements: the tensions move again after each
    re-command. Closing the loop on that estimate brings it nearer (seed 1)."""
    robot = geometric[0]
    image = stretching_wires(geometric[1].copy(), 1e-5)
    posture = PostureSolver(robot)
    learned = robot.qpos_index(robot.learned_joint_names)
    residual = {}
    for closed in (False, True):
        plant = Plant(1, wheel="removed")
        plant.initial_posture()
        controller = BodyImageController(image, robot)
        rng = np.random.default_rng(5)
        left = []
        for pair in task_targets(rng, 3, LearningConfig()):
            theta = posture.solve(pair)
            move_to(plant, controller, theta, 1.0, refinements=3, closed_loop=closed)
            s = plant.sensors()
            left.append(image.joint_angles_qpos(s.lengths, s.tensions)[learned] - theta[learned])
        plant.close()
        residual[closed] = float(np.degrees(np.sqrt(np.mean(np.square(left)))))
    print(residual)
    assert residual[True] < 0.5 * residual[False], residual
