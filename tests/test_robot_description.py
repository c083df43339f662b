"""The robot description (docs/robot.md): Kengoro's as shipped, a second robot, and what a
description that does not fit its model is refused with."""

from __future__ import annotations

import shutil
from dataclasses import replace

import numpy as np
import pytest

from bodyimage.control.tensions import TensionLimits
from bodyimage.exceptions import InvalidInputError, ModelError
from bodyimage.posture.rhythm import DEFAULT_RHYTHM_RATIO
from bodyimage.robot.description import kengoro_description, kengoro_path, load_description
from bodyimage.robot.model import RobotModel, default_model_path, default_scene_path
from bodyimage.selfimage.pretrain import PretrainConfig
from robot_files import OTHER_TOML, OTHER_XML, kengoro_copy, other_copy


@pytest.fixture(scope="module")
def other() -> RobotModel:
    return RobotModel.from_file(OTHER_TOML)


def test_kengoro_is_the_description_of_docs_architecture(robot):
    d = kengoro_description()
    assert d.source == kengoro_path() and d.model == default_model_path().resolve()
    assert robot.arms == ("left", "right")
    assert list(robot.groups) == ["left_scapula", "left_arm", "right_scapula", "right_arm"]
    for side in robot.arms:
        assert robot.scapula_joints(side) == robot.arm_joints(side)[:3]
        assert robot.servo_joints(side) == robot.arm_joints(side)[7:]
        assert robot.hand_site(side) == f"{side}_hand_grip"
        assert robot.rhythm_pairs(side) == (
            (f"{side}_scapula_roll", f"{side}_shoulder_roll"),
            (f"{side}_scapula_yaw", f"{side}_shoulder_yaw"),
        )
    assert (robot.body_frame, robot.head_camera) == ("torso", "head_camera")
    # The defaults that were constants before the description are its values, exactly.
    assert robot.rhythm_ratio == DEFAULT_RHYTHM_RATIO == 1.0 / 2.7
    assert PretrainConfig.for_robot(robot) == PretrainConfig()
    assert TensionLimits.for_robot(robot) == TensionLimits()
    assert robot.is_kengoro


def test_a_copy_of_kengoro_is_kengoro_and_an_edited_one_is_not(tmp_path):
    for path in (default_model_path(), default_scene_path(), kengoro_path()):
        shutil.copy(path, tmp_path / path.name)
    assert RobotModel.from_file(tmp_path / "kengoro.toml").is_kengoro
    (tmp_path / "edited").mkdir()
    edited = kengoro_copy(tmp_path / "edited", (r"^ratio = .*$", "ratio = 0.5"))
    assert not RobotModel.from_file(edited).is_kengoro


def test_the_second_robot(other):
    assert other.name == "tern" and other.arms == ("right",)
    assert len(other.joint_names) == 8 and len(other.muscle_names) == 10
    assert {g: len(other.group(g).muscles) for g in other.groups} == {
        "girdle": 3,
        "shoulder": 5,
        "elbow": 2,
    }
    assert other.scapula_joints("right") == ("girdle_lift", "girdle_swing")
    assert other.servo_joint_names == ("wrist_turn", "wrist_bend")
    assert other.rhythm_ratio == 0.4 and not other.is_kengoro
    assert other.path == OTHER_XML.resolve()
    # Its own pretraining domain and tension range, from its description.
    cfg = PretrainConfig.for_robot(other)
    assert cfg.tension_range == (5.0, 200.0)
    assert cfg.range_overrides == (("shoulder_flex", np.radians(-75.0), np.radians(30.0)),)
    assert TensionLimits.for_robot(other) == TensionLimits(10.0, 180.0)
    skeleton = other.kinematic_skeleton
    assert skeleton.nsite == 1 and skeleton.ntendon == 0


