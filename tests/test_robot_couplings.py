"""Coupled joints (issue 28, part 2): the model's joint equalities (polycoef) make dependent
joints. The IK moves the independent joints only and keeps every equality exactly, pretraining
draws only postures on them, `rhythm = "model"` names them as the rhythm, and a description
with an equality the code cannot honour is refused with one line naming what and where."""

from __future__ import annotations

import math
import re

import mujoco
import numpy as np
import pytest

from bodyimage.control import BodyImageController
from bodyimage.exceptions import InvalidInputError, ModelError
from bodyimage.posture import HandIK, HandTarget, RhythmIK
from bodyimage.robot.model import RobotModel
from bodyimage.selfimage import BodyImage
from bodyimage.selfimage.pretrain import PretrainConfig, pretrain, sample_group_postures
from robot_files import OTHER_TOML, edited_copy, other_copy, violation

COUPLED = OTHER_TOML.parent.parent / "coupled_robot"
COUPLED_TOML = COUPLED / "coupled.toml"
COUPLED_XML = COUPLED / "coupled.xml"
TARGETS = 150


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_file(COUPLED_TOML)


def coupled_postures(robot: RobotModel, n: int, seed: int) -> np.ndarray:
    """``n`` full qpos (rad) within every range and on the equalities: each independent arm
    joint uniform in its range narrowed to keep its coupled joints in theirs (rad)."""
    rng = np.random.default_rng(seed)
    names = robot.arm_joints("right")
    lim = robot.coupled_limits("right")
    deps = {c.joint for c in robot.couplings("right")}
    q = np.tile(robot.keyframe("initial"), (n, 1))
    for k, j in enumerate(names):
        if j not in deps:
            q[:, robot.qpos_index([j])[0]] = rng.uniform(*lim[k], n)
    robot.satisfy_couplings(q)
    assert all(robot.within_limits(x) for x in q)
    return q


def target_of(robot: RobotModel, q: np.ndarray) -> HandTarget:
    return HandTarget.from_pose("right", *robot.site_pose(q, "grip"))


def test_couplings_follow_mujocos_convention(robot):
    q = coupled_postures(robot, 20, seed=1)
    assert max(violation(robot, x) for x in q) < 1e-12
    moved = q.copy()
    moved[:, robot.qpos_index(["girdle_swing"])[0]] += 0.1
    assert min(violation(robot, x) for x in moved) > 0.09  # the check sees a broken equality
    swing = robot.couplings("right")[1]
    x = np.linspace(-1.5, 0.5, 7)
    h = 1e-6
    np.testing.assert_allclose(
        swing.slope(x), (swing.value(x + h) - swing.value(x - h)) / (2 * h), atol=1e-8
    )


def test_reduced_jacobian_is_the_chain_rule(robot):
    """J_u = J_q E(u), E's coupled entries p'(x): against finite differences of the hand."""
    ik = HandIK(robot)
    arm = ik.reduced_arm("right")
    q = coupled_postures(robot, 1, seed=2)[0]
    sl = arm.chain.qslice
    u = q[sl][arm.reduced]
    data = mujoco.MjData(ik.model)

    def hand(u_):
        data.qpos[:] = q
        data.qpos[sl] = arm.expand(u_, q[sl])
        mujoco.mj_kinematics(ik.model, data)
        return data.site_xpos[arm.chain.site].copy()

    hand(u)
    mujoco.mj_comPos(ik.model, data)
    jp = np.zeros((3, ik.model.nv))
    mujoco.mj_jacSite(ik.model, data, jp, None, arm.chain.site)
    analytic = jp[:, sl] @ arm.jacobian_map(q[sl])
    h = 1e-6
    numeric = np.column_stack(
        [(hand(u + h * e) - hand(u - h * e)) / (2 * h) for e in np.eye(u.size)]
    )
    np.testing.assert_allclose(analytic, numeric, atol=1e-7)


@pytest.fixture(scope="module")
def solved(robot):
    q = coupled_postures(robot, TARGETS, seed=28)
    targets = [target_of(robot, x) for x in q]
    ik = HandIK(robot)
    coupled = RhythmIK(ik, procedure="coupled")
    paper = RhythmIK(ik)
    return targets, [coupled.solve(t) for t in targets], [paper.solve(t) for t in targets], ik


def test_coupled_ik_reaches_and_keeps_every_equality(robot, solved):
    """≥ 99 % of 150 targets of postures on the equalities reached to 0.1 mm / 0.1° (150
    when this was written), every posture exactly on the equalities and within the ranges."""
    targets, coupled, _, ik = solved
    ok = 0
    for t, r in zip(targets, coupled, strict=True):
        pos, rot = robot.site_pose(r.qpos, "grip")
        angle = math.acos(min(1.0, (np.trace(t.rotation.T @ rot) - 1) / 2))
        ok += r.converged and np.linalg.norm(pos - t.position) <= 1e-4 and angle <= 1.75e-3
        np.testing.assert_array_equal(r.qpos, robot.satisfy_couplings(r.qpos.copy()))
        assert robot.within_limits(r.qpos) and violation(robot, r.qpos) < 1e-12
    assert ok >= 0.99 * TARGETS, ok
    plain = ik.solve(targets[0])  # the hand IK alone keeps them too
    assert plain.converged
    np.testing.assert_array_equal(plain.qpos, robot.satisfy_couplings(plain.qpos.copy()))
    assert ik.coupled_sides == ("right",)


