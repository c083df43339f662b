"""Hand-pose IK: convergence, limits, frozen joints, posture term, determinism, mink."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.posture import HandIK, HandTarget
from bodyimage.posture.target import fk_targets
from bodyimage.robot.model import RobotModel
from posture_helpers import hand_errors

POS_TOL = 1e-4  # m
ORI_TOL = np.radians(0.1)  # rad


def scapula(side: str) -> tuple[str, ...]:
    return tuple(f"{side}_scapula_{a}" for a in ("roll", "pitch", "yaw"))


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture(scope="module")
def ik(robot: RobotModel) -> HandIK:
    return HandIK(robot)


@pytest.fixture(scope="module")
def pose_targets(robot: RobotModel):
    return fk_targets(robot, 300, seed=11)


@pytest.fixture(scope="module")
def pose_results(ik: HandIK, pose_targets):
    targets, _ = pose_targets
    return [ik.solve(t, frozen=scapula(t.side)) for t in targets]


def test_pose_targets_converge(robot, pose_targets, pose_results):
    targets, _ = pose_targets
    ok = 0
    for t, res in zip(targets, pose_results, strict=True):
        ep, eo = hand_errors(robot, res.qpos, t)
        if res.converged:
            # The solver's claim is checked against independent forward kinematics.
            assert ep <= POS_TOL and eo <= ORI_TOL
            assert res.position_error == pytest.approx(ep, abs=1e-9)
            ok += ep <= POS_TOL and eo <= ORI_TOL
    assert ok / len(targets) >= 0.995


def test_results_within_limits_and_other_arm_untouched(robot, pose_targets, pose_results):
    targets, _ = pose_targets
    start = robot.keyframe("initial")
    for t, res in zip(targets, pose_results, strict=True):
        assert robot.within_limits(res.qpos)
        other = "right" if t.side == "left" else "left"
        idx = robot.qpos_index(robot.arm_joints(other))
        np.testing.assert_array_equal(res.qpos[idx], start[idx])


def test_frozen_joints_stay_frozen(robot, ik, pose_targets):
    targets, _ = pose_targets
    rng = np.random.default_rng(3)
    start = robot.keyframe("home")
    for t in targets[:40]:
        arm = robot.arm_joints(t.side)
        frozen = tuple(rng.choice(arm, size=rng.integers(1, 6), replace=False))
        res = ik.solve(t, start, frozen=frozen)
        idx = robot.qpos_index(frozen)
        np.testing.assert_array_equal(res.qpos[idx], start[idx])
        assert robot.within_limits(res.qpos)


def test_all_frozen_does_not_move(robot, ik, pose_targets):
    t = pose_targets[0][0]
    res = ik.solve(t, frozen=robot.arm_joints(t.side))
    np.testing.assert_array_equal(res.qpos, robot.keyframe("initial"))
    assert not res.converged


def test_unreachable_target_reports_error_and_respects_limits(robot, ik):
    t = HandTarget("left", np.array([1.2, 0.4, 0.0]))
    res = ik.solve(t)
    assert not res.converged
    ep, _ = hand_errors(robot, res.qpos, t)
    assert res.position_error == pytest.approx(ep, abs=1e-9)
    assert ep > 0.3
    assert robot.within_limits(res.qpos)
    assert res.orientation_error is None


def test_reach_test_is_exact_on_either_side(robot, ik, pose_targets, pose_results):
    """Never "out of reach" for a target a posture reaches; always for one beyond the chain."""
    targets, _ = pose_targets
    for t in targets[:50]:
        assert not ik.out_of_reach(t, frozen=scapula(t.side))
    far = HandTarget("left", np.array([1.2, 0.4, 0.0]))
    assert ik.out_of_reach(far) and ik.out_of_reach(far, "home", frozen=scapula("left"))
    with pytest.raises(UnknownNameError):
        ik.out_of_reach(far, frozen=("left_knee",))


def test_position_only_targets(robot, ik):
    targets, _ = fk_targets(robot, 60, seed=5, orientation=False)
    results = ik.solve_many(targets)
    assert all(r.orientation_error is None for r in results)
    rate = np.mean(
        [
            r.converged and hand_errors(robot, r.qpos, t)[0] <= POS_TOL
            for t, r in zip(targets, results, strict=True)
        ]
    )
    assert rate >= 0.98


def test_posture_term_is_optimal_in_the_null_space(robot, ik, pose_targets, pose_results):
    """At a converged solution away from limits, q − q_ref has no component along self-motions."""
    targets, _ = pose_targets
    ref = robot.keyframe("initial")
    model, data = robot.model, mujoco.MjData(robot.model)
    checked = 0
    for t, res in zip(targets, pose_results, strict=True):
        idx = robot.qpos_index(robot.arm_joints(t.side)[3:])  # the free joints
        lim = robot.joint_limits(robot.arm_joints(t.side)[3:])
        q = res.qpos[idx]
        if not res.converged or np.any(np.minimum(q - lim[:, 0], lim[:, 1] - q) < 1e-3):
            continue
        data.qpos[:] = res.qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jp, jr, robot.site_id(f"{t.side}_hand_grip"))
        jac = np.vstack([jp, jr])[:, idx]
        null = np.eye(len(idx)) - np.linalg.pinv(jac) @ jac
        assert np.linalg.norm(null @ (q - ref[idx])) < 5e-3
        checked += 1
    assert checked > 100


def test_deterministic(robot, pose_targets, pose_results):
    targets, _ = pose_targets
    other = HandIK(robot)
    again = other.solve_many(targets[:50], frozen=())
    first = HandIK(robot).solve_many(targets[:50], frozen=())
    for a, b in zip(again, first, strict=True):
        np.testing.assert_array_equal(a.qpos, b.qpos)
        assert a.iterations == b.iterations
    for t, res in zip(targets[:20], pose_results[:20], strict=True):
        np.testing.assert_array_equal(other.solve(t, frozen=scapula(t.side)).qpos, res.qpos)


def test_batch_matches_single(robot, ik, pose_targets):
    targets, _ = pose_targets
    starts = np.tile(robot.keyframe("home"), (40, 1))
    batch = ik.solve_many(targets[:40], starts)
    looped = ik.solve_many(targets[:40], starts, vectorized=False)
    for t, b, s in zip(targets[:40], batch, looped, strict=True):
        single = ik.solve(t, "home")
        np.testing.assert_array_equal(single.qpos, s.qpos)  # the loop is the one-target solver
        assert b.converged == single.converged
        if b.converged and b.restarts == 0 == single.restarts:
            # Same iteration in NumPy across the batch: rounding can move the stop on the
            # posture tolerance (1e-3 rad a step) by one iteration.
            np.testing.assert_allclose(b.qpos, single.qpos, atol=2e-3)
        if b.converged:
            assert hand_errors(robot, b.qpos, t)[0] <= 1e-6


def test_target_in_body_frame(robot, ik):
    """The torso is not at the world origin: a world-frame target would land elsewhere."""
    q = robot.keyframe("home")
    pos, rot = robot.site_pose(q, "right_hand_grip")
    res = ik.solve(HandTarget.from_pose("right", pos, rot))
    assert res.converged
    data = mujoco.MjData(robot.model)
    data.qpos[:] = res.qpos
    mujoco.mj_kinematics(robot.model, data)
    world = data.site_xpos[robot.site_id("right_hand_grip")]
    assert np.linalg.norm(world - pos) > 0.5  # torso origin is ~1 m above the world origin
    assert hand_errors(robot, res.qpos, HandTarget("right", pos))[0] <= 1e-6


def test_agrees_with_mink(robot, ik, pose_targets):
    mink = pytest.importorskip("mink")
    targets, _ = pose_targets
    ref = robot.keyframe("initial")
    for t in targets[:4]:
        frozen = scapula(t.side)
        ours = ik.solve(t, frozen=frozen)
        cfg = mink.Configuration(robot.model, ref.copy())
        task = mink.FrameTask(
            f"{t.side}_hand_grip", "site", position_cost=1.0, orientation_cost=ik.orientation_weight
        )
        b = robot.body_id("torso")
        r_wb = cfg.data.xmat[b].reshape(3, 3)
        task.set_target(
            mink.SE3.from_rotation_and_translation(
                mink.SO3.from_matrix(r_wb @ t.rotation), cfg.data.xpos[b] + r_wb @ t.position
            )
        )
        posture = mink.PostureTask(robot.model, cost=1e-3)
        posture.set_target(ref)
        arm = set(robot.qpos_index(robot.arm_joints(t.side))) - set(robot.qpos_index(frozen))
        fixed = [int(i) for i in range(robot.model.nv) if i not in arm]
        cons = [mink.DofFreezingTask(robot.model, dof_indices=fixed)]
        limits = [mink.ConfigurationLimit(robot.model)]
        for _ in range(300):
            v = mink.solve_ik(cfg, [task, posture], 1.0, "daqp", limits=limits, constraints=cons)
            cfg.integrate_inplace(v, 1.0)
        assert ours.converged
        ep, eo = hand_errors(robot, cfg.q, t)
        assert ep < 1e-4 and eo < ORI_TOL
        # Same redundancy resolution: mink's small posture cost biases it by ~1e-4 rad.
        np.testing.assert_allclose(cfg.q, ours.qpos, atol=5e-3)


def test_input_errors(robot, ik):
    t = HandTarget("left", np.array([0.3, 0.2, -0.2]))
    with pytest.raises(UnknownNameError):
        ik.solve(t, frozen=("left_elbow",))
    with pytest.raises(InvalidInputError, match="not a joint of the left arm"):
        ik.solve(t, frozen=("right_elbow_pitch",))
    with pytest.raises(InvalidInputError):
        ik.solve(t, np.zeros(3))
    with pytest.raises(InvalidInputError):
        HandTarget("middle", np.zeros(3))
    with pytest.raises(InvalidInputError):
        HandTarget("left", np.array([0.0, np.nan, 0.0]))
    with pytest.raises(InvalidInputError):
        HandTarget("left", np.zeros(3), np.zeros(4))
    with pytest.raises(InvalidInputError):
        HandIK(robot, position_tolerance=0.0)


def test_reach_test_is_exact(robot, ik, pose_targets):
    """The reach test rejects only targets that no posture reaches, and then skips restarts."""
    targets, _ = pose_targets
    for side in ("left", "right"):
        bounds = ik.chain(side).reach_bounds(ik.free_mask(side, scapula(side)))
        assert bounds is not None
        # Glenohumeral centre to wrist centre: upper arm plus forearm, elbow straight.
        assert bounds[2] == pytest.approx(0.28 + 0.25, abs=1e-12)
    # Reachable targets (forward kinematics) are never rejected ...
    for t in targets[:100]:
        assert not ik.out_of_reach(t, robot.keyframe("initial"))
    # ... including one on the boundary: the arm straight (elbow at its limit of 0).
    q = robot.keyframe("initial")
    q[robot.qpos_index("left_elbow_pitch")] = 0.0
    pos, rot = robot.site_pose(q, "left_hand_grip")
    edge = HandTarget.from_pose("left", pos, rot)
    res = ik.solve(edge, frozen=scapula("left"))
    assert res.converged
    # Moved 1 mm farther from the shoulder: out of reach, reported without fallback restarts.
    data = mujoco.MjData(robot.model)
    data.qpos[:] = q
    mujoco.mj_kinematics(robot.model, data)
    shoulder, _ = robot.in_body_frame(data, data.xpos[robot.body_id("left_upper_arm")], np.eye(3))
    out = pos + 1e-3 * (pos - shoulder) / np.linalg.norm(pos - shoulder)
    far = ik.solve(HandTarget.from_pose("left", out, rot), frozen=scapula("left"))
    assert not far.converged and far.restarts == 0
    ep, _ = hand_errors(robot, far.qpos, HandTarget("left", out))
    assert ep == pytest.approx(far.position_error, abs=1e-9) and ep > 0.5e-3


def test_the_compiled_iteration_is_the_python_one_bit_for_bit(robot, pose_targets, monkeypatch):
    """The compiled damped-least-squares attempt gives the postures, errors and iteration
    counts of the Python loop it replaced (posture_dls_reference.py), on pose and
    position-only targets of both arms, with the scapula free and frozen, the four-step rhythm
    procedure (its reach limit's bisection included), without the posture term, and for an
    unreachable target (every fallback start)."""
    import posture_dls_reference as reference
    from bodyimage.posture import RhythmIK, schedule

    targets, _ = pose_targets
    targets = targets[:60] + [HandTarget(t.side, t.position) for t in targets[60:80]]
    unreachable = HandTarget("left", np.array([0.9, 0.6, 0.2]))
    task_only = HandIK(robot, posture_gain=0.0)

    def solve_all():
        ik = HandIK(robot)
        rhythm = RhythmIK(ik)
        out = []
        for t in targets:
            for result in (
                ik.solve(t),
                ik.solve(t, frozen=scapula(t.side)),
                rhythm.solve(t).final,
                task_only.solve(t),
            ):
                out.append(
                    (result.qpos.tobytes(), result.iterations, result.position_error)
                    + (result.orientation_error, result.converged, result.restarts)
                )
        out.append(ik.solve(unreachable).qpos.tobytes())
        return out

    compiled = solve_all()
    monkeypatch.setattr(schedule, "attempt", reference.attempt)
    assert solve_all() == compiled
