"""Holding tensions: within bounds, minimal, and holding the posture in MuJoCo."""

import mujoco
import numpy as np
import pytest
from scipy.optimize import minimize

from bodyimage.control import HoldingTorques, TensionLimits, solve_tensions
from bodyimage.exceptions import InfeasibleTensionsError, InvalidInputError
from selfimage_helpers import task_postures


def _group_problem(robot, muscles, qpos, name, load=None):
    g = robot.groups[name]
    _, arms = muscles.lengths_and_moment_arms(qpos, g.muscles, g.joints)
    tau = HoldingTorques(robot).compute(qpos, load)[robot.qpos_index(g.joints)]
    return arms, tau


def test_holding_torques_are_gravity(robot):
    q = robot.keyframe("initial")
    data = mujoco.MjData(robot.model)
    data.qpos[:] = q
    mujoco.mj_forward(robot.model, data)
    np.testing.assert_allclose(HoldingTorques(robot).compute(q), data.qfrc_bias, atol=1e-10)
    # The scapula carries the arm: its torque exceeds what its own mass would need.
    assert abs(data.qfrc_bias[robot.qpos_index("left_scapula_roll")[0]]) > 1.0


def test_tensions_within_bounds_hold_postures_in_mujoco(robot, muscles):
    limits = TensionLimits(20.0, 250.0)
    model, data = robot.model, mujoco.MjData(robot.model)
    load = {"left": np.array([0.0, 0.0, -10.0]), "right": np.array([5.0, 0.0, -10.0, 0, 0, 0.2])}
    for q in task_postures(robot, 10, 0.15, seed=3):
        ctrl = np.zeros(model.nu)
        for name, g in robot.groups.items():
            arms, tau = _group_problem(robot, muscles, q, name, load)
            sol = solve_tensions(arms, tau, limits)
            assert sol.feasible
            assert np.all(sol.tensions >= 20.0 - 1e-9) and np.all(sol.tensions <= 250.0 + 1e-9)
            np.testing.assert_allclose(arms.T @ sol.tensions, tau, atol=1e-6)
            ctrl[robot.muscle_index(g.muscles)] = sol.tensions  # actuator i drives tendon i
        # Independent check through MuJoCo's actuators: muscle joints are in static balance.
        data.qpos[:], data.qvel[:], data.ctrl[:] = q, 0.0, ctrl
        data.qfrc_applied[:] = 0.0
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)  # mj_applyFT's Jacobian needs cdof and subtree_com
        rot = data.xmat[robot.body_id("torso")].reshape(3, 3)  # the load is in the body frame
        for side, w in load.items():
            site = robot.site_id(f"{side}_hand_grip")
            torque = np.zeros(3) if len(w) == 3 else rot @ w[3:]
            mujoco.mj_applyFT(
                model, data, rot @ w[:3], torque, data.site_xpos[site],
                model.site_bodyid[site], data.qfrc_applied,
            )  # fmt: skip
        mujoco.mj_forward(model, data)
        muscle_joints = np.concatenate([robot.qpos_index(g.joints) for g in robot.groups.values()])
        net = data.qfrc_actuator + data.qfrc_applied - data.qfrc_bias
        np.testing.assert_allclose(net[muscle_joints], 0.0, atol=1e-6)


def test_tensions_are_minimal(robot, muscles):
    arms, tau = _group_problem(robot, muscles, robot.keyframe("initial"), "left_arm")
    sol = solve_tensions(arms, tau, TensionLimits(20.0, 250.0))
    m = arms.shape[0]
    ref = minimize(
        lambda t: 0.5 * np.sum((t - 20.0) ** 2),
        np.full(m, 60.0),
        jac=lambda t: t - 20.0,
        bounds=[(20.0, 250.0)] * m,
        constraints={"type": "eq", "fun": lambda t: arms.T @ t - tau, "jac": lambda t: arms.T},
        method="SLSQP",
        options={"ftol": 1e-12, "maxiter": 500},
    )
    assert ref.success
    assert 0.5 * np.sum((sol.tensions - 20.0) ** 2) <= ref.fun + 1e-6
    assert np.isclose(sol.tensions.min(), 20.0)  # some muscles rest at the minimum


def test_cocontraction_reference(robot, muscles):
    arms, tau = _group_problem(robot, muscles, robot.keyframe("initial"), "left_scapula")
    sol = solve_tensions(arms, tau, reference=80.0)
    assert sol.feasible and sol.tensions.mean() > 60.0


def test_infeasible_load_is_reported(robot, muscles):
    q = robot.keyframe("initial")
    arms, tau = _group_problem(robot, muscles, q, "left_arm", {"left": [0.0, 0.0, -400.0]})
    sol = solve_tensions(arms, tau, TensionLimits(20.0, 250.0))
    assert not sol.feasible
    assert np.all(sol.tensions >= 20.0 - 1e-9) and np.all(sol.tensions <= 250.0 + 1e-9)
    assert np.abs(sol.residual).max() > 1.0
    np.testing.assert_allclose(arms.T @ sol.tensions - tau, sol.residual, atol=1e-9)
    # The best bounded solution does better than the minimum-tension guess.
    assert np.linalg.norm(sol.residual) < np.linalg.norm(arms.T @ np.full(11, 20.0) - tau)
    with pytest.raises(InfeasibleTensionsError, match="residual"):
        solve_tensions(arms, tau, TensionLimits(20.0, 250.0), strict=True)


def test_bad_inputs(robot):
    with pytest.raises(InvalidInputError):
        TensionLimits(50.0, 40.0)
    with pytest.raises(InvalidInputError, match="shape"):
        solve_tensions(np.ones((6, 3)), np.ones(4))
    with pytest.raises(InvalidInputError, match="left"):
        HoldingTorques(robot).compute(robot.keyframe("initial"), {"middle": [0, 0, 1.0]})