def test_the_paper_procedure_uses_the_models_coupling_as_the_rhythm(robot, solved):
    """Step 3 sets each coupled scapula joint to the model's polynomial of its partner's step-2
    angle (not A ×); the result reports the rest by a reason."""
    targets, _, paper, _ = solved
    laws = {c.joint: c for c in robot.rhythm_couplings("right")}
    assert set(laws) == {"girdle_lift", "girdle_swing"}
    for r in paper[:20]:
        for joint, commanded in r.scapula_commanded.items():
            partner = r.fixed_scapula.qpos[robot.qpos_index([laws[joint].partner])[0]]
            assert commanded == pytest.approx(float(laws[joint].value(partner)), abs=1e-15)
    assert sum(r.converged for r in paper) >= 0.8 * TARGETS
    with pytest.raises(InvalidInputError, match='rhythm = "model"'):
        RhythmIK(HandIK(robot), ratio=0.4)


def test_pretraining_draws_postures_on_the_equalities(robot):
    for group in robot.groups.values():
        q = sample_group_postures(robot, group, 200, "range")
        np.testing.assert_array_equal(q, robot.satisfy_couplings(q.copy()))
        assert all(robot.within_limits(x) for x in q)
    girdle = sample_group_postures(robot, robot.group("girdle"), 200, "range")
    assert np.ptp(girdle[:, robot.qpos_index(["girdle_lift"])[0]]) > 0.3  # the girdle moves
    quick = {"range_samples": 2000, "task_samples": 1000, "adam_epochs": 5,
             "lbfgs_iterations": 50}  # fmt: skip
    with pytest.warns(UserWarning, match="shoulder"):  # quick settings: a coarse fit
        _, report = pretrain(robot, PretrainConfig.for_robot(robot, **quick))
    # Uncoupled Tern with these settings, when this was written: girdle 0.22°, shoulder 2.48°,
    # elbow 0.23°; coupled: 0.20°, 2.48°, 0.23°.
    assert max(report.fit_rms_deg.values()) < 3.0, report.fit_rms_deg


