"""Slack guard: winds in slack muscles, leaves taut ones alone."""

import numpy as np
import pytest

from bodyimage.control.slack import SlackGuard
from bodyimage.exceptions import InvalidInputError


def test_slack_muscle_is_wound_in_and_taut_ones_untouched():
    guard = SlackGuard(3, minimum=15.0, gain=1e-3)
    target = np.array([0.2, 0.3, 0.4])
    tensions = np.array([0.0, 15.0, 80.0])
    for _ in range(10):
        cmd = guard.lengths(target, tensions, 0.02)
    assert cmd[0] < target[0]  # shortened: winds the slack wire in
    assert cmd[0] == pytest.approx(target[0] - 10 * 1e-3 * 0.02 * 15.0)
    assert cmd[1] == target[1] and cmd[2] == target[2]


def test_correction_relaxes_when_the_muscle_carries_enough_and_is_bounded():
    guard = SlackGuard(1, minimum=15.0, gain=1e-3, max_correction=0.004)
    for _ in range(1000):
        guard.lengths([0.2], [0.0], 0.02)
    assert guard.offset[0] == pytest.approx(-0.004)  # never more than the bound
    for _ in range(1000):
        cmd = guard.lengths([0.2], [60.0], 0.02)
    assert cmd[0] == 0.2 and guard.offset[0] == 0.0  # back to the body image's length
    guard.lengths([0.2], [0.0], 0.02)
    guard.reset()
    assert guard.offset[0] == 0.0


def test_bad_settings():
    with pytest.raises(InvalidInputError):
        SlackGuard(2, gain=0.0)
