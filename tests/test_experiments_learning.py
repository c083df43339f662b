"""The online-learning loop: files, metrics, resume after a stop, and its targets."""

import json
from dataclasses import replace

import numpy as np
import pytest

from bodyimage.exceptions import BodyImageError, InvalidInputError
from bodyimage.experiments.learning import LearningConfig, LearningRun, task_targets
from bodyimage.formats import validate
from bodyimage.robot.model import RobotModel
from bodyimage.robot.wheel import WheelGeometry
from bodyimage.trace import read_trace, vector
from selfimage_helpers import cache_dir

TINY = LearningConfig(
    postures=4,
    postures_per_round=2,
    update_every=2,
    eval_postures=2,
    settle_s=0.5,
    width=640,
    height=480,
)


class Stop(Exception):
    pass


def test_targets_lie_around_the_rim():
    wheel = WheelGeometry()
    cfg = LearningConfig()
    centre, rot = wheel.pose()
    for pair in task_targets(np.random.default_rng(0), 20, cfg):
        for side, target in pair.items():
            local = rot.T @ (target.position - centre)
            assert abs(np.hypot(local[0], local[1]) - wheel.radius) < 0.05
            assert (local[1] > 0) == (side == "left")


def test_bad_config():
    with pytest.raises(InvalidInputError, match="relative_to"):
        LearningConfig(relative_to="world")
    with pytest.raises(InvalidInputError, match="≥ 1"):
        LearningConfig(postures=0)


def test_learning_run_writes_its_outputs_and_resumes_after_a_stop(tmp_path, request):
    cache = cache_dir(request)
    out = tmp_path / "learn"
    seen = []

    def stop_after_three(done, total, message):
        seen.append(done)
        if done == 3:
            raise Stop

    with pytest.raises(Stop):
        LearningRun(0, out, TINY, cache_dir=cache, progress=stop_after_three).run()
    state = json.loads((out / "checkpoint" / "learning_state.json").read_text())
    assert state["counters"]["postures_seen"] == 2  # the first round was checkpointed
    result = LearningRun(0, out, TINY, cache_dir=cache).run(resume=True)
    assert [r["postures_seen"] for r in result.rounds] == [2, 4]
    for name in (
        "body_image.pt",
        "body_image.json",
        "teacher_data.npz",
        "metrics.json",
        "learning_curve.png",
    ):
        assert (out / name).is_file(), name
    saved = json.loads((out / "metrics.json").read_text())
    assert saved == result.to_json()
    validate(saved, "learn_metrics")
    # The trace survived the stop: one row per posture, in order, with the documented columns.
    trace = read_trace(out / saved["trace"])
    assert trace["posture"].tolist() == [0, 1, 2, 3]
    assert np.all(np.diff(trace["time_s"]) > 0)
    names, tensions = vector(trace, "tension_N")
    assert len(names) == 34 and np.all(np.isfinite(tensions))
    for quantity in ("length_commanded_m", "length_measured_m", "servo_commanded_rad"):
        assert np.all(np.isfinite(vector(trace, quantity)[1])), quantity
    _, target = vector(trace, "joint_target_rad")
    _, true = vector(trace, "joint_true_rad")
    _, estimated = vector(trace, "joint_estimated_rad")
    assert np.degrees(np.abs(true - target)).max() < 30
    seen = np.isfinite(estimated)
    assert np.degrees(np.abs(estimated - true)[seen]).max() < 30
    # The teacher's hand error is there for every used estimate, and only for those, in mm.
    for side in ("left", "right"):
        teacher_mm = trace[f"teacher_hand_error_true_mm.{side}"]
        used = np.isfinite(estimated[:, RobotModel().qpos_index(RobotModel().arm_joints(side))[0]])
        assert np.array_equal(np.isfinite(teacher_mm), used), side
        assert np.all((teacher_mm[used] > 0.0) & (teacher_mm[used] < 20.0)), teacher_mm
    values = [trace[f"teacher_hand_error_true_mm.{s}"] for s in ("left", "right")]
    values = np.concatenate(values)
    values = values[np.isfinite(values)]
    assert saved["teacher_hand_error_mm"]["samples"] == len(values) > 0
    assert saved["teacher_hand_error_mm"]["median"] == pytest.approx(np.median(values), rel=1e-6)
    assert set(saved) >= {"seed", "postures", "rounds", "geometric", "final"}
    for key in ("hand_error_mm_median", "joint_error_deg_rms"):
        assert np.isfinite(saved["geometric"][key]) and np.isfinite(saved["final"][key])
    from bodyimage.selfimage.learning import TeacherData

    teacher = TeacherData.load(out / "teacher_data.npz", RobotModel())
    assert len(teacher) == 4
    # The servo calibration saw every accepted estimate, and its offsets were saved.
    state = json.loads((out / "checkpoint" / "learning_state.json").read_text())
    accepted = teacher.valid.reshape(4, 2, 2)[:, :, 0].sum(axis=0)  # (left, right) samples
    assert [state["servo"]["counts"][s] for s in ("left", "right")] == accepted.tolist()
    offsets = json.loads((out / "body_image.json").read_text())["servo_offsets"]
    assert any(v != 0.0 for v in offsets.values()) == bool(accepted.any())
    with pytest.raises(BodyImageError, match="seed = 0 there, 1 here"):
        LearningRun(1, out, TINY, cache_dir=cache).run(resume=True)
    with pytest.raises(BodyImageError, match="config.settle_s = 0.5 there, 0.4 here"):
        LearningRun(0, out, replace(TINY, settle_s=0.4), cache_dir=cache).run(resume=True)


