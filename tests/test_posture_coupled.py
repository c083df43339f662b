"""The coupled rhythm procedure (issue 28, part 3): the rhythm held on the final posture.

The issue's user tried a small arm with a narrow ±30° wrist: the paper's four steps put the
scapula at A × the shoulder angle of step 2 and then insist on it, so they missed targets that a
posture within the joint ranges and exactly on the rhythm reaches. The coupled procedure solves
in reduced coordinates (the shoulder and distal joints free, each coupled scapula joint A × its
partner) and must reach every such target.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.formats import validate
from bodyimage.posture import HandIK, HandTarget, RhythmIK
from bodyimage.posture.results import result_record
from bodyimage.robot.model import RobotModel
from robot_files import OTHER_XML, other_copy

POS_TOL = 1e-4  # m: 0.1 mm
ORI_TOL = math.radians(0.1)  # rad
#: Targets from postures on the rhythm (the issue's user had 120).
TARGETS = 150


def narrow_wrist_xml() -> str:
    """The second test robot with the issue's narrow wrist: both wrist joints ±30°."""
    xml = OTHER_XML.read_text()
    for joint in ("wrist_turn", "wrist_bend"):
        start = xml.index(f'<joint name="{joint}"')
        end = xml.index("/>", start)
        old = xml[start:end]
        new = old.replace(old[old.index('range="') : old.index('"', old.index('range="') + 7) + 1],
                          'range="-30 30"')  # fmt: skip
        xml = xml[:start] + new + xml[end:]
    return xml


@pytest.fixture(scope="module")
def narrow(tmp_path_factory) -> RobotModel:
    folder = tmp_path_factory.mktemp("narrow")
    robot = RobotModel.from_file(other_copy(folder, model=narrow_wrist_xml()))
    lim = np.degrees(robot.joint_limits(["wrist_turn", "wrist_bend"]))
    np.testing.assert_allclose(lim, [[-30, 30], [-30, 30]])
    return robot


def rhythm_postures(robot: RobotModel, side: str, n: int, seed: int) -> np.ndarray:
    """``n`` full qpos (rad) within every joint range and exactly on the rhythm: each joint of
    the arm outside the scapula uniform in its range (a partner's narrowed to where A × it stays
    within its scapula joint's range), each coupled scapula joint A × its partner, the other
    scapula joints at keyframe ``initial``. Written from the description, not the solver."""
    rng = np.random.default_rng(seed)
    ratio = robot.rhythm_ratio
    scapula = robot.scapula_joints(side)
    free = [j for j in robot.arm_joints(side) if j not in scapula]
    lim = {j: list(r) for j, r in zip(free, robot.joint_limits(free), strict=True)}
    for scap, partner in robot.rhythm_pairs(side):
        lo, hi = sorted(robot.joint_limits([scap])[0] / ratio)
        lim[partner] = [max(lim[partner][0], lo), min(lim[partner][1], hi)]
    base = robot.keyframe("initial")
    out = np.tile(base, (n, 1))
    for j in free:
        out[:, robot.qpos_index([j])[0]] = rng.uniform(*lim[j], n)
    for scap, partner in robot.rhythm_pairs(side):
        out[:, robot.qpos_index([scap])[0]] = ratio * out[:, robot.qpos_index([partner])[0]]
    assert all(robot.within_limits(q) for q in out)
    return out


def fk_target(robot: RobotModel, side: str, q: np.ndarray) -> HandTarget:
    pos, rot = robot.site_pose(q, robot.hand_site(side))
    return HandTarget.from_pose(side, pos, rot)


def reached(robot: RobotModel, target: HandTarget, q: np.ndarray) -> bool:
    """Within 0.1 mm and 0.1° of ``target`` by forward kinematics of ``q``."""
    pos, rot = robot.site_pose(q, robot.hand_site(target.side))
    cos = (np.trace(target.rotation.T @ rot) - 1.0) / 2.0
    ori = float(np.arccos(np.clip(cos, -1.0, 1.0)))
    return float(np.linalg.norm(pos - target.position)) <= POS_TOL and ori <= ORI_TOL


def on_rhythm(robot: RobotModel, side: str, q: np.ndarray) -> float:
    """Largest |θ_scapula − A θ_partner| (rad) of ``q``."""
    pairs = robot.rhythm_pairs(side)
    scap = q[robot.qpos_index([a for a, _ in pairs])]
    partner = q[robot.qpos_index([b for _, b in pairs])]
    return float(np.abs(scap - robot.rhythm_ratio * partner).max())


@pytest.fixture(scope="module")
def narrow_solved(narrow):
    qs = rhythm_postures(narrow, "right", TARGETS, seed=28)
    targets = [fk_target(narrow, "right", q) for q in qs]
    ik = HandIK(narrow)
    paper, coupled = RhythmIK(ik), RhythmIK(ik, procedure="coupled")
    return targets, [paper.solve(t) for t in targets], [coupled.solve(t) for t in targets]


def test_coupled_reaches_every_target_a_posture_on_the_rhythm_reaches(narrow, narrow_solved):
    """≥ 99 % of 150 targets of postures within the ranges, on the rhythm, reached to 0.1 mm /
    0.1° by `--procedure coupled` (150 when this was written), its postures on the rhythm and
    within the ranges; the paper's four steps reach fewer: 128 of 150 when this was written
    (step 2 blocked by a limit on 85, then 12 failed with joint_limits, 10 out_of_reach)."""
    targets, paper, coupled = narrow_solved
    ok = [r.converged and reached(narrow, t, r.qpos) for t, r in zip(targets, coupled, strict=True)]
    assert sum(ok) >= 0.99 * TARGETS, f"coupled reached {sum(ok)} of {TARGETS}"
    for r in coupled:
        assert narrow.within_limits(r.qpos)
        assert on_rhythm(narrow, "right", r.qpos) < 1e-12
        assert r.procedure == "coupled" and r.rhythm_scale == 1.0
    by_paper = sum(
        r.converged and reached(narrow, t, r.qpos) for t, r in zip(targets, paper, strict=True)
    )
    assert by_paper < 0.9 * TARGETS, f"the paper's procedure reached {by_paper} of {TARGETS}"


