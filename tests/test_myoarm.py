"""MyoArm as a worked example (issue 28, part 5; examples/robots/myoarm): runs where the
``myo-sim`` package is installed (the set-up installs it, Makefile), skipped otherwise, except in
CI (``CI`` set), where it fails. Its model is written from the package into
a temporary folder; on it: the description's checks, the IK with the model's rhythm (20
targets of postures on the equalities), a reduced pretraining, control for a posture; the
model with the girdle set free of the humerus (``write_model.py --girdle free``), which no
description can hold; and the model with only the upward rotation free (``--girdle upward``),
which ``myoarm_ratio.toml`` describes with the paper's ratio (README.md, "With the paper's
ratio")."""

from __future__ import annotations

import importlib.util
import math
import os
import sys
import time
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

if importlib.util.find_spec("myo_sim") is None:
    if os.environ.get("CI"):
        raise ImportError("tests/test_myoarm.py needs myo-sim in CI: `make test` installs it")
    pytest.skip("needs myo-sim (pip install --no-deps myo-sim==0.2.4)", allow_module_level=True)

from bodyimage.control import BodyImageController  # noqa: E402
from bodyimage.exceptions import InvalidInputError, ModelError  # noqa: E402
from bodyimage.posture import HandIK, HandTarget, RhythmIK  # noqa: E402
from bodyimage.posture.results import FAILURES, failure_reason  # noqa: E402
from bodyimage.robot.couplings import joint_couplings  # noqa: E402
from bodyimage.robot.model import RobotModel  # noqa: E402
from bodyimage.selfimage import PretrainConfig, pretrain  # noqa: E402
from bodyimage.selfimage.pretrain import pretraining_domain, sample_group_postures  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "robots" / "myoarm"
TARGETS = 20
#: The paper's ratio rhythm on the scapula's upward rotation, as a description's arm has it.
RATIO_RHYTHM = 'rhythm = { acromioclavicular_r3_r = "shoulder_elv_r" }'


