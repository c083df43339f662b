"""The four-step scapulohumeral-rhythm procedure and the Table I finding."""

from __future__ import annotations

import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.posture import HandIK, RhythmIK, table1
from bodyimage.posture.target import fk_targets
from bodyimage.robot.model import RobotModel
from posture_helpers import hand_errors

POS_TOL = 1e-4  # m
ORI_TOL = np.radians(0.1)  # rad
A = 1.0 / 2.7


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture(scope="module")
def rhythm(robot: RobotModel) -> RhythmIK:
    return RhythmIK(HandIK(robot))


@pytest.fixture(scope="module")
def solved(robot, rhythm):
    targets, qs = fk_targets(robot, 2000, seed=2024)
    return targets, qs, rhythm.solve_many(targets)


def test_first_stage_converges(robot, solved):
    targets, _, results = solved
    ok = [
        r.fixed_scapula.converged
        and max(
            hand_errors(robot, r.fixed_scapula.qpos, t)[0] / POS_TOL,
            hand_errors(robot, r.fixed_scapula.qpos, t)[1] / ORI_TOL,
        )
        <= 1.0
        for t, r in zip(targets, results, strict=True)
    ]
    assert np.mean(ok) >= 0.995


def test_final_stage_converges(robot, solved):
    """Step 4 reaches ≥ 99.5% of the targets to 0.1 mm and 0.1°, within the joint limits."""
    targets, _, results = solved
    ok = np.array(
        [
            r.final.converged
            and hand_errors(robot, r.final.qpos, t)[0] <= POS_TOL
            and hand_errors(robot, r.final.qpos, t)[1] <= ORI_TOL
            for t, r in zip(targets, results, strict=True)
        ]
    )
    assert ok.mean() >= 0.995
    for r in results:
        assert robot.within_limits(r.final.qpos)


def test_reach_limit_only_where_the_full_rhythm_cannot_reach(robot, solved):
    """Where the full rhythm converges the result is the strict procedure's; the reach limit
    acts only on targets the strict procedure cannot reach, with the largest share it finds."""
    targets, _, results = solved
    strict = RhythmIK(HandIK(robot), reach_limited=False)
    limited = [k for k, r in enumerate(results) if r.reach_limited]
    assert 0 < len(limited) < 0.2 * len(results)  # about one target in eight on this model
    for k in limited:
        assert not strict.solve(targets[k]).converged
        assert 0.0 <= results[k].rhythm_scale < 1.0
    for k in [k for k, r in enumerate(results) if not r.reach_limited][:50]:
        s = strict.solve(targets[k])
        assert s.converged and s.rhythm_scale == 1.0
        np.testing.assert_allclose(s.final.qpos, results[k].final.qpos, atol=2e-3)
    # A larger share than the one found fails (bisection: the next step up).
    for k in limited[:10]:
        r = results[k]
        more = r.rhythm_scale + 2.0**-strict.limit_steps
        q = r.fixed_scapula.qpos.copy()
        names = [f"{r.side}_scapula_{a}" for a in ("roll", "yaw")]
        idx = robot.qpos_index(names)
        commanded = np.array([r.scapula_commanded[n] for n in names])
        lim = robot.joint_limits(names)
        q[idx] = more * np.clip(commanded, lim[:, 0], lim[:, 1])
        frozen = tuple(f"{r.side}_scapula_{a}" for a in ("roll", "pitch", "yaw"))
        assert not strict.ik.solve(targets[k], q, frozen=frozen).converged


def test_coupled_scapula_follows_first_stage_shoulder(robot, solved):
    _, _, results = solved
    n_clipped = 0
    for r in results:
        side = r.side
        q1, q2 = r.fixed_scapula.qpos, r.final.qpos
        for a in ("roll", "yaw"):
            scap = robot.qpos_index(f"{side}_scapula_{a}")[0]
            sh = robot.qpos_index(f"{side}_shoulder_{a}")[0]
            lo, hi = robot.joint_limits([f"{side}_scapula_{a}"])[0]
            want = A * q1[sh]
            assert r.scapula_commanded[f"{side}_scapula_{a}"] == pytest.approx(want, abs=1e-12)
            s = r.rhythm_scale  # 1 unless the full rhythm leaves the target out of reach
            if f"{side}_scapula_{a}" in r.clipped:
                n_clipped += 1
                assert not lo <= want <= hi
                assert q2[scap] == s * (hi if want > hi else lo)
            else:
                assert abs(q2[scap] - s * want) <= 1e-9
        pitch = robot.qpos_index(f"{side}_scapula_pitch")[0]
        assert q2[pitch] == q1[pitch] == 0.0
        assert np.all(q1[robot.qpos_index(robot.arm_joints(side)[:3])] == 0.0)
    assert n_clipped < len(results)


