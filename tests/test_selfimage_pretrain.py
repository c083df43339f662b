"""Pretraining on the geometric model: accuracy over the task region and the ranges."""

import numpy as np
import pytest

from bodyimage.selfimage import PretrainConfig, evaluate_geometric, geometric_samples
from bodyimage.selfimage.pretrain import pretraining_domain, sample_group_postures
from selfimage_helpers import cache_dir, pretrained


@pytest.fixture(scope="module")
def image(robot, request):
    return pretrained(robot, cache_dir(request))


def test_pretrained_reproduces_geometric_joint_angles(image):
    errors = evaluate_geometric(image, n=2000, salt=1)
    for region in ("task", "range"):
        for group, rms in errors[region].items():
            assert rms <= 0.3, f"{region} {group}: {rms:.3f} deg RMS"
    # The task region is what the robot uses; it is learned much more tightly.
    assert errors["task"]["all"] <= 0.15


def test_pretrained_ignores_tension(image, robot):
    g = robot.groups["left_arm"]
    s = geometric_samples(robot, g, 500, "task", salt=2)
    low = image.group_angles("left_arm", s.lengths, np.full_like(s.tensions, 20.0))
    high = image.group_angles("left_arm", s.lengths, np.full_like(s.tensions, 250.0))
    assert np.degrees(np.abs(high - low)).max() < 0.5
    assert np.degrees(np.sqrt(np.mean((high - low) ** 2))) < 0.1


def test_samples_are_deterministic_and_mirrored(robot):
    left, right = robot.groups["left_arm"], robot.groups["right_arm"]
    a = geometric_samples(robot, left, 50, "range", salt=0)
    b = geometric_samples(robot, left, 50, "range", salt=0)
    c = geometric_samples(robot, left, 50, "range", salt=1)
    d = geometric_samples(robot, right, 50, "range", salt=0)
    np.testing.assert_array_equal(a.lengths, b.lengths)
    assert not np.allclose(a.angles, c.angles)
    # The nominal model is mirror-symmetric: the same angles give the same lengths.
    np.testing.assert_array_equal(a.angles, d.angles)
    np.testing.assert_allclose(a.lengths, d.lengths, atol=1e-12)
    other = geometric_samples(robot, left, 50, "range", PretrainConfig(seed=1))
    assert not np.allclose(a.angles, other.angles)


def test_domain_keeps_away_from_the_shoulder_singularity(robot):
    lim = pretraining_domain(robot)
    i = robot.qpos_index("left_shoulder_pitch")[0]
    assert lim[i, 0] == pytest.approx(np.radians(-60.0))
    q = sample_group_postures(robot, robot.groups["left_arm"], 2000, "range")
    assert q[:, i].min() >= lim[i, 0] and q[:, i].max() <= lim[i, 1]
    task = sample_group_postures(robot, robot.groups["left_arm"], 2000, "task")
    dist = np.abs(task - robot.keyframe("initial"))
    assert np.median(dist[:, i]) < 0.2  # dense around the task posture


def test_a_network_that_cannot_fit_its_group_is_warned_about(robot):
    from bodyimage.selfimage.pretrain import FIT_WARNING_DEG, PretrainConfig, pretrain

    tiny = PretrainConfig.for_robot(
        robot, hidden=1, range_samples=300, task_samples=100, adam_epochs=1, lbfgs_iterations=0
    )
    with pytest.warns(UserWarning, match="left_arm .*worse than 0.5°") as caught:
        _, report = pretrain(robot, tiny)
    assert len(caught) == 1  # one warning naming every poor group
    assert all(rms > FIT_WARNING_DEG for rms in report.train_rms_deg.values())
