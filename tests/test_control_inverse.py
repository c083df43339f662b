"""Body-image inverse and the controller: (l*, t*) maps back to θ*; commands are complete."""

import numpy as np
import pytest

from bodyimage.control import BodyImageController, inverse_lengths
from bodyimage.exceptions import InvalidInputError
from bodyimage.selfimage import pretraining_domain
from selfimage_helpers import cache_dir, pretrained, task_postures


@pytest.fixture(scope="module")
def image(robot, request):
    return pretrained(robot, cache_dir(request))


@pytest.fixture(scope="module")
def controller(image):
    return BodyImageController(image)


def test_inverse_then_forward_reproduces_target(controller, image, robot):
    lim = pretraining_domain(robot)
    rng = np.random.default_rng(11)
    postures = list(task_postures(robot, 40, 0.15, seed=5))
    postures += list(rng.uniform(lim[:, 0], lim[:, 1], (20, robot.model.nq)))
    worst = 0.0
    for q in postures:
        cmd = controller.command(q)
        angles = image.joint_angles(cmd.lengths, cmd.tensions)
        for name, a in angles.items():
            worst = max(worst, np.degrees(np.abs(a - q[image.qpos_index(name)])).max())
    assert worst <= 0.05, worst


def test_inverse_stays_near_geometric_prior(controller, image, robot, muscles):
    q = robot.keyframe("initial")
    cmd = controller.command(q)
    l_geo = muscles.lengths(q)
    # The pretrained net is within ~0.1 degree here: millimetre-scale corrections at most.
    assert np.abs(cmd.lengths - l_geo).max() < 2e-3
    # Minimum change: a bigger correction than needed would not be chosen.
    net = image.numpy_networks()["left_arm"]
    g = robot.groups["left_arm"]
    mi, ji = robot.muscle_index(g.muscles), robot.qpos_index(g.joints)
    res = inverse_lengths(net, q[ji], cmd.tensions[mi], l_geo[mi])
    shifted = inverse_lengths(net, q[ji], cmd.tensions[mi], l_geo[mi] + 0.003)
    assert np.linalg.norm(res.lengths - l_geo[mi]) < np.linalg.norm(shifted.lengths - l_geo[mi])


def test_inverse_moves_lengths_to_fix_a_biased_network(image, robot, muscles):
    q = robot.keyframe("initial")
    g = robot.groups["right_arm"]
    mi, ji = robot.muscle_index(g.muscles), robot.qpos_index(g.joints)
    net = image.numpy_networks()["right_arm"]
    biased = type(net)(net.w1, net.b1, net.w2, net.b2 + np.radians(2.0), net.n_muscles)
    t = np.full(len(mi), 40.0)
    res = inverse_lengths(biased, q[ji], t, muscles.lengths(q)[mi], iterations=10)
    assert np.degrees(np.abs(res.error)).max() < 1e-3
    assert np.degrees(np.abs(biased.angles(res.lengths, t) - q[ji])).max() < 1e-3
    assert np.abs(res.lengths - muscles.lengths(q)[mi]).max() > 1e-4


def test_command_contents(controller, robot):
    q = robot.keyframe("initial").copy()
    q[robot.qpos_index("left_wrist_pitch")] = 0.3
    cmd = controller.command(q, load={"right": [0.0, 0.0, -20.0]})
    assert cmd.lengths.shape == (robot.model.ntendon,) and cmd.tensions.shape == cmd.lengths.shape
    assert cmd.feasible
    assert np.all(cmd.tensions >= 20.0 - 1e-9) and np.all(cmd.tensions <= 250.0 + 1e-9)
    assert cmd.servo_angles.shape == (6,)
    np.testing.assert_allclose(cmd.servo_angles, q[robot.qpos_index(cmd.servo_joints)])
    assert cmd.servo_joints[2] == "left_wrist_pitch" and cmd.servo_angles[2] == 0.3
    unloaded = controller.command(q)
    right = robot.muscle_index(robot.groups["right_arm"].muscles)
    assert unloaded.tensions[right].sum() < cmd.tensions[right].sum()
    as_dict = controller.command({"left_elbow_pitch": -1.5})
    q2 = robot.keyframe("initial")
    q2[robot.qpos_index("left_elbow_pitch")] = -1.5
    np.testing.assert_allclose(as_dict.lengths, controller.command(q2).lengths)