def test_without_usable_estimates_it_warns_then_stops_and_trains_nothing(
    tmp_path, request, monkeypatch
):
    from bodyimage.vision.estimator import JointAngleEstimator

    real = JointAngleEstimator.observe

    def blind(self, image, *args, **kwargs):  # a camera that sees nothing
        return real(self, np.zeros_like(image), *args, **kwargs)

    monkeypatch.setattr(JointAngleEstimator, "observe", blind)
    out = tmp_path / "blind"
    said = []
    config = replace(TINY, postures=6, warn_unusable=2, max_unusable=4)
    run = LearningRun(0, out, config, cache_dir=cache_dir(request), warn=said.append)
    with pytest.raises(BodyImageError, match="4 postures in a row without a usable estimate"):
        run.run()
    assert len(said) == 1 and "2 postures in a row" in said[0]
    state = json.loads((out / "checkpoint" / "learning_state.json").read_text())
    assert state["counters"]["postures_seen"] == 2
    assert state["counters"]["updates"] == 0  # the learning-rate schedule did not advance
    assert state["screen"]["rejected"]["vision"] == 4  # both arms, two postures
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["teacher_screening"]["accepted"] == 0
    assert metrics["warnings"][0]["message"] == said[0]


def test_corrupted_frames_are_counted_and_the_harmful_ones_kept_out(tmp_path, request):
    config = replace(TINY, corrupt_frames=0.6)
    frames = LearningRun(2, tmp_path / "faulty", config, cache_dir=cache_dir(request)).run().frames
    assert frames["corrupted"] > 0 and frames["clean"] > 0
    assert sum(k["corrupted"] for k in frames["by_kind"].values()) == frames["corrupted"]
    assert frames["harmful_rejected"] == frames["harmful"]  # none of them became teacher data
    assert frames["largest_harm_used_mm"] <= 3.0
    assert 0.0 <= frames["share_clean_rejected"] <= 1.0


