"""Pretraining that fits any group (issue 28, part 4): each group's network sized to the group
or by the robot description, the fit on held-out geometric samples reported in
``body_image.json`` and ``model info``, and a warning where a fit is worse than the bound."""

from __future__ import annotations

import json
import re

import pytest
import torch
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.exceptions import InvalidInputError
from bodyimage.formats import validate
from bodyimage.robot.model import RobotModel
from bodyimage.selfimage import BodyImage, PretrainConfig, pretrain
from bodyimage.selfimage.pretrain import FIT_WARNING_DEG, cache_key
from robot_files import OTHER_TOML, other_copy
from selfimage_helpers import cache_dir, pretrained

#: A pretraining of seconds (what these tests need, not the default's accuracy).
SMALL = {"range_samples": 1500, "task_samples": 500, "adam_epochs": 3, "lbfgs_iterations": 60}
#: The second robot's groups joined into one group of six joints and ten muscles.
ONE_GROUP = """[groups.arm]
arm = "right"
joints = ["girdle_lift", "girdle_swing", "shoulder_abduct", "shoulder_flex", "shoulder_twist",
          "elbow_bend"]
muscles = ["levator", "subclavius", "retractor", "cuff_out", "cap_rear", "cap_top", "pectoral",
           "dorsal", "flexor", "extensor"]

[body_image]"""


def one_group(folder, hidden: str = "") -> RobotModel:
    text = OTHER_TOML.read_text()
    old = text[text.index("[groups.girdle]") : text.index("[body_image]") + len("[body_image]")]
    return RobotModel.from_file(
        other_copy(folder, (re.escape(old), (ONE_GROUP + hidden).replace("\\", r"\\")))
    )


def test_kengoros_networks_and_settings_stay_as_they_were():
    """Kengoro's groups (3 and 4 joints) keep the type's default size, its settings carry no
    group sizes, so its pretraining, its cache key and its learning runs' identity are as
    before."""
    robot = RobotModel()
    assert PretrainConfig.for_robot(robot) == PretrainConfig()
    two = PretrainConfig.for_robot(robot, network="two-hidden-layers")
    assert two.hidden == 32 and two.group_hidden == ()
    assert not {"group_hidden", "group_samples"} & set(PretrainConfig.for_robot(robot).as_dict())
    assert {PretrainConfig().samples_of(g) for g in robot.groups} == {(12000, 6000)}
    assert {PretrainConfig().hidden_of(g) for g in robot.groups} == {64}


@pytest.mark.filterwarnings("ignore:pretraining fit")  # SMALL fits coarsely
def test_a_six_joint_group_gets_a_network_sized_to_it(tmp_path):
    robot = one_group(tmp_path)
    assert list(robot.groups) == ["arm"]
    config = PretrainConfig.for_robot(robot)
    assert config.hidden_of("arm") == 96 and config.group_hidden == (("arm", 96),)
    assert PretrainConfig.for_robot(robot, network="two-hidden-layers").hidden_of("arm") == 48
    # Its domain has six dimensions: 6/4 of the samples of a group of up to four joints.
    assert config.samples_of("arm") == (18000, 9000)
    assert config.group_samples == (("arm", 18000, 9000),)
    small = PretrainConfig.for_robot(robot, **SMALL)  # counts given: every group takes them
    assert small.samples_of("arm") == (1500, 500) and small.group_samples == ()
    image, _ = pretrain(robot, small)
    assert image.networks["arm"].hidden_size == 96
    other = PretrainConfig.for_robot(RobotModel.from_file(OTHER_TOML))
    assert other.group_hidden == () and other.group_samples == ()  # groups of 2, 3 and 1 joints


@pytest.mark.filterwarnings("ignore:pretraining fit")
def test_the_description_sizes_a_group_and_the_fit_is_recorded(tmp_path):
    """``[body_image] hidden = {elbow = 8}`` builds that group's network with 8 hidden units;
    body_image.json records each group's size and its held-out fit, which reads back."""
    path = other_copy(tmp_path, (r"^\[body_image\]$", "[body_image]\nhidden = { elbow = 8 }"))
    robot = RobotModel.from_file(path)
    config = PretrainConfig.for_robot(robot, hidden=32, **SMALL)
    assert config.hidden_of("elbow") == 8 and config.hidden_of("girdle") == 32
    torch.set_num_threads(2)
    image, report = pretrain(robot, config, tmp_path / "cache")
    assert image.networks["elbow"].hidden_size == 8
    assert set(report.heldout_rms_deg) == {"girdle", "shoulder", "elbow"}
    assert all(0.0 < v < 90.0 for v in report.heldout_rms_deg.values())
    saved = tmp_path / "cache" / f"pretrain-{cache_key(robot, config)}"
    meta = json.loads((saved / "body_image.json").read_text())
    assert meta["info"]["pretrain_report"]["heldout_rms_deg"] == report.heldout_rms_deg
    assert BodyImage.load(saved, robot).networks["elbow"].hidden_size == 8


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ("hidden = { nope = 8 }", "body_image.hidden.nope: names no muscle group"),
        ("hidden = { elbow = 0 }", "body_image.hidden.elbow: must be a whole number"),
        ('hidden = { elbow = "8" }', "body_image.hidden.elbow: must be a whole number"),
        ("hidden = { elbow = 1.5 }", "body_image.hidden.elbow: must be a whole number"),
        ("hidden = { elbow = true }", "body_image.hidden.elbow: must be a whole number"),
        ("hidden = { elbow = 5000 }", "from 1 to 4,096; got an integer 5000"),
        ("hidden = 64", "body_image.hidden: must be a table"),
    ],
)
def test_a_bad_network_size_is_refused_in_one_line_naming_the_entry(tmp_path, entry, message):
    path = other_copy(tmp_path, (r"^\[body_image\]$", f"[body_image]\n{entry}"))
    with pytest.raises(InvalidInputError) as caught:
        RobotModel.from_file(path)
    text = str(caught.value)
    assert message in text and str(path) in text and "\n" not in text


