"""The ikpy peer of benchmarks/bench_posture.py: its chain, generated from the MJCF, agrees with
MuJoCo's forward kinematics, and ikpy solves on it."""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from bodyimage.exceptions import ModelError
from bodyimage.posture import HandTarget

pytest.importorskip("ikpy")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from ikpy_chain import arm_chain, build_chain, fk_agreement, rotation_angle  # noqa: E402

#: A chain with everything the Kengoro arm lacks: rotated bodies, joint anchors off the body
#: origin, a ``ref`` (qpos0 != 0), a non-axis-aligned axis, an unlimited joint, a held joint
#: away from zero, a joint on the base body itself and a rotated site (and a site off the chain).
TOY = """
<mujoco>
  <compiler angle="radian"/>
  <worldbody>
    <body name="base" pos="0.1 0.2 0.3" euler="0.3 -0.2 0.5">
      <joint name="base_joint" axis="0 0 1"/>
      <geom size="0.01"/>
      <site name="beside" pos="0 0 0.1"/>
      <body name="a" pos="0 0.1 0" euler="0.4 0.1 -0.3">
        <joint name="held" axis="1 1 0" pos="0.01 0 0.02" range="-1 1"/>
        <joint name="j1" axis="0 1 0" pos="0 0.03 0" ref="0.2" range="-2 2"/>
        <geom size="0.01"/>
        <body name="b" pos="0.2 0 -0.1" quat="0.9 0.1 0.3 0.2">
          <joint name="j2" axis="0.3 0.4 0.8" pos="-0.02 0.01 0" range="-1.5 1"/>
          <joint name="j3" type="{j3}" axis="1 0 0"/>
          <geom size="0.01"/>
          <site name="tip" pos="0.05 0.02 0.1" euler="0.2 0.3 0.1"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def toy(j3: str = "hinge") -> tuple[mujoco.MjModel, np.ndarray]:
    model = mujoco.MjModel.from_xml_string(TOY.format(j3=j3))
    hold = model.qpos0.copy()
    hold[model.joint("held").qposadr[0]] = 0.4
    hold[model.joint("base_joint").qposadr[0]] = 0.7
    return model, hold


@pytest.mark.parametrize("side", ["left", "right"])
def test_arm_chain_agrees_with_mujoco_fk(robot, side):
    arm = arm_chain(robot, side)
    assert arm.joints == robot.arm_joints(side)[len(robot.scapula_joints(side)) :]
    np.testing.assert_allclose(
        [link.bounds for link in arm.chain.links[1:-1]], robot.joint_limits(arm.joints)
    )
    pos_err, rot_err = fk_agreement(robot.model, arm, n=20, seed=3)
    assert pos_err < 1e-8 and rot_err < 1e-8, (pos_err, rot_err)


def test_chain_agrees_with_mujoco_fk_on_a_general_model():
    model, hold = toy()
    arm = build_chain(model, "base", ("j1", "j2", "j3"), "tip", hold)
    assert arm.chain.links[-2].bounds == (-np.inf, np.inf)  # j3 is unlimited
    pos_err, rot_err = fk_agreement(model, arm, n=20, seed=4)
    assert pos_err < 1e-8 and rot_err < 1e-8, (pos_err, rot_err)


def test_chain_refuses_other_joints_than_hinges_and_misplaced_joints():
    model, hold = toy("slide")
    with pytest.raises(ModelError, match="'j3' .* a slide joint, not a hinge"):
        build_chain(model, "base", ("j1", "j2"), "tip", hold)
    model, hold = toy()
    with pytest.raises(ModelError, match="in chain order"):
        build_chain(model, "base", ("j2", "j1"), "tip", hold)
    with pytest.raises(ModelError, match="in chain order"):
        build_chain(model, "a", ("held", "j1"), "tip", hold)  # held is on body a itself
    with pytest.raises(ModelError, match="not below"):
        build_chain(model, "a", (), "beside", hold)


def test_ikpy_solves_a_target_near_the_initial_posture(robot):
    side = robot.arms[0]
    arm = arm_chain(robot, side)
    initial = robot.keyframe("initial")
    goal = initial.copy()
    goal[arm.qpos_index] += np.linspace(-0.15, 0.15, len(arm.joints))
    target = HandTarget.from_pose(side, *robot.site_pose(goal, robot.hand_site(side)))
    vector = arm.chain.inverse_kinematics(
        target.position,
        target_orientation=target.rotation,
        orientation_mode="all",
        initial_position=arm.chain_vector(initial),
    )
    q = arm.qpos(vector, initial)
    pos, rot = robot.site_pose(q, robot.hand_site(side))
    assert np.linalg.norm(pos - target.position) < 1e-4
    assert rotation_angle(rot, target.rotation) < np.radians(0.1)
    assert robot.within_limits(q)
    others = np.setdiff1d(np.arange(robot.model.nq), arm.qpos_index)
    np.testing.assert_array_equal(q[others], initial[others])
