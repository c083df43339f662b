"""Steering protocol: target profile and hand targets that turn with the wheel."""

import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError
from bodyimage.experiments.steering import SteeringConfig, hand_targets, target_angle
from bodyimage.robot.wheel import WheelGeometry


def test_target_goes_zero_plus_zero_minus_zero():
    cfg = SteeringConfig(amplitude_deg=10, cycles=2, ramp_s=1.0, hold_s=0.5)
    seg = cfg.ramp_s + cfg.hold_s
    at = lambda t: np.degrees(target_angle(t, cfg))  # noqa: E731
    assert at(0.0) == 0.0 and at(cfg.hold_s) == 0.0
    assert at(cfg.hold_s + seg - 0.1) == pytest.approx(10.0)  # holding +A
    assert at(cfg.hold_s + 2 * seg - 0.1) == pytest.approx(0.0, abs=1e-9)
    assert at(cfg.hold_s + 3 * seg - 0.1) == pytest.approx(-10.0)
    assert at(cfg.hold_s + 4 * seg + seg - 0.1) == pytest.approx(10.0)  # second cycle
    assert at(cfg.duration + 1.0) == 0.0
    ts = np.arange(0, cfg.duration, 0.01)
    values = np.array([at(t) for t in ts])
    assert values.max() == pytest.approx(10.0) and values.min() == pytest.approx(-10.0)
    assert np.abs(np.diff(values)).max() < 0.3  # smooth ramps


def test_hand_targets_rotate_with_the_wheel_and_keep_the_grip_offset():
    wheel = WheelGeometry()
    nominal = hand_targets(wheel, {"left": None, "right": None}, np.radians(10))
    np.testing.assert_allclose(nominal["left"].position, wheel.grip_point("left", np.radians(10)))
    centre, rot = wheel.pose(0.0)
    offset = np.eye(4)
    offset[:3, 3] = rot.T @ (wheel.grip_point("left") - centre) + [0.0, 0.004, 0.0]
    turned = hand_targets(wheel, {"left": offset, "right": None}, np.radians(10))
    # The hand stays 4 mm from the nominal grip point along the rim direction, at the same radius
    # in the wheel plane, when the wheel turns.
    local = rot.T @ (turned["left"].position - centre)
    assert np.hypot(local[0], local[1]) == pytest.approx(np.hypot(offset[0, 3], offset[1, 3]))
    assert np.linalg.norm(turned["left"].position - nominal["left"].position) == pytest.approx(
        0.004, abs=1e-9
    )


def test_bad_protocols():
    with pytest.raises(InvalidInputError, match="cycles"):
        SteeringConfig(cycles=0)
    with pytest.raises(InvalidInputError, match="amplitude"):
        SteeringConfig(amplitude_deg=-5)
