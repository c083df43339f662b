"""Teacher screening: wrong estimates are rejected per reason, clean ones pass."""

from __future__ import annotations

import numpy as np

from bodyimage.robot.muscles import GeometricMuscleModel
from bodyimage.selfimage.screening import RobustThreshold, TeacherScreen
from selfimage_helpers import cache_dir, pretrained


def test_threshold_follows_the_residuals_robustly():
    t = RobustThreshold(k=4.0, floor=0.0, prior=1.0, window=50, min_samples=10)
    assert t.limit() == 1.0  # the prior until enough residuals
    rng = np.random.default_rng(0)
    for r in np.abs(rng.normal(0.02, 0.005, 40)):
        t.add(r)
    clean = t.limit()
    assert 0.03 < clean < 0.06
    for _ in range(10):  # a burst of gross outliers (20 %) hardly moves it
        t.add(5.0)
    assert t.limit() < 1.5 * clean
    assert len(t.values) == 50


def _clean_estimates(robot, image, seed: int, count: int):
    """``count`` commanded postures of the right arm near the initial one, each with its muscle
    lengths and tensions and an estimate as the robot believes it plus the estimate's noise."""
    muscles = GeometricMuscleModel(robot)
    rng = np.random.default_rng(seed)
    q0 = robot.keyframe("initial")
    arm = robot.qpos_index(robot.arm_joints("right"))
    for _ in range(count):
        theta = q0.copy()
        theta[arm] += rng.normal(0.0, np.radians(3.0), len(arm))
        lengths = muscles.lengths(theta)
        tensions = np.full(len(lengths), 40.0)
        estimate = image.joint_angles_qpos(lengths, tensions, base=theta)  # as the robot believes
        estimate[arm] += rng.normal(0.0, np.radians(0.5), len(arm))  # the estimate's noise
        yield theta, lengths, tensions, estimate


def test_screen_rejects_the_outliers_of_issue_12(robot, request):
    """Six estimates with +29° shoulder pitch or +17° wrist pitch among clean ones."""
    image = pretrained(robot, cache_dir(request))
    screen = TeacherScreen(image, robot)
    shoulder, wrist = (
        robot.qpos_index("right_shoulder_pitch"),
        robot.qpos_index("right_wrist_pitch"),
    )
    outcomes = []
    for k, (theta, lengths, tensions, estimate) in enumerate(_clean_estimates(robot, image, 1, 40)):
        wrong = k >= 20 and k % 3 == 0  # six outliers, after the thresholds have settled
        if wrong:
            estimate[shoulder if k % 2 else wrist] += np.radians(29.0 if k % 2 else 17.0)
        outcomes.append((wrong, screen.check("right", estimate, theta, lengths, tensions)))
    assert [r for w, r in outcomes if w] and all(r is not None for w, r in outcomes if w)
    assert sum(r is not None for w, r in outcomes if not w) <= 1
    assert screen.rejected["vision"] == 0
    assert screen.rejected["body_image_and_command"] >= 6
    assert screen.check("left", None, robot.keyframe("initial"), lengths, tensions) == "vision"
    summary = screen.summary()
    assert summary["rejected"]["vision"] == 1 and summary["accepted"] == screen.accepted
    resumed = TeacherScreen(image, robot, state=screen.state())
    assert resumed.state() == screen.state()


def test_an_estimate_that_disagrees_with_one_reference_only_is_used(robot, request):
    """Where the body image is still wrong, an estimate that agrees with the command is the
    correction learning needs; one that agrees with what the robot senses, away from a command
    it missed, is right too. Only disagreeing with both rejects."""
    image = pretrained(robot, cache_dir(request))
    screen = TeacherScreen(image, robot)
    shoulder = robot.qpos_index("right_shoulder_pitch")
    off = np.radians(15.0)
    outcomes = {}
    for k, (theta, lengths, tensions, estimate) in enumerate(_clean_estimates(robot, image, 2, 30)):
        command = theta.copy()
        case = {20: "image_off", 23: "command_missed", 26: "both"}.get(k)
        if case == "image_off":  # the robot is where it was told; the image thinks otherwise
            command[shoulder] = estimate[shoulder] = estimate[shoulder] + off
        elif case == "command_missed":  # the robot, and what it senses, fell short of θ*
            command[shoulder] += off
        elif case == "both":
            estimate[shoulder] += off
        result = screen.check("right", estimate, command, lengths, tensions)
        if case:
            outcomes[case] = result
    assert outcomes == {
        "image_off": None,
        "command_missed": None,
        "both": "body_image_and_command",
    }
    assert screen.disagreed_with_one["body_image"] >= 1
    assert screen.disagreed_with_one["command"] >= 1
    assert screen.summary()["disagreed_with_one"] == screen.disagreed_with_one
    resumed = TeacherScreen(image, robot, state=screen.state())
    assert resumed.disagreed_with_one == screen.disagreed_with_one