@pytest.mark.parametrize(
    ("edits", "expected"),
    [
        (((r"^ratio = 0.4$", 'ratio = "fast"'),), ["rhythm.ratio", "must be a number"]),
        (((r"^name = .*$", 'name = "tern"\ncolour = "red"'),), ["colour", "unknown key"]),
        (((r'^hand_site = "grip"$', "hand_site = 3"),), ["arms.right.hand_site", "string"]),
        (((r"^\[arms.right\]$", "[arms.middle]"),), ["arms.middle", "'left' or 'right'"]),
        (((r'"wrist_turn", "wrist_bend"\]$', '"wrist_turn"]'),), ["arms.right.joints", "servo"]),
        (
            ((r'^muscles = \["flexor", "extensor"\]$', 'muscles = ["flexor", "levator"]'),),
            ["groups.elbow.muscles[1]", "groups.girdle"],
        ),
        (
            ((r"girdle_lift = \"shoulder_abduct\"", 'girdle_lift = "wrist_bend"'),),
            ["arms.right.rhythm.girdle_lift", "muscle-driven"],
        ),
        (((r"^working_N = .*$", "working_N = [200.0, 5.0]"),), ["tensions.working_N", "below"]),
        (
            ((r"^\[tensions\]\n", ""), (r"^working_N = .*\n", ""), (r"^holding_N = .*\n", "")),
            ["tensions", "missing"],
        ),  # fmt: skip
    ],
)
def test_bad_entries_are_named(tmp_path, edits, expected):
    path = other_copy(tmp_path, *edits)
    with pytest.raises(InvalidInputError) as info:
        load_description(path)
    message = str(info.value)
    for text in [str(path), "docs/robot.md", *expected]:
        assert text in message, message


def test_files_that_are_no_description(tmp_path):
    with pytest.raises(InvalidInputError, match="not found"):
        load_description(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = = 'x'\n")
    with pytest.raises(InvalidInputError, match=r"bad.toml is not TOML: .*line 1"):
        load_description(bad)
    bad.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InvalidInputError, match="not UTF-8"):
        load_description(bad)


def _flexing_extensor() -> str:
    """The second robot with its extensor routed in front of the elbow: both elbow muscles
    flex it, so the elbow group cannot extend it."""
    xml = OTHER_XML.read_text()
    for site, pos in (
        ("extensor_origin", "0.02 0 -0.1"),
        ("extensor_via", "0.024 0 -0.2"),
        ("extensor_insertion", "0.02 0 -0.03"),
    ):
        start = xml.index(f'name="{site}" pos="') + len(f'name="{site}" pos="')
        xml = xml[:start] + pos + xml[xml.index('"', start) :]
    return xml


@pytest.mark.parametrize(
    ("edits", "model", "expected"),
    [
        (
            (
                (r'"elbow_bend",\n', '"elbow_hinge",\n'),
                (r'\["elbow_bend"\]', '["elbow_hinge"]'),
                (r'"elbow_bend"\]$', '"elbow_hinge"]'),
            ),
            None,
            ["arms.right.joints", "lacks the joint(s) ['elbow_hinge']"],
        ),
        (
            (
                (
                    r'^joints = \["girdle_lift", "girdle_swing"\]$',
                    'joints = ["girdle_lift", "girdle_swing", "shoulder_twist"]',
                ),
                (r'"shoulder_flex", "shoulder_twist"\]', '"shoulder_flex"]'),
            ),
            None,
            ["groups.girdle", "does not span its joints", "['shoulder_twist']"],
        ),  # fmt: skip
        ((), _flexing_extensor(), ["groups.elbow", "does not span its joints", "cannot drive"]),
        (
            ((r'"dorsal"\]', '"dorsal", "flexor"]'), (r'"flexor", "extensor"\]', '"extensor"]')),
            None,
            ["groups.shoulder.muscles", "'flexor' also moves ['elbow_bend']"],
        ),
        (
            ((r'^hand_site = "grip"$', 'hand_site = "palm_centre"'),),
            None,
            ["arms.right.hand_site", "lacks the site(s) ['palm_centre']"],
        ),
        (((r'^head_camera = "eye"$', 'head_camera = "nose"'),), None, ["head_camera", "'nose'"]),
    ],
)
def test_descriptions_that_do_not_fit_the_model(tmp_path, edits, model, expected):
    path = other_copy(tmp_path, *edits, model=model)
    with pytest.raises(ModelError) as info:
        RobotModel.from_file(path)
    message = str(info.value)
    for text in [str(path), "docs/robot.md", *expected]:
        assert text in message, message


