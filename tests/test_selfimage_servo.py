"""ServoCalibration: the running-mean offset that makes vision's servo angles match the targets."""

import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.selfimage import BodyImage, ServoCalibration


def test_calibration_cancels_a_constant_bias_seen_through_noise(robot):
    image = BodyImage.untrained(robot, hidden=4)
    calib = ServoCalibration(image, window=50)
    left = robot.qpos_index(robot.servo_joints("left"))
    bias = np.radians([0.1, -0.2, -0.8])  # what vision adds to the commanded left servo angles
    rng = np.random.default_rng(0)
    for _ in range(300):
        theta = robot.keyframe("initial")
        commanded = theta[left] + image.servo_offsets[:3]
        estimate = theta.copy()
        estimate[left] = commanded + bias + rng.normal(0.0, np.radians(0.3), 3)
        calib.observe("left", estimate, theta)
    np.testing.assert_allclose(image.servo_offsets[:3], -bias, atol=np.radians(0.12))
    np.testing.assert_array_equal(image.servo_offsets[3:], 0.0)  # the right arm saw nothing
    assert calib.counts == {"left": 300, "right": 0}
    resumed = ServoCalibration(image, counts=calib.counts)
    assert resumed.counts["left"] == 300


def test_bad_input(robot):
    image = BodyImage.untrained(robot, hidden=4)
    calib = ServoCalibration(image)
    q = robot.keyframe("initial")
    with pytest.raises(UnknownNameError):
        calib.observe("middle", q, q)
    bad = q.copy()
    bad[robot.qpos_index("right_wrist_pitch")] = np.nan
    with pytest.raises(InvalidInputError, match="non-finite"):
        calib.observe("right", bad, q)
    with pytest.raises(InvalidInputError, match="window"):
        ServoCalibration(image, window=0)