def _refused(tmp_path, xml_edits=(), toml_edits=(), source=COUPLED_TOML) -> str:
    xml = COUPLED_XML.read_text()
    for old, new in xml_edits:
        assert old in xml, old
        xml = xml.replace(old, new)
    (tmp_path / "m.xml").write_text(xml)
    edits = (*toml_edits, (r'^model = "[^"]+"', f'model = "{tmp_path / "m.xml"}"'))
    path = edited_copy(tmp_path, source, *edits, name="r.toml")
    with pytest.raises(ModelError) as info:
        RobotModel.from_file(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    return message


SWING = (
    '<joint name="swing_rhythm" joint1="girdle_swing" joint2="shoulder_flex" '
    'polycoef="0 -0.15 0.04 0 0"/>'
)


@pytest.mark.parametrize(
    ("xml_edits", "toml_edits", "expected"),
    [
        ([("</equality>", '<connect body1="ulna" body2="chest" anchor="0 0 0"/></equality>')],
         (), r"arms\.right\.joints: the model's connect equality .* only joint equalities"),
        ([("</equality>", '<tendon tendon1="flexor"/></equality>')],
         (), r"arms\.right\.joints: the model's tendon equality"),
        ([('<body name="head" pos="-0.02 0 0.13">',
           '<body name="head" pos="-0.02 0 0.13"><joint name="neck" axis="0 0 1" range="-1 1"/>'),
          (SWING, SWING.replace('joint2="shoulder_flex"', 'joint2="neck"'))],
         (), r"arms\.right\.joints: 'girdle_swing' is coupled .* 'neck', a joint outside the arm"),
        ([("</equality>", '<joint joint1="wrist_bend" joint2="wrist_turn"/></equality>')],
         (), r"arms\.right\.servos: 'wrist_bend' is coupled"),
        ([("</equality>", '<joint joint1="shoulder_abduct" joint2="shoulder_twist"/></equality>')],
         (), r"'girdle_lift' is coupled .* which .* couples in turn"),
        ([(SWING, SWING.replace('"0 -0.15 0.04 0 0"', '"0.5 0 -0.5 0 0"')
                 .replace("shoulder_flex", "shoulder_twist"))],  # twist ±60°: |twist| >= 31°
         (), r"'swing_rhythm': angles in more than one interval of 'shoulder_twist'"),
        ([], ((r'^rhythm = "model"', 'rhythm = { girdle_lift = "shoulder_abduct" }'),),
         r"arms\.right\.rhythm\.girdle_lift: 'girdle_lift' is coupled .* ratio rhythm pair"),
    ],
)  # fmt: skip
def test_what_the_code_cannot_honour_is_refused_in_one_line(
    tmp_path, xml_edits, toml_edits, expected
):
    assert re.search(expected, _refused(tmp_path, xml_edits, toml_edits))


def test_rhythm_model_without_a_coupling_is_refused(tmp_path):
    path = other_copy(tmp_path, (r"^rhythm = \{.*\}", 'rhythm = "model"'))
    with pytest.raises(ModelError, match=r"arms\.right\.rhythm: \"model\" .* no joint equality"):
        RobotModel.from_file(path)
    kengoro = RobotModel()
    assert not kengoro.has_couplings and HandIK(kengoro).coupled_sides == ()


def test_a_group_spans_its_coupled_joints_through_their_partners(tmp_path):
    """A coupled joint no muscle moves on its own (MyoArm's clavicle and scapula) is driven
    through its partner: the group's spanning is checked in its independent coordinates."""
    xml = COUPLED_XML.read_text()
    for muscle in ("levator", "subclavius", "retractor"):
        xml = re.sub(rf'\s*<spatial name="{muscle}">.*?</spatial>', "", xml)
        xml = re.sub(rf'\s*<motor name="{muscle}" tendon="{muscle}"/>', "", xml)
    (tmp_path / "m.xml").write_text(xml)
    edits = (
        (r'^model = "[^"]+"', f'model = "{tmp_path / "m.xml"}"'),
        (r"^\[groups\.girdle\].*\narm = .*\njoints = .*\nmuscles = .*\n", ""),
        (
            r'^joints = \["shoulder_abduct"',
            'joints = ["girdle_lift", "girdle_swing", "shoulder_abduct"',
        ),
    )
    robot = RobotModel.from_file(edited_copy(tmp_path, COUPLED_TOML, *edits, name="r.toml"))
    assert robot.group("shoulder").joints[:2] == ("girdle_lift", "girdle_swing")
    q = coupled_postures(robot, 1, seed=4)[0]
    assert RhythmIK(HandIK(robot), procedure="coupled").solve(target_of(robot, q)).converged
    # Control's holding tensions balance the independent coordinates: the girdle's torque is
    # carried onto the shoulder by the chain rule (no muscle could hold the girdle alone).
    command = BodyImageController(BodyImage.untrained(robot, hidden=4)).command({})
    assert command.feasible, command.torque_residual
    assert np.abs(command.torque_residual["shoulder"]).max() < 1e-9


def test_ik_command_on_the_coupled_robot_says_whose_rhythm_is_the_models(robot, solved, tmp_path):
    import json

    from typer.testing import CliRunner

    from bodyimage.cli import app
    from bodyimage.formats import validate

    entries = [{"arm": "right", "position": t.position.tolist()} for t in solved[0][:4]]
    source = tmp_path / "targets.json"
    source.write_text(json.dumps({"format_version": 1, "targets": entries}))
    for procedure in ("paper", "coupled"):
        out = tmp_path / f"{procedure}.json"
        args = ["--robot", str(COUPLED_TOML), "ik", "--input", str(source), "-o", str(out)]
        res = CliRunner().invoke(app, [*args, "--procedure", procedure])
        assert res.exit_code == 0, res.output
        written = json.loads(out.read_text())
        validate(written, "ik_result")
        assert written["model_rhythm_arms"] == ["right"]
        if procedure == "coupled":
            for record in written["results"]:
                q = robot.as_qpos(record["joint_angles_rad"])
                assert record["converged"] and violation(robot, q) < 1e-12
    res = CliRunner().invoke(app, [*args, "--overwrite", "--rhythm-ratio", "0.4"])
    assert res.exit_code == 2 and "rhythm ratio does not apply" in res.output


def test_model_info_names_each_coupling_and_the_models_rhythm():
    """``model info`` says which joints the model's equalities set, from which partner, and
    that the arm's rhythm is the model's (not the ratio A): tables and schema-valid JSON."""
    import json

    from typer.testing import CliRunner

    from bodyimage.cli import app
    from bodyimage.formats import validate

    runner = CliRunner()
    args = ["--robot", str(COUPLED_TOML), "model", "info"]
    doc = json.loads(runner.invoke(app, [*args, "--json"]).output)
    validate(doc, "model_info")
    drive = {j["name"]: j for j in doc["joints"]}
    lift = drive["girdle_lift"]
    assert lift["drive"] == "coupled" and lift["coupled_to"]["joint"] == "shoulder_abduct"
    assert lift["coupled_to"]["coefficients"] == [0.0, 0.3, 0.0, 0.0, 0.0]
    assert drive["shoulder_abduct"]["drive"] == "muscles"
    assert drive["wrist_turn"]["drive"] == "servo"
    assert doc["arms"][0]["rhythm_kind"] == "model"
    table = runner.invoke(app, args, env={"COLUMNS": "200"}).output
    assert "coupled: 0.3 x shoulder_abduct" in table
    assert "coupled to shoulder_flex (polycoef)" in table  # the quadratic one
    assert "the model's joint equalities (rhythm = \"model\")" in table
    assert "ratio A" not in table