def test_a_muscle_of_the_other_arm_is_refused(tmp_path):
    path = kengoro_copy(
        tmp_path,
        (r'^  "left_biceps",$', '  "swapped",'),
        (r'^  "right_biceps",$', '  "left_biceps",'),
        (r'^  "swapped",$', '  "right_biceps",'),
    )
    with pytest.raises(ModelError) as info:
        RobotModel.from_file(path)
    message = str(info.value)
    for text in ["groups.left_arm.muscles", "'right_biceps' is a muscle of arm 'right'"]:
        assert text in message, message


def test_arm_chain_rules(tmp_path):
    swapped = (
        r'^  "shoulder_flex",\n  "shoulder_twist",$',
        '  "shoulder_twist",\n  "shoulder_flex",',
    )
    reordered = other_copy(tmp_path, swapped)
    with pytest.raises(ModelError, match="contiguous in qpos, in order"):
        RobotModel.from_file(reordered)


def test_the_example_of_docs_robot_md_is_the_second_robots_file(tmp_path):
    """docs/robot.md's full example is tests/data/other_robot/other.toml, key for key."""
    import re
    from pathlib import Path

    doc = (Path(__file__).parents[1] / "docs" / "robot.md").read_text()
    (example,) = [b for b in re.findall(r"```toml\n(.*?)```", doc, flags=re.S) if "tern" in b]
    shutil.copy(OTHER_XML, tmp_path / "other.xml")
    (tmp_path / "other.toml").write_text(example)
    documented = load_description(tmp_path / "other.toml")
    assert replace(documented, model=OTHER_XML.resolve()) == load_description(OTHER_TOML)


def test_a_target_for_an_arm_the_robot_lacks(other):
    from bodyimage.exceptions import UnknownNameError
    from bodyimage.posture import HandIK, HandTarget, RhythmIK

    rhythm = RhythmIK(HandIK(other))
    left = HandTarget("left", [0.3, 0.2, -0.1])
    for solve in (rhythm.solve, rhythm.ik.solve, lambda t: rhythm.solve_many([t])):
        with pytest.raises(UnknownNameError, match="side 'left'.*right"):
            solve(left)


def test_a_pretraining_cache_belongs_to_the_groups_too(tmp_path, other):
    """Two descriptions of one model that split its muscles differently pretrain apart."""
    from bodyimage.selfimage.pretrain import cache_key

    merged = other_copy(
        tmp_path,
        (r'^\[groups.girdle\]  # chest -> girdle\n', "[groups.upper]\n"),
        (r'^joints = \["girdle_lift", "girdle_swing"\]\n',
         'joints = ["girdle_lift", "girdle_swing", "shoulder_abduct", "shoulder_flex", '
         '"shoulder_twist"]\n'),
        (r'^muscles = \["levator", "subclavius", "retractor"\]\n',
         'muscles = ["levator", "subclavius", "retractor", "cuff_out", "cap_rear", "cap_top", '
         '"pectoral", "dorsal"]\n'),
        (r"^\[groups.shoulder\].*\narm = .*\njoints = .*\nmuscles = .*\n\n", ""),
    )  # fmt: skip
    upper = RobotModel.from_file(merged)
    assert list(upper.groups) == ["upper", "elbow"]
    config = PretrainConfig.for_robot(other)
    assert cache_key(upper, config) != cache_key(other, config)


def test_what_needs_kengoro_says_so(other):
    from bodyimage.experiments.learning import LearningRun
    from bodyimage.sim.deform import build_plant_spec
    from bodyimage.sim.plant import Plant
    from bodyimage.vision.estimator import MarkerLayout

    for build in (
        lambda: Plant(0, robot=other),
        lambda: build_plant_spec(0, robot=other),
        lambda: LearningRun(0, "unused", robot=other),
        lambda: MarkerLayout.nominal(other),
    ):
        with pytest.raises(ModelError, match="Kengoro only.*What needs Kengoro.*'tern'"):
            build()
