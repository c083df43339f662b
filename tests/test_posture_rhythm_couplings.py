"""A ratio rhythm whose scapula joint the model couples another joint to (docs/robot.md,
"Coupled joints"): MyoArm's upward rotation with its "unrot" joint tied to it
(examples/robots/myoarm, ``--girdle upward``), here on the second test robot. Its girdle_lift
follows shoulder_abduct by the ratio A = 0.4; the model ties girdle_swing to girdle_lift by a
quadratic joint equality (girdle_lift with a reference angle of 5°, so the equality's partner
reference is not zero). Both are scapula joints: held in steps 2 and 4 of the paper's
procedure, so step 3 must set girdle_swing from the girdle_lift it sets; in the coupled procedure
girdle_swing follows shoulder_abduct through the rhythm, by the composed polynomial."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from bodyimage.posture import HandIK, HandTarget, RhythmIK
from bodyimage.robot.couplings import JointCoupling
from bodyimage.robot.model import RobotModel
from robot_files import OTHER_XML, other_copy, violation

RATIO = 0.4  # the second test robot's
TARGETS = 40
LIFT_REF = math.radians(5.0)
#: girdle_swing = c0 - 0.9 (lift - 5°) + 0.3 (lift - 5°)², c0 so that lift 0 gives swing 0 (the
#: keyframes' girdle); swing's ±20° narrow lift to [-10°, 24.2°] of its [-10°, 30°].
SWING_C0 = -(0.9 * LIFT_REF + 0.3 * LIFT_REF**2)
CHAIN = (
    f'<equality><joint name="swing_chain" joint1="girdle_swing" joint2="girdle_lift" '
    f'polycoef="{SWING_C0!r} -0.9 0.3 0 0"/></equality>'
)


@pytest.fixture(scope="module")
def robot(tmp_path_factory) -> RobotModel:
    xml = OTHER_XML.read_text()
    lift = '<joint name="girdle_lift" axis="-1 0 0" range="-10 30"/>'
    assert lift in xml
    xml = xml.replace(lift, lift.replace("/>", ' ref="5"/>'))
    xml = xml.replace("</tendon>", f"</tendon>\n  {CHAIN}")
    folder = tmp_path_factory.mktemp("chained")
    rhythm = (r"^rhythm = \{.*\}", 'rhythm = { girdle_lift = "shoulder_abduct" }')
    return RobotModel.from_file(other_copy(folder, rhythm, model=xml))


def index(robot: RobotModel, name: str) -> int:
    return int(robot.qpos_index([name])[0])


@pytest.fixture(scope="module")
def targets(robot) -> list[HandTarget]:
    """Hand poses of postures on the rhythm and the equality, within every range: the shoulder
    and elbow uniform in the coupled procedure's box (each partner's range narrowed for the
    joints that follow it), girdle_lift = A × shoulder_abduct, girdle_swing its polynomial."""
    arm = RhythmIK(HandIK(robot), procedure="coupled").coupled.arms["right"]
    rng = np.random.default_rng(5)
    names = arm.chain.names
    q = np.tile(robot.keyframe("initial"), (TARGETS, 1))
    sl = arm.chain.qslice
    for k in range(TARGETS):
        u = arm.lo + (arm.hi - arm.lo) * rng.uniform(0.05, 0.95, arm.lo.size)
        q[k, sl] = arm.expand(u, q[k, sl])
    lift, abduct = (names.index(j) for j in ("girdle_lift", "shoulder_abduct"))
    np.testing.assert_array_equal(q[:, lift], RATIO * q[:, abduct])
    assert all(robot.within_limits(x) and violation(robot, x) < 1e-12 for x in q)
    return [HandTarget.from_pose("right", *robot.site_pose(x, "grip")) for x in q]


def test_the_chained_robot_is_a_valid_description(robot):
    """A joint the model couples to a ratio-paired scapula joint passes the checks."""
    (chain,) = robot.couplings("right")
    assert (chain.joint, chain.partner) == ("girdle_swing", "girdle_lift")
    assert chain.partner_reference == pytest.approx(LIFT_REF)
    assert robot.rhythm_pairs("right") == (("girdle_lift", "shoulder_abduct"),)
    assert robot.rhythm_ratio == RATIO
    lim = np.degrees(robot.coupled_limits("right")[0])
    assert lim[0] == pytest.approx(-10.0) and 24.0 < lim[1] < 24.5  # swing narrows lift
    assert violation(robot, robot.keyframe("initial")) < 1e-12


def test_composed_coupling_is_the_chain(robot):
    """``f(law(x))`` as one polynomial of the law's partner, references minded: its value,
    slope and degree; linear with zero references, a_k scaled by A^k exactly."""
    (chain,) = robot.couplings("right")
    law = JointCoupling("law", "girdle_lift", "shoulder_abduct", (0.0, RATIO, 0, 0, 0), 0.0, 0.0)
    composed = chain.following(law)
    assert (composed.joint, composed.partner) == ("girdle_swing", "shoulder_abduct")
    assert composed.coefficients[3:] == (0.0, 0.0) and composed.coefficients[2] != 0.0
    x = np.linspace(-0.5, 2.0, 11)
    np.testing.assert_allclose(composed.value(x), chain.value(law.value(x)), atol=1e-15)
    np.testing.assert_allclose(composed.slope(x), chain.slope(law.value(x)) * RATIO, atol=1e-15)
    offset = JointCoupling("law", "s", "p", (0.03, -0.7, 0, 0, 0), 0.2, -0.4)
    cubic = JointCoupling("f", "y", "s", (0.1, 0.5, -0.2, 0.05, 0.01), 0.3, 0.25)
    np.testing.assert_allclose(
        cubic.following(offset).value(x), cubic.value(offset.value(x)), atol=1e-14
    )
    scale = JointCoupling("law", "s", "p", (0.0, RATIO, 0.0, 0.0, 0.0), 0.0, 0.0)
    quartic = JointCoupling("f", "y", "s", (0.1, 0.5, -0.2, 0.05, 0.01), 0.3, 0.0)
    assert quartic.following(scale).coefficients == pytest.approx(
        [a * RATIO**k for k, a in enumerate(quartic.coefficients)], rel=1e-15
    )
    linear = JointCoupling("f", "y", "s", (0.0, -1.0, 0.0, 0.0, 0.0), 0.0, 0.0)
    assert linear.following(scale).coefficients == (0.0, -RATIO, 0.0, 0.0, 0.0)


def test_paper_procedure_keeps_every_equality(robot, targets):
    """Step 3 sets girdle_lift to A × the shoulder and girdle_swing on its equality from it
    (clipped so that girdle_swing stays within its range); step 4 holds both: the final
    posture keeps the equality to 1e-12 and every range."""
    paper = RhythmIK(HandIK(robot))
    lift, swing = index(robot, "girdle_lift"), index(robot, "girdle_swing")
    (chain,) = robot.couplings("right")
    moved = reached = 0
    for t in targets:
        r = paper.solve(t)
        q = r.final.qpos
        assert abs(q[swing] - float(chain.value(q[lift]))) <= 1e-12
        assert violation(robot, q) < 1e-12 and robot.within_limits(q)
        moved += abs(q[lift] - r.fixed_scapula.qpos[lift]) > 0.05
        reached += r.converged
    assert moved >= TARGETS // 2 and reached >= 0.7 * TARGETS, (moved, reached)
    for r in paper.solve_many(targets[:10]):
        assert violation(robot, r.final.qpos) < 1e-12


def test_coupled_jacobian_includes_the_chained_joint(robot):
    """J_u = J_q E(u) of the coupled procedure, girdle_swing's term through the rhythm, against
    central differences of the hand's position and orientation in ``u``."""
    arm = RhythmIK(HandIK(robot), procedure="coupled").coupled.arms["right"]
    names = arm.chain.names
    abduct = list(arm.reduced).index(names.index("shoulder_abduct"))
    data = mujoco.MjData(robot.model)
    q = robot.keyframe("initial")
    sl = arm.chain.qslice
    site = robot.site_id("grip")

    def pose(u):
        data.qpos[:] = q
        data.qpos[sl] = arm.expand(u, q[sl])
        mujoco.mj_kinematics(robot.model, data)
        return data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()

    rng = np.random.default_rng(3)
    for _ in range(3):
        u = arm.lo + (arm.hi - arm.lo) * rng.uniform(0.1, 0.9, arm.lo.size)
        q_arm = arm.expand(u, q[sl])
        pose(u)
        mujoco.mj_comPos(robot.model, data)
        jp, jr = np.zeros((3, robot.model.nv)), np.zeros((3, robot.model.nv))
        mujoco.mj_jacSite(robot.model, data, jp, jr, site)
        emap = arm.jacobian_map(q_arm)
        analytic = np.vstack((jp, jr))[:, sl] @ emap
        assert emap[names.index("girdle_swing"), abduct] != 0.0
        h, columns = 1e-6, []
        for e in np.eye(u.size):
            (p1, r1), (p0, r0) = pose(u + h * e), pose(u - h * e)
            rvec = np.zeros(3)
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, (r1 @ r0.T).ravel())
            mujoco.mju_quat2Vel(rvec, quat, 1.0)
            columns.append(np.concatenate(((p1 - p0) / (2 * h), rvec / (2 * h))))
        np.testing.assert_allclose(analytic, np.column_stack(columns), atol=1e-7)