def test_table1_finding(robot):
    result = table1()
    assert result["no_scapula"]["converged"] and result["with_scapula"]["converged"]
    assert result["hand_distance_m"] <= 1e-4
    assert result["hand_rotation_rad"] <= ORI_TOL
    assert [row["label"] for row in result["rows"]] == ["No scapula", "With scapula"]
    no, with_ = (row["angles_rad"] for row in result["rows"])
    assert no["scapula_roll"] == 0.0 and no["scapula_yaw"] == 0.0
    assert with_["scapula_roll"] == pytest.approx(A * no["shoulder_roll"])
    assert with_["scapula_yaw"] == pytest.approx(A * no["shoulder_yaw"])
    for j in ("shoulder_roll", "shoulder_yaw", "elbow_pitch"):
        assert abs(with_[j]) < abs(no[j]), j
    assert all(result["finding"]["moves_less"].values())


def test_ratio_zero_keeps_scapula_and_posture(robot, solved):
    targets, _, results = solved
    zero = RhythmIK(HandIK(robot), ratio=0.0)
    for t, r in zip(targets[:20], results[:20], strict=True):
        z = zero.solve(t)
        np.testing.assert_allclose(z.final.qpos, r.fixed_scapula.qpos, atol=1e-6)


def test_no_scapula_stops_after_step_two(robot, rhythm, solved):
    targets, _, results = solved
    res = rhythm.solve(targets[0], scapula=False)
    assert res.final is res.fixed_scapula and not res.scapula
    np.testing.assert_allclose(res.final.qpos, results[0].fixed_scapula.qpos, atol=1e-7)
    batch = rhythm.solve_many(targets[:10], scapula=False)
    assert all(r.final is r.fixed_scapula for r in batch)


def test_custom_pairs_and_clipping_reported(robot, solved):
    targets, _, _ = solved
    pitch = RhythmIK(HandIK(robot), ratio=2.0, pairs=(("scapula_pitch", "shoulder_pitch"),))
    seen_clip = False
    for t in targets[:30]:
        r = pitch.solve(t)
        name = f"{t.side}_scapula_pitch"
        lo, hi = robot.joint_limits([name])[0]
        want = 2.0 * r.fixed_scapula.qpos[robot.qpos_index(f"{t.side}_shoulder_pitch")[0]]
        got = r.final.qpos[robot.qpos_index(name)[0]]
        assert got == pytest.approx(np.clip(want, lo, hi), abs=1e-12)
        assert (name in r.clipped) == (not lo <= want <= hi)
        seen_clip |= name in r.clipped
        for a in ("roll", "yaw"):  # not coupled: stay at the initial posture's zero
            assert r.final.qpos[robot.qpos_index(f"{t.side}_scapula_{a}")[0]] == 0.0
    assert seen_clip


def test_deterministic(robot, solved):
    targets, _, results = solved
    first = RhythmIK(HandIK(robot)).solve_many(targets[:40])
    again = RhythmIK(HandIK(robot)).solve_many(targets[:40])
    single = RhythmIK(HandIK(robot))
    for t, a, b, r in zip(targets[:40], first, again, results[:40], strict=True):
        np.testing.assert_array_equal(a.final.qpos, b.final.qpos)
        s = single.solve(t)
        np.testing.assert_array_equal(s.final.qpos, single.solve(t).final.qpos)
        assert a.converged == r.converged == s.converged
        if a.converged:
            np.testing.assert_allclose(a.final.qpos, s.final.qpos, atol=2e-3)


def test_bad_configuration(robot):
    with pytest.raises(UnknownNameError):
        RhythmIK(HandIK(robot), pairs=(("scapula_twist", "shoulder_roll"),))
    with pytest.raises(InvalidInputError):
        RhythmIK(HandIK(robot), pairs=(("scapula_roll", "shoulder_roll"),) * 2)
    with pytest.raises(InvalidInputError):
        RhythmIK(HandIK(robot), ratio=float("nan"))
