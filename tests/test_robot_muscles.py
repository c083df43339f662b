"""Geometric muscle model: lengths, moment arms, anatomical actions and positive spanning."""

import mujoco
import numpy as np
import pytest

from bodyimage.robot.muscles import positively_spans

# (muscle, joint, sign of the moment arm) for each muscle's anatomical action. Joint signs:
# roll + = elevation/abduction, pitch - = flexion, yaw + = retraction/external rotation.
ACTIONS = [
    ("deltoid_middle", "shoulder_roll", +1),  # abducts
    ("biceps", "elbow_pitch", -1),  # flexes the elbow
    ("brachialis", "elbow_pitch", -1),
    ("triceps_long", "elbow_pitch", +1),  # extends the elbow
    ("triceps_lateral", "elbow_pitch", +1),
    ("serratus_anterior", "scapula_yaw", -1),  # protracts
    ("rhomboid", "scapula_yaw", +1),  # retracts
    ("trapezius_upper", "scapula_roll", +1),  # elevates
    ("trapezius_lower_1", "scapula_roll", -1),  # depresses
    ("trapezius_lower_2", "scapula_roll", -1),
    ("supraspinatus", "shoulder_roll", +1),  # abducts
    ("infraspinatus", "shoulder_yaw", +1),  # rotates externally
    ("subscapularis", "shoulder_yaw", -1),  # rotates internally
    ("deltoid_anterior", "shoulder_pitch", -1),  # flexes the shoulder
    ("deltoid_posterior", "shoulder_pitch", +1),  # extends the shoulder
    ("teres_major", "shoulder_roll", -1),  # adducts
]


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("key", ["home", "initial"])
@pytest.mark.parametrize(("muscle", "joint", "sign"), ACTIONS)
def test_moment_arm_sign_is_anatomical(robot, muscles, side, key, muscle, joint, sign):
    arm = muscles.moment_arms(robot.keyframe(key), (f"{side}_{muscle}",), (f"{side}_{joint}",))
    assert sign * arm[0, 0] > 1e-3, f"{muscle} about {joint}: {arm[0, 0] * 1000:.2f} mm"


def test_moment_arms_match_finite_differences(robot, muscles, rng):
    lim = robot.joint_limits()
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(20, robot.model.nq))
    _, arms = muscles.lengths_and_moment_arms(q)
    h = 1e-6
    for j in range(robot.model.nq):
        dq = np.zeros(robot.model.nq)
        dq[j] = h
        fd = -(muscles.lengths(q + dq) - muscles.lengths(q - dq)) / (2 * h)
        np.testing.assert_allclose(arms[:, :, j], fd, atol=1e-6, rtol=0)


def test_fast_lengths_equal_mujoco_tendon_lengths(robot, muscles, rng):
    lim = robot.joint_limits()
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(50, robot.model.nq))
    data = mujoco.MjData(robot.model)
    fast = muscles.lengths(q)
    for i in range(len(q)):
        data.qpos[:] = q[i]
        mujoco.mj_fwdPosition(robot.model, data)
        np.testing.assert_allclose(fast[i], data.ten_length, atol=1e-12)
    lengths, _ = muscles.lengths_and_moment_arms(q)
    np.testing.assert_allclose(lengths, fast, atol=1e-12)


def test_lengths_are_physical(robot, muscles):
    lengths = muscles.lengths(robot.keyframe("initial"))
    assert np.all(lengths > 0.03) and np.all(lengths < 0.6)


def test_group_muscles_depend_only_on_group_joints(robot, muscles, rng):
    """Scapula muscles see only scapula joints; arm muscles only shoulder and elbow."""
    q = robot.keyframe("initial")
    arms = muscles.moment_arms(q)
    for group in robot.groups.values():
        rows = robot.muscle_index(group.muscles)
        others = np.setdiff1d(np.arange(robot.model.nq), robot.qpos_index(group.joints))
        assert np.abs(arms[np.ix_(rows, others)]).max() < 1e-12, group.name


def test_positively_spans_decides_correctly():
    eye = np.eye(3)
    assert positively_spans(np.vstack([eye, -eye]))  # ± every axis
    assert positively_spans(np.vstack([eye, -np.ones((1, 3))]))  # simplex
    assert not positively_spans(eye)  # no negative torques
    planar = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]])
    assert not positively_spans(planar)  # no torque about z at all
    assert not positively_spans(np.vstack([eye, [[-1.0, -1.0, 0.0]]]))  # -z missing


def _sample(robot, group, center, half_width, n, rng):
    idx = robot.qpos_index(group.joints)
    lim = robot.joint_limits(group.joints)
    lo = np.maximum(lim[:, 0], center[idx] - half_width)
    hi = np.minimum(lim[:, 1], center[idx] + half_width)
    q = np.tile(center, (n, 1))
    q[:, idx] = rng.uniform(lo, hi, size=(n, len(idx)))
    return q


@pytest.mark.parametrize("group_name", ["left_scapula", "left_arm", "right_scapula", "right_arm"])
def test_groups_positively_span_around_initial(robot, muscles, group_name):
    group = robot.group(group_name)
    rng = np.random.default_rng(7)
    q = _sample(robot, group, robot.keyframe("initial"), np.radians(20), 500, rng)
    ok = [positively_spans(a) for a in muscles.group_moment_arms(q, group)]
    assert np.mean(ok) == 1.0


@pytest.mark.parametrize("group_name", ["left_scapula", "left_arm", "right_scapula", "right_arm"])
def test_groups_positively_span_over_joint_ranges(robot, muscles, group_name):
    group = robot.group(group_name)
    rng = np.random.default_rng(8)
    q = _sample(robot, group, robot.keyframe("initial"), np.inf, 1000, rng)
    ok = [positively_spans(a) for a in muscles.group_moment_arms(q, group)]
    assert np.mean(ok) >= 0.95, np.mean(ok)