def test_servo_offsets_shift_the_servo_commands_within_range(image, robot):
    shifted = image.copy()
    shifted.servo_offsets[:] = np.radians([0.5, -0.3, -0.8, 0.0, 0.2, 10.0])
    q = robot.keyframe("initial").copy()
    idx = robot.qpos_index(shifted.servo_joints)
    q[idx[5]] = robot.joint_limits([shifted.servo_joints[5]])[0, 1]  # at its upper bound
    plain, moved = BodyImageController(image).command(q), BodyImageController(shifted).command(q)
    np.testing.assert_allclose(
        moved.servo_angles[:5] - plain.servo_angles[:5], shifted.servo_offsets[:5]
    )
    assert moved.servo_angles[5] == q[idx[5]]  # clipped to the range
    np.testing.assert_array_equal(moved.lengths, plain.lengths)  # muscles unchanged


def test_measured_tensions_are_used(controller, robot, image):
    q = robot.keyframe("initial")
    measured = np.full(robot.model.ntendon, 60.0)
    cmd = controller.command(q, measured_tensions=measured)
    angles = image.joint_angles(cmd.lengths, measured)
    for name, a in angles.items():
        assert np.degrees(np.abs(a - q[image.qpos_index(name)])).max() <= 0.05
    with pytest.raises(InvalidInputError, match="shape"):
        controller.command(q, measured_tensions=np.ones(3))


def test_out_of_range_target_is_rejected(controller, robot):
    q = robot.keyframe("initial").copy()
    q[robot.qpos_index("right_elbow_pitch")] = 0.5
    with pytest.raises(InvalidInputError, match="right_elbow_pitch"):
        controller.command(q)


def test_closed_loop_aim_moves_by_what_the_image_says_is_left(controller, robot, image):
    """The residual is θ* − θ̂ on the learned joints (θ̂: the image at the measured lengths and
    tensions), 0 on the servo joints; the aim moves by gain × residual within the ranges."""
    theta = robot.keyframe("initial")
    cmd = controller.command(theta)
    learned = robot.qpos_index(robot.learned_joint_names)
    servo = robot.qpos_index(robot.servo_joint_names)
    # Lengths 1 mm longer than commanded: the image says the robot is elsewhere.
    lengths, tensions = cmd.lengths + 1e-3, cmd.tensions
    seen = image.joint_angles_qpos(lengths, tensions)
    residual = controller.own_residual(theta, lengths, tensions)
    assert np.abs(residual[learned] - (theta - seen)[learned]).max() < 1e-12
    assert np.degrees(np.abs(residual[learned]).max()) > 0.05
    assert np.array_equal(residual[servo], np.zeros(len(servo)))
    lim = robot.joint_limits()
    aim = controller.closed_loop_aim(theta, residual, gain=0.5)
    assert np.abs(aim - np.clip(theta + 0.5 * residual, lim[:, 0], lim[:, 1])).max() < 1e-12
    # Where the image already sees θ*, nothing is left.
    at_command = image.joint_angles_qpos(cmd.lengths, tensions)
    assert np.abs(controller.own_residual(at_command, cmd.lengths, tensions)).max() < 1e-12
    # A far-off estimate pushes the aim to the joint limits, not beyond.
    far = controller.closed_loop_aim(theta, controller.own_residual(lim[:, 1], lengths, tensions))
    assert np.all(far[learned] <= lim[learned, 1] + 1e-12)


def test_inverse_reaches_what_the_network_can_produce(image, robot, muscles):
    """θ* = f(l, t) for lengths 4 mm (RMS) off the geometric prior, 50 postures: the inverse finds
    lengths that give θ* within 1e-4 rad on (nearly) all. Full Gauss–Newton steps from the prior
    cycle on a curved network (10 of these 50 missed without the line search)."""
    net = image.numpy_networks()["right_arm"]
    g = robot.groups["right_arm"]
    mi = robot.muscle_index(g.muscles)
    lim = robot.joint_limits()
    rng = np.random.default_rng(0)
    missed = 0
    for _ in range(50):
        q = np.clip(robot.keyframe("initial") + rng.normal(0, 0.1, robot.model.nq), *lim.T)
        prior = muscles.lengths(q)[mi]
        tensions = 40.0 + rng.uniform(0.0, 60.0, len(mi))
        theta = net.angles(prior + rng.normal(0.0, 0.004, len(mi)), tensions)
        res = inverse_lengths(net, theta, tensions, prior)
        assert np.abs(res.error).max() <= np.abs(theta - net.angles(prior, tensions)).max()
        missed += np.abs(res.error).max() > 1e-4
    assert missed <= 2, missed