def test_a_length_only_run_learns_a_body_image_that_ignores_tension(tmp_path, request):
    from bodyimage.selfimage.body_image import BodyImage

    out = tmp_path / "length_only"
    config = replace(TINY, tension_input=False)
    seen = []  # after_update: the weights after every update, as they evolve
    result = LearningRun(
        1, out, config, cache_dir=cache_dir(request),
        after_update=lambda image, report: seen.append((image.state_dict(), report)),
    ).run()  # fmt: skip
    assert result.final.hand_error_mm_median > 0
    image = BodyImage.load(out, RobotModel())
    assert image.info["inputs"] == "length"
    assert not any(net.uses_tension for net in image.networks.values())
    assert len(seen) == config.postures // config.update_every
    last = seen[-1][0]
    assert all(np.array_equal(v.numpy(), last[k].numpy()) for k, v in image.state_dict().items())
    assert any(report.new_samples for _, report in seen)


def test_observers_see_each_posture_and_can_change_what_vision_estimated(tmp_path, request):
    """The public hooks of a learning run: before each look, after it (an estimate the observer
    removes is not learned from), each arm's screening, each update."""
    from dataclasses import replace as changed

    from bodyimage.experiments.learning import LearningObserver

    class Blindfold(LearningObserver):
        def __init__(self):
            self.looks, self.events, self.updates = [], [], 0

        def before_look(self, plant, posture):
            self.looks.append((posture, plant.time))

        def after_look(self, estimate, posture):
            left = estimate.hands["left"]
            estimate.hands["left"] = changed(left, joints=None)  # the left arm goes unseen
            return estimate

        def screened(self, event):
            self.events.append((event.posture, event.side, event.estimated, event.accepted))

        def after_update(self, image, report):
            self.updates += 1

    watch = Blindfold()
    out = tmp_path / "watched"
    result = LearningRun(
        1, out, TINY, cache_dir=cache_dir(request), observers=[watch]
    ).run()  # fmt: skip
    assert [p for p, _ in watch.looks] == list(range(TINY.postures))
    assert all(a < b for (_, a), (_, b) in zip(watch.looks, watch.looks[1:], strict=False))
    left = [e for e in watch.events if e[1] == "left"]
    assert len(left) == TINY.postures and not any(estimated for _, _, estimated, _ in left)
    assert any(accepted for _, side, _, accepted in watch.events if side == "right")
    assert watch.updates == TINY.postures // TINY.update_every
    from bodyimage.selfimage.learning import TeacherData

    teacher = TeacherData.load(out / "teacher_data.npz", RobotModel())
    groups = list(teacher.groups)
    assert not teacher.valid[:, groups.index("left_arm")].any()
    assert result.final.hand_error_mm_median > 0


def test_the_coupled_rhythm_condition_commands_postures_on_the_rhythm(tmp_path):
    """estimator_ik="coupled-rhythm" (`learn --procedure coupled`, the sweep's coupled-rhythm):
    posture generation and the teacher share one coupled rhythm IK, so every commanded θ* has
    the scapula exactly at A × its final shoulder angle; the paper's run does not."""
    coupled = LearningRun(0, tmp_path / "c", replace(TINY, estimator_ik="coupled-rhythm"))
    paper = LearningRun(0, tmp_path / "p", TINY)
    assert coupled.posture.rhythm.procedure == "coupled"
    assert paper.posture.rhythm.procedure == "paper"
    robot = coupled.robot
    pairs = [(a, b) for side in robot.arms for a, b in robot.rhythm_pairs(side)]
    scap, shoulder = (robot.qpos_index([p[k] for p in pairs]) for k in (0, 1))
    gaps = {"coupled": [], "paper": []}
    for pair in task_targets(np.random.default_rng(3), 5, TINY):
        for name, run in (("coupled", coupled), ("paper", paper)):
            theta = run.posture.solve(pair)
            assert theta is not None
            gaps[name].append(np.abs(theta[scap] - robot.rhythm_ratio * theta[shoulder]).max())
    assert max(gaps["coupled"]) < 1e-12
    assert max(gaps["paper"]) > 1e-4  # A × step 2's shoulder, not the final one