def test_a_fit_worse_than_the_bound_is_warned_about_fresh_and_cached(tmp_path):
    robot = RobotModel.from_file(OTHER_TOML)
    tiny = PretrainConfig.for_robot(
        robot, hidden=1, range_samples=300, task_samples=100, adam_epochs=1, lbfgs_iterations=0
    )
    for _ in ("fresh", "cached"):
        with pytest.warns(UserWarning, match="on held-out geometric samples, worse than 0.5°"):
            _, report = pretrain(robot, tiny, tmp_path)
        assert all(v > FIT_WARNING_DEG for v in report.heldout_rms_deg.values())
    assert report.cached


def test_model_info_shows_each_groups_size_and_fit(tmp_path, request):
    """Before any pretraining: each group's size, no fit; with Kengoro's pretraining in the
    cache: its held-out fits, as body_image.json has them, in --json and in the tables."""
    empty = tmp_path / "empty"
    empty.mkdir()
    res = CliRunner().invoke(app, ["model", "info", "--json", "--cache", str(empty)])
    assert res.exit_code == 0, res.output
    info = json.loads(res.output)
    validate(info, "model_info")
    assert info["pretraining"]["pretrained"] is False
    assert {(g["hidden"], g["fit_rms_deg"]) for g in info["groups"]} == {(64, None)}
    robot, cache = RobotModel(), cache_dir(request)
    image = pretrained(robot, cache)
    res = CliRunner().invoke(app, ["model", "info", "--json", "--cache", str(cache)])
    info = json.loads(res.output)
    validate(info, "model_info")
    assert info["pretraining"] == {
        "network": "one-hidden-layer",
        "pretrained": True,
        "fit_samples": "held-out",
        "fit_warning_deg": FIT_WARNING_DEG,
    }
    heldout = image.info["pretrain_report"]["heldout_rms_deg"]
    assert {g["name"]: g["fit_rms_deg"] for g in info["groups"]} == heldout
    assert max(heldout.values()) < FIT_WARNING_DEG  # Kengoro fits well
    res = CliRunner().invoke(app, ["model", "info", "--cache", str(cache)])
    said = " ".join(res.output.split())
    assert "hidden units" in said and "held-out geometric samples" in said
    assert f"{heldout['left_arm']:.2f}" in said


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"range_samples": 0, "task_samples": 0}, "samples: range and task samples"),
        ({"task_samples": -5}, "got 12000 and -5"),
        ({"group_samples": (("arm", 100, -1),)}, "group_samples of 'arm'"),
    ],
)
def test_sample_counts_that_draw_nothing_are_refused(settings, message):
    with pytest.raises(InvalidInputError, match=message):
        PretrainConfig(**settings)


def test_the_length_spread_floor_leaves_kengoro_and_tern_as_they_were():
    """Whitening gives no direction of a group's lengths less than LENGTH_SPREAD_FLOOR of
    spread; every group of Kengoro and Tern spreads more than that in each direction, so their
    normalisations, networks and results are what they were without it."""
    import numpy as np

    from bodyimage.selfimage.network import LENGTH_SPREAD_FLOOR, Normalisation
    from bodyimage.selfimage.pretrain import training_samples

    for robot in (RobotModel(), RobotModel.from_file(OTHER_TOML)):
        config = PretrainConfig.for_robot(robot)
        for name, samples in training_samples(robot, config).items():
            spread = np.sqrt(np.linalg.eigvalsh(np.cov(samples.lengths.T)).min())
            assert spread > 1.2 * LENGTH_SPREAD_FLOOR, (robot.name, name, spread)
            limits = np.zeros((len(robot.groups[name].joints), 2))
            with_floor = Normalisation.fit(samples, limits)
            without = Normalisation.fit(samples, limits, spread_floor=0.0)
            np.testing.assert_array_equal(with_floor.input_transform, without.input_transform)


def test_a_direction_the_samples_hardly_spread_in_is_whitened_to_the_floor():
    """Lengths that spread 0.1 mm in one direction: whitening scales it by 1 / floor, not by
    1 / 0.1 mm (a millimetre off the geometric model there is two units of input, not ten)."""
    import numpy as np

    from bodyimage.selfimage.network import LENGTH_SPREAD_FLOOR, Normalisation
    from bodyimage.selfimage.samples import GroupSamples

    rng = np.random.default_rng(0)
    lengths = np.column_stack([rng.normal(0.3, 0.02, 4000), rng.normal(0.2, 1e-4, 4000)])
    samples = GroupSamples(lengths, rng.uniform(10, 300, lengths.shape), np.zeros((4000, 1)))
    norm = Normalisation.fit(samples, np.array([[-1.0, 1.0]]))
    gains = np.linalg.svd(norm.input_transform[:2, :2], compute_uv=False)
    assert gains.max() == pytest.approx(1.0 / LENGTH_SPREAD_FLOOR, rel=1e-6)
    assert gains.min() == pytest.approx(1.0 / 0.02, rel=0.05)