def test_kengoro_coupled_holds_the_rhythm_and_keeps_the_uncoupled_scapula_joint():
    robot = RobotModel()
    coupled = RhythmIK(HandIK(robot), procedure="coupled")
    pitch = robot.qpos_index(["left_scapula_pitch", "right_scapula_pitch"])
    initial = robot.keyframe("initial")
    for side in robot.arms:
        for q in rhythm_postures(robot, side, 30, seed=3):
            target = fk_target(robot, side, q)
            result = coupled.solve(target)
            assert result.converged and reached(robot, target, result.qpos)
            assert on_rhythm(robot, side, result.qpos) < 1e-12
            np.testing.assert_array_equal(result.qpos[pitch], initial[pitch])
    assert RhythmIK(HandIK(robot)).procedure == "paper"  # the paper's four steps by default


def test_a_blocked_step_two_is_reported_and_the_procedure_carries_on(narrow, narrow_solved):
    """Where step 2 is blocked by a joint limit, the paper's procedure goes on from its closest
    posture, and the result says so (fixed_scapula_converged, fixed_scapula_joints_at_limit)."""
    targets, paper, _ = narrow_solved
    rhythm = RhythmIK(HandIK(narrow))
    blocked = [k for k, r in enumerate(paper) if not r.fixed_scapula_converged]
    assert blocked, "no target blocked step 2 on the narrow wrist"
    carried, limits = 0, set()
    for k in blocked:
        record = result_record(rhythm, k, targets[k], paper[k], 0.0)
        assert record["fixed_scapula_converged"] is False
        at_limit = record["fixed_scapula_joints_at_limit"]
        assert at_limit, "a blocked step 2 names the limits that blocked it"
        assert not set(at_limit) & {"girdle_lift", "girdle_swing"}  # held, not blocking
        limits.update(at_limit)
        carried += record["converged"]
    assert {"wrist_turn", "wrist_bend"} & limits  # the narrow wrist blocks step 2
    assert carried > 0  # steps 3-4 from the closest posture do reach some of them
    k = next(k for k, r in enumerate(paper) if r.fixed_scapula_converged)
    record = result_record(rhythm, k, targets[k], paper[k], 0.0)
    assert record["fixed_scapula_converged"] is True
    assert record["fixed_scapula_joints_at_limit"] == []


def test_ik_command_runs_the_coupled_procedure(narrow, narrow_solved, tmp_path):
    targets = narrow_solved[0][:6]
    entries = [
        {"arm": t.side, "position": t.position.tolist(), "quaternion": t.quaternion.tolist()}
        for t in targets
    ]
    source = tmp_path / "targets.json"
    source.write_text(json.dumps({"format_version": 1, "targets": entries}))
    robot_file = other_copy(tmp_path, model=narrow_wrist_xml())
    out = tmp_path / "result.json"
    args = ["--robot", str(robot_file), "ik", "--input", str(source), "-o", str(out)]
    res = CliRunner().invoke(app, [*args, "--procedure", "coupled"])
    assert res.exit_code == 0, res.output
    written = json.loads(out.read_text())
    validate(written, "ik_result")
    assert written["procedure"] == "coupled"
    for record in written["results"]:
        assert record["converged"] and record["fixed_scapula_converged"] is None
        q = narrow.as_qpos(record["joint_angles_rad"])
        assert on_rhythm(narrow, "right", q) < 1e-12
    # Worker processes build the same solver (the procedure travels with the solver's spec).
    two = ["--overwrite", "--procedure", "coupled", "--workers", "2"]
    res = CliRunner().invoke(app, [*args, *two])
    assert res.exit_code == 0, res.output
    parallel = json.loads(out.read_text())["results"]
    strip = [{k: v for k, v in r.items() if k != "time_s"} for r in written["results"]]
    assert [{k: v for k, v in r.items() if k != "time_s"} for r in parallel] == strip
    res = CliRunner().invoke(app, [*args, "--overwrite", "--procedure", "fast"])
    assert res.exit_code == 2
    assert res.output.strip() == "error: --procedure must be paper or coupled; got 'fast'."


def test_a_rhythm_no_posture_can_hold_is_refused_by_name(tmp_path):
    """A pair whose ranges admit no angle with θ_scapula = A θ_partner: one line naming both."""
    xml = OTHER_XML.read_text().replace(
        '<joint name="girdle_lift" axis="-1 0 0" range="-10 30"/>',
        '<joint name="girdle_lift" axis="-1 0 0" range="5 30"/>',
    )
    robot = RobotModel.from_file(other_copy(tmp_path, model=xml))
    ik = HandIK(robot)
    pairs = (("girdle_lift", "elbow_bend"),)  # A × [-140°, 0°] never reaches [5°, 30°]
    RhythmIK(ik, pairs=pairs)  # the paper's procedure clips (and reports it)
    with pytest.raises(InvalidInputError, match="'elbow_bend'.*'girdle_lift'"):
        RhythmIK(ik, pairs=pairs, procedure="coupled")
    with pytest.raises(UnknownNameError, match="rhythm procedure 'fast'"):
        RhythmIK(ik, procedure="fast")