def test_coupled_box_keeps_the_chained_joint_within_range(robot):
    """shoulder_abduct's range is narrowed for girdle_swing too: girdle_lift's range as swing
    leaves it, divided by A (24.2° / 0.4, not 30° / 0.4)."""
    arm = RhythmIK(HandIK(robot), procedure="coupled").coupled.arms["right"]
    names = arm.chain.names
    k = list(arm.reduced).index(names.index("shoulder_abduct"))
    lift_hi = robot.coupled_limits("right")[names.index("girdle_lift"), 1]
    assert arm.hi[k] == pytest.approx(lift_hi / RATIO, abs=1e-12)
    q = robot.keyframe("initial")[arm.chain.qslice]
    for corner in (arm.lo, arm.hi):
        full = robot.keyframe("initial")
        full[arm.chain.qslice] = arm.expand(corner, q)
        assert robot.within_limits(full, tol=1e-12)


def test_coupled_procedure_keeps_the_equality_and_the_rhythm_exactly(robot, targets):
    coupled = RhythmIK(HandIK(robot), procedure="coupled")
    lift, abduct = index(robot, "girdle_lift"), index(robot, "shoulder_abduct")
    reached = 0
    for t in targets:
        r = coupled.solve(t)
        q = r.final.qpos
        np.testing.assert_array_equal(q, robot.satisfy_couplings(q.copy()))
        assert q[lift] == RATIO * q[abduct]
        assert robot.within_limits(q) and violation(robot, q) < 1e-12
        reached += r.converged
    assert reached >= TARGETS - 1, reached