def _writer(script: str = "write_model"):
    spec = importlib.util.spec_from_file_location(f"myoarm_{script}", EXAMPLE / f"{script}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _write(output: Path, *options: str) -> None:
    writer = _writer()
    argv = sys.argv
    sys.argv = ["write_model.py", *options, "--output", str(output)]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            writer.main()
    finally:
        sys.argv = argv


@pytest.fixture(scope="module")
def robot(tmp_path_factory) -> RobotModel:
    folder = tmp_path_factory.mktemp("myoarm")
    _write(folder / "myoarm.xml")
    text = (EXAMPLE / "myoarm.toml").read_text()
    (folder / "myoarm.toml").write_text(text)
    return RobotModel.from_file(folder / "myoarm.toml")


@pytest.fixture(scope="module")
def free_model(robot) -> Path:
    """``write_model.py --girdle free`` beside the model's ``myoarm.xml``."""
    path = Path(robot.path).parent / "myoarm_free.xml"
    _write(path, "--girdle", "free")
    return path


def postures(robot: RobotModel, n: int, seed: int) -> np.ndarray:
    """Postures within the ranges and on the equalities, as ratio_vs_model.py draws them (the
    independent joints around keyframe ``initial``, σ 0.3 rad, clipped to their ranges
    narrowed by the couplings)."""
    q = _writer("ratio_vs_model").postures(robot, n, seed)
    assert all(robot.within_limits(x) for x in q)
    return q


def test_myoarm_is_described_with_its_own_rhythm(robot):
    couplings = robot.couplings("right")
    assert len(couplings) == 11 and len(robot.rhythm_couplings("right")) == 10
    ac3 = next(c for c in couplings if c.joint == "acromioclavicular_r3_r")
    assert ac3.partner == "shoulder_elv_r" and ac3.coefficients[1] == pytest.approx(0.396)
    with pytest.raises(InvalidInputError, match="rhythm ratio does not apply"):
        RhythmIK(HandIK(robot), ratio=0.4)


def test_myoarm_ik_with_the_models_rhythm(robot):
    targets = [HandTarget.from_pose("right", *robot.site_pose(q, "hand_grip"))
               for q in postures(robot, TARGETS, seed=0)]  # fmt: skip
    ik = HandIK(robot)
    coupled, paper = RhythmIK(ik, procedure="coupled"), RhythmIK(ik)
    times, reached = [], 0
    for t in targets:
        t0 = time.perf_counter()
        r = coupled.solve(t)
        times.append(time.perf_counter() - t0)
        pos, rot = robot.site_pose(r.qpos, "hand_grip")
        angle = math.acos(min(1.0, (np.trace(t.rotation.T @ rot) - 1.0) / 2.0))
        reached += r.converged and np.linalg.norm(pos - t.position) <= 1e-4 and angle <= 1.75e-3
        np.testing.assert_array_equal(r.qpos, robot.satisfy_couplings(r.qpos.copy()))
    assert reached >= TARGETS - 1, reached  # 200 of 200 targets when this was written
    assert np.median(times) <= 2e-3, np.median(times)  # 0.38 ms when this was written
    for t in targets:  # the paper's procedure: converged, or a reason why not
        r = paper.solve(t)
        assert r.converged or failure_reason(paper, t, r) in FAILURES


def test_myoarm_pretrains_on_its_sized_samples_away_from_the_elevation_singularity(robot):
    """The default pretraining (0.47° held-out when this was written, 4 min: README) draws
    7/4 of a small group's samples for the group's 7 independent joints, and keeps the
    humerus's elevation in [10°, 150°], away from where the plane of elevation turns nothing."""
    config = PretrainConfig.for_robot(robot)
    assert config.samples_of("arm") == (21000, 10500) and config.hidden_of("arm") == 288
    elevation = robot.qpos_index(["shoulder_elv_r"])[0]
    low, high = np.degrees(pretraining_domain(robot, config)[elevation])
    assert (low, high) == pytest.approx((10.0, 150.0))
    q = sample_group_postures(robot, robot.groups["arm"], 500, "range", config)
    assert np.all(np.degrees(q[:, elevation]) >= 10.0 - 1e-9)
    assert np.all(np.degrees(q[:, elevation]) <= 150.0 + 1e-9)


def test_myoarm_pretraining_and_control(robot):
    quick = {"range_samples": 2000, "task_samples": 1000, "adam_epochs": 5,
             "lbfgs_iterations": 50}  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a coarse fit at these settings, and says so
        image, report = pretrain(robot, PretrainConfig.for_robot(robot, **quick))
    assert list(image.networks) == ["arm"] and report.fit_rms_deg["arm"] < 15.0
    command = BodyImageController(image).command({})
    assert command.feasible and np.all(np.isfinite(command.lengths))
    assert np.all(command.tensions >= robot.holding_tensions[0] - 1e-9)


def test_myoarm_simulated_with_its_wraps_and_its_equalities(robot):
    """The simulated robot builds MyoArm's muscles with their wrapping surfaces: each guide's
    point of a path is its site's, also between two wraps (DELT1 wraps before and after its
    via points), and MuJoCo keeps the model's equalities on the plant."""
    from bodyimage.sim import Plant

    plant = Plant(0, wheel="none", robot=robot, task="reach")
    m, d = plant.physics
    guides = plant.guides
    between = 0
    for t, guide_site in zip(guides.pair_tendons, guides.path_points()[1], strict=True):
        path = slice(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t])
        geom = m.wrap_type[path] != mujoco.mjtWrap.mjWRAP_SITE
        site = np.flatnonzero(~geom & (m.wrap_objid[path] == guide_site))[0]
        between += bool(geom[:site].any() and geom[site + 1 :].any())
    assert between > 0
    plant.step(0.3)
    points, sites = guides.path_points()
    np.testing.assert_allclose(points, d.site_xpos[sites], atol=1e-12)
    elv = robot.qpos_index(["shoulder_elv_r"])[0]
    ac3 = robot.qpos_index(["acromioclavicular_r3_r"])[0]
    q = d.qpos[plant.nominal_addresses[0]]
    assert abs(q[ac3] - 0.396 * q[elv]) < math.radians(0.5)


def test_myoarm_refuses_a_ratio_rhythm_table(robot, tmp_path):
    """On the model's own girdle a ratio pair would contradict its equalities: refused."""
    text = (EXAMPLE / "myoarm.toml").read_text()
    ratio = text.replace('rhythm = "model"', RATIO_RHYTHM)
    assert ratio != text
    path = Path(robot.path).parent / "myoarm_table.toml"
    path.write_text(ratio)
    with pytest.raises(ModelError, match="a ratio rhythm pair may not hold a coupled joint"):
        RobotModel.from_file(path)


def test_myoarm_free_girdle_writes_and_loads(robot, free_model):
    """--girdle free: the five girdle joints free, each unrot joint -1 x its girdle joint (the
    pairs found from the model's coefficients), shoulder1_r2_r = -elv_angle_r kept, and the
    keyframes the model's own (on every new equality too: write_model checks it)."""
    model = mujoco.MjModel.from_xml_path(str(free_model))
    ties = {c.joint: (c.partner, c.coefficients) for c in joint_couplings(model)}
    unrot = {"unrotscap_r3_r": "sternoclavicular_r3_r", "unrotscap_r2_r": "sternoclavicular_r2_r",
             "unrothum_r1_r": "acromioclavicular_r1_r", "unrothum_r3_r": "acromioclavicular_r3_r",
             "unrothum_r2_r": "acromioclavicular_r2_r"}  # fmt: skip
    assert ties == {
        **{u: (g, (0.0, -1.0, 0.0, 0.0, 0.0)) for u, g in unrot.items()},
        "shoulder1_r2_r": ("elv_angle_r", (0.0, -1.0, 0.0, 0.0, 0.0)),
    }
    np.testing.assert_array_equal(model.key_qpos, robot.model.key_qpos)


