"""The experiments' typed results: what a lost hand means, and the words the CLI prints."""

from __future__ import annotations

import pytest

from bodyimage.experiments.results import GripLoss, SteeringResult


def steering(grip_lost):
    return SteeringResult(
        seed=3,
        severity=1.0,
        body_image="geometric",
        body_image_learned_on=None,
        calibration_error_deg={"left_shoulder_roll": 3.0, "left_wrist_pitch": 9.0},
        amplitude_deg=10.0,
        cycles=1,
        grip_lost=grip_lost,
        wheel_angle_max_deg=9.5,
        wheel_angle_min_deg=-8.2,
        tracking_rms_deg=0.4,
        marker_wheel_angle_rms_error_deg=0.05,
        hand_rim_distance_mm={"left": {"mean": 3.0, "max": 5.0}},
        tension_min_N=12.0,
        tension_max_N=180.0,
        tension_saturated=False,
        grip_peak_force_N={"left": 31.0, "right": 44.4},
        grip_peak_opening_pull_N={"left": 12.0, "right": 22.0},
        grip_from_vision={"left": True, "right": True},
    )


@pytest.mark.parametrize(
    ("lost", "during", "words"),
    [
        (None, False, "no hand came off"),
        (GripLoss("left", 2.44), True, "the left hand came off at 2.44 s"),
        # During the initial posture: no body image took part, not counted against it.
        (GripLoss("right", -0.5), False, "the right hand came off 0.50 s before the start"),
    ],
)
def test_a_lost_hand_and_its_words(lost, during, words):
    r = steering(lost)
    assert r.lost_during_protocol is during
    assert r.in_words() == f"{words}, wheel -8.2 to +9.5 deg, peak grip force 44 N"
    doc = r.to_json()
    assert doc["grip_lost"] is (lost is not None)
    assert doc["grip_lost_side"] == (None if lost is None else lost.side)
    assert SteeringResult.from_json(doc) == r
    assert "trace" not in doc and r.with_trace("trace.csv").to_json()["trace"] == "trace.csv"


def test_the_calibration_error_leaves_out_the_servo_joints():
    rms, largest = steering(None).calibration_error_rms_deg()
    assert rms == pytest.approx(3.0) and largest == pytest.approx(3.0)  # the wrist is a servo's
