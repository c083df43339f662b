"""Steering wheel and grip: hinge resistance, grip forces, and the slip of an overloaded hand."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bodyimage.robot.wheel import WheelGeometry
from bodyimage.sim import Plant
from bodyimage.sim.oracle import Oracle
from bodyimage.sim.wheel import GripLimits


def _pull_hand(plant: Plant, side: str, force: float) -> None:
    """Apply ``force`` (N) at ``side``'s grip point along the column, toward the driver."""
    m, d = plant._model, plant._data
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{side}_hand")
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{side}_hand_grip")
    wheel = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "steering_wheel")
    axis = d.xmat[wheel].reshape(3, 3)[:, 2]
    f = force * axis
    d.xfrc_applied[body, :3] = f
    d.xfrc_applied[body, 3:] = np.cross(d.site_xpos[site] - d.xipos[body], f)


@pytest.fixture(scope="module")
def gripping() -> Plant:
    plant = Plant(0, wheel="mounted")
    plant.initial_posture()
    return plant


def test_hands_grip_after_the_initial_posture(gripping):
    state = Oracle(gripping).grip_state()
    for side in ("left", "right"):
        assert state[side]["gripping"] and state[side]["lost_at_s"] is None
        assert state[side]["force_N"] < GripLimits().force
        assert Oracle(gripping).hand_rim_distance(side) < 0.002


@pytest.mark.parametrize("factor, slips", [(0.7, False), (1.3, True)])
def test_hand_slips_past_the_grip_limit_and_not_below(factor, slips):
    plant = Plant(0, wheel="mounted")
    oracle = Oracle(plant)
    plant.initial_posture()
    t0 = plant.time
    _pull_hand(plant, "left", factor * GripLimits().force)
    plant.step(1.0)
    state = oracle.grip_state()
    assert state["left"]["gripping"] is (not slips)
    assert state["right"]["gripping"]
    if slips:
        assert t0 < state["left"]["lost_at_s"] < t0 + 0.2
        # It stays off: the pull is gone and the hand is still free.
        _pull_hand(plant, "left", 0.0)
        plant.step(0.5)
        assert not oracle.grip_state()["left"]["gripping"]
        assert oracle.hand_rim_distance("left") > 0.01
    else:
        # The grip reports the load it carries (the pull plus what the posture already asked).
        assert state["left"]["force_N"] > 0.5 * factor * GripLimits().force


def test_wheel_turns_with_the_documented_resistance():
    plant = Plant(0, wheel="mounted")
    oracle = Oracle(plant)
    m, d = plant._model, plant._data
    wheel = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "steering_wheel")
    axis = d.xmat[wheel].reshape(3, 3)[:, 2]
    # No hands on the wheel (no initial posture): 0.8 N m is below the 1 N m breakaway friction.
    d.xfrc_applied[wheel, 3:] = 0.8 * axis
    plant.step(0.5)
    assert abs(oracle.wheel_angle()) < np.radians(0.2)
    # 2 N m turns it; it stops where the centring spring (6 N m/rad) is within the 1 N m of
    # friction of the torque: 1/6 <= angle <= 3/6 rad.
    d.xfrc_applied[wheel, 3:] = 2.0 * axis
    plant.step(3.0)
    turned = oracle.wheel_angle()
    assert 1.0 / 6.0 - 0.01 <= turned <= 0.5
    # Let go: the centring spring returns it until friction holds it, within 1/6 rad of centre.
    d.xfrc_applied[wheel, 3:] = 0.0
    plant.step(3.0)
    assert 0.0 <= oracle.wheel_angle() <= 1.0 / 6.0 + 0.01
    assert oracle.wheel_angle() < turned


def test_wheel_pose_matches_the_geometry():
    plant = Plant(0, wheel="mounted")
    oracle = Oracle(plant)
    g = WheelGeometry()
    pos, rot = oracle.marker_pose("object")
    centre, wrot = g.pose(0.0)
    assert np.linalg.norm(pos - (centre + wrot[:, 2] * 0.022)) < 5e-4
    assert np.allclose(rot[:, 2], wrot[:, 2], atol=1e-3)


def test_removed_wheel_has_a_stand_at_the_centre_of_rotation():
    plant = Plant(0, wheel="removed")
    oracle = Oracle(plant)
    g = WheelGeometry()
    pos, _ = oracle.marker_pose("object")
    centre, wrot = g.pose(0.0)
    assert np.linalg.norm(pos - (centre + wrot[:, 2] * 0.022)) < 5e-4
    assert oracle.wheel_angle() == 0.0
    assert not any(s["gripping"] for s in oracle.grip_state().values())