def test_myoarm_free_girdle_is_no_robot_description(free_model):
    """A ratio rhythm on the free girdle is refused by the muscle check: no muscle of MyoArm
    drives the girdle on its own, so the group's muscles do not span its 12 independent
    joints (README.md, "With the paper's ratio")."""
    text = (EXAMPLE / "myoarm.toml").read_text()
    text = text.replace('model = "myoarm.xml"', 'model = "myoarm_free.xml"')
    text = text.replace('rhythm = "model"', RATIO_RHYTHM)
    path = free_model.parent / "myoarm_free_ratio.toml"
    path.write_text(text)
    with pytest.raises(ModelError, match="cannot drive every direction of its joints"):
        RobotModel.from_file(path)


def test_myoarm_girdle_span_agrees_with_the_check(robot):
    """girdle_span.py's table (README.md) says what the description check says: spanned with
    the girdle on the model's rhythm (myoarm.toml loads), not with all five free (refused)."""
    span = _writer("girdle_span")
    assert span.spans(robot, (), "model") == (7, True)
    assert span.spans(robot, span.GIRDLE, "held") == (12, False)


@pytest.fixture(scope="module")
def upward(robot) -> RobotModel:
    """``write_model.py --girdle upward`` and ``myoarm_ratio.toml`` beside the model's files."""
    folder = Path(robot.path).parent
    _write(folder / "myoarm_upward.xml", "--girdle", "upward")
    (folder / "myoarm_ratio.toml").write_text((EXAMPLE / "myoarm_ratio.toml").read_text())
    return RobotModel.from_file(folder / "myoarm_ratio.toml")


def test_myoarm_upward_girdle_writes_and_loads(robot, upward):
    """--girdle upward: only acromioclavicular_r3_r free of shoulder_elv_r, unrothum_r3_r -1 x
    it, every other equality and the keyframes the model's; its description has the paper's
    ratio on the upward rotation, the scapula held in steps 2 and 4 the two joints of it."""
    model = {c.joint: c for c in robot.couplings("right")}
    ties = {c.joint: c for c in upward.couplings("right")}
    assert set(model) - set(ties) == {"acromioclavicular_r3_r"}
    assert ties.pop("unrothum_r3_r").coefficients == (0.0, -1.0, 0.0, 0.0, 0.0)
    assert all(ties[j] == model[j] for j in ties)
    np.testing.assert_array_equal(upward.model.key_qpos, robot.model.key_qpos)
    assert upward.rhythm_pairs("right") == (("acromioclavicular_r3_r", "shoulder_elv_r"),)
    assert upward.scapula_joints("right") == ("acromioclavicular_r3_r", "unrothum_r3_r")
    assert upward.rhythm_ratio == pytest.approx(1.0 / 2.7)


@pytest.mark.parametrize("procedure", ["paper", "coupled"])
def test_myoarm_ratio_rhythm_keeps_every_equality(robot, upward, procedure):
    """The paper's ratio on the upward rotation, both procedures, on 20 targets of the model's
    own postures: all but one reached (all 20 when this was written; 199 and 199 of 200 by
    ratio_vs_model.py), every final posture on every equality to the last bit; the coupled one
    on the rhythm to the last bit too."""
    targets = [HandTarget.from_pose("right", *robot.site_pose(q, "hand_grip"))
               for q in postures(robot, TARGETS, seed=0)]  # fmt: skip
    rhythm = RhythmIK(HandIK(upward), procedure=procedure)
    scap, elv = upward.qpos_index(["acromioclavicular_r3_r", "shoulder_elv_r"])
    reached = 0
    for t in targets:
        r = rhythm.solve(t)
        pos, rot = upward.site_pose(r.qpos, "hand_grip")
        angle = math.acos(min(1.0, (np.trace(t.rotation.T @ rot) - 1.0) / 2.0))
        reached += r.converged and np.linalg.norm(pos - t.position) <= 1e-4 and angle <= 1.75e-3
        np.testing.assert_array_equal(r.qpos, upward.satisfy_couplings(r.qpos.copy()))
        assert upward.within_limits(r.qpos)
        if procedure == "coupled":
            assert r.qpos[scap] == rhythm.ratio * r.qpos[elv]
    assert reached >= TARGETS - 1, reached


def test_ratio_vs_model_script_runs(upward, tmp_path, capsys):
    """examples/robots/myoarm/ratio_vs_model.py (README.md's numbers, on 200 targets) on 5."""
    import json

    out = tmp_path / "ratio_vs_model.json"
    folder = str(Path(upward.path).parent)
    doc = _writer("ratio_vs_model").main(["--targets", "5", "--folder", folder, "--json", str(out)])
    assert (
        json.loads(out.read_text()) == doc
        and "myoarm_ratio.toml coupled" in capsys.readouterr().out
    )
    assert doc["ratio"] == pytest.approx(1.0 / 2.7) and doc["model_ratio"] == pytest.approx(0.396)
    for r in doc["ratio_procedures"].values():
        assert r["max_equality_deviation_rad"] == 0.0 and r["vs_model_coupled"]["targets"] >= 4
