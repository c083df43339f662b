"""Severity: one number scales every deformation; bad values are refused with a clear message."""

from __future__ import annotations

import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.description import kengoro_description
from bodyimage.sim.deform import build_plant_spec
from bodyimage.sim.severity import DEFAULT_SEVERITY, check_severity


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), 5.01, 100.0, "high"])
def test_bad_severity_is_refused_with_what_is_allowed(bad):
    with pytest.raises(InvalidInputError, match="between 0 .* and 5"):
        check_severity(bad)


def test_severity_zero_is_the_ideal_robot():
    _, report = build_plant_spec(3, severity=0.0, wheel="none")
    _, ideal = build_plant_spec(3, ideal=True, wheel="none")
    assert report.ideal and ideal.ideal and report.severity == 0.0
    assert not report.via_point_offsets and not report.compliance
    assert report.summary()["frictionloss_Nm"] == ideal.summary()["frictionloss_Nm"]


def test_severity_scales_every_drawn_deviation_of_the_same_robot():
    _, one = build_plant_spec(5, severity=1.0, wheel="none")
    _, two = build_plant_spec(5, severity=2.0, wheel="none")
    assert one.severity == DEFAULT_SEVERITY == 1.0
    # Offsets and errors double (via points below the clip; camera and marker mounts).
    for name, off in one.via_point_offsets.items():
        if np.all(np.abs(off) < 0.0025) and "_via" not in name:
            np.testing.assert_allclose(two.via_point_offsets[name], 2.0 * off, atol=1e-12)
    np.testing.assert_allclose(two.camera_pos_error, 2.0 * one.camera_pos_error)
    np.testing.assert_allclose(two.camera_rot_error, 2.0 * one.camera_rot_error)
    for side in ("left", "right"):
        assert np.linalg.norm(one.marker_pos_error[side]) > 0
        np.testing.assert_allclose(two.marker_pos_error[side], 2.0 * one.marker_pos_error[side])
    # Friction doubles; compliance doubles and so does its log-spread.
    for joint, f in one.frictionloss.items():
        assert two.frictionloss[joint] == pytest.approx(2.0 * f)
    nominal = {
        f"{entry.name}_{axis}": k
        for entry in kengoro_description().compliance
        for axis, k in entry.stiffness
    }
    assert set(one.compliance) == set(nominal) and len(nominal) == 6
    for joint, c in one.compliance.items():
        z = np.log(c["stiffness"] / nominal[joint])  # k(s) = k0 exp(s z) / s
        want = nominal[joint] * np.exp(2 * z) / 2
        assert two.compliance[joint]["stiffness"] == pytest.approx(want)
    summary = two.summary()
    assert summary["severity"] == 2.0
    assert set(summary["hand_marker_pos_error_mm"]) == {"left", "right"}
