"""Online learning: teacher data save/resume, and the update step on a deformed mapping."""

import dataclasses

import numpy as np
import pytest
import torch

from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.muscles import GeometricMuscleModel
from bodyimage.selfimage import GroupSamples, Replay, TeacherData, UpdateConfig, update
from bodyimage.selfimage.pretrain import geometric_samples
from selfimage_helpers import cache_dir, pretrained, task_postures


@pytest.fixture(scope="module")
def image(robot, request):
    return pretrained(robot, cache_dir(request))


def test_teacher_data_save_and_resume(robot, tmp_path):
    rng = np.random.default_rng(0)
    data = TeacherData.for_robot(robot)
    n_m, n_q = robot.model.ntendon, robot.model.nq
    data.append(rng.random((3, n_m)), rng.random((3, n_m)), rng.random((3, n_q)), round_=0)
    data.append(rng.random(n_m), rng.random(n_m), rng.random(n_q), valid={"left_arm": True})
    path = data.save(tmp_path / "teacher.npz")
    resumed = TeacherData.load(path, robot)
    assert len(resumed) == 4
    np.testing.assert_array_equal(resumed.lengths, data.lengths)
    np.testing.assert_array_equal(resumed.valid, data.valid)
    resumed.append(rng.random(n_m), rng.random(n_m), rng.random(n_q), round_=1)
    resumed.save(path)
    again = TeacherData.load(path, robot)
    assert len(again) == 5 and again.rounds.tolist() == [0, 0, 0, 0, 1]
    # The fourth sample was accepted for left_arm only.
    assert len(again.group_samples(robot, "left_arm")[0]) == 5
    assert len(again.group_samples(robot, "right_arm")[0]) == 4


def test_teacher_data_rejects_nonfinite_and_mismatched(robot, tmp_path):
    data = TeacherData.for_robot(robot)
    q = robot.keyframe("initial")
    lengths = np.full(robot.model.ntendon, 0.2)
    lengths[0] = np.nan  # left_rhomboid: the left scapula sample cannot be used
    data.append(lengths, np.full(robot.model.ntendon, 40.0), q)
    assert not data.valid[0].any()  # one bad value: the whole sample is unusable
    with pytest.raises(InvalidInputError, match="shape"):
        data.append(np.zeros(3), np.zeros(3), q)
    other = TeacherData(("a",), robot.joint_names, tuple(robot.groups))
    other.append([0.1], [1.0], q)
    other.save(tmp_path / "other.npz")
    with pytest.raises(InvalidInputError, match="other muscles"):
        TeacherData.load(tmp_path / "other.npz", robot)


class _Deformed:
    """A synthetic 'actual robot': each wire stretches by up to 2–6 mm with tension."""

    def __init__(self, robot, seed=5):
        self.robot = robot
        self.geo = GeometricMuscleModel(robot)
        self.k = np.random.default_rng(seed).uniform(0.5, 1.5, robot.model.ntendon) * 0.004

    def stretch(self, tensions):
        return self.k * np.sqrt((tensions - 10.0) / 290.0)

    def task(self, n, seed):
        q = task_postures(self.robot, n, 0.15, seed)
        t = np.random.default_rng(seed + 1000).uniform(20.0, 250.0, (n, self.robot.model.ntendon))
        return self.geo.lengths(q) + self.stretch(t), t, q

    def far(self, n, seed):
        """Range samples of every group: (deformed, geometric) per group."""
        out = {}
        for name, g in self.robot.groups.items():
            s = geometric_samples(self.robot, g, n, "range", salt=seed)
            mi = self.robot.muscle_index(g.muscles)
            stretch = self.k[mi] * np.sqrt((s.tensions - 10.0) / 290.0)
            out[name] = (GroupSamples(s.lengths + stretch, s.tensions, s.angles), s)
        return out


def _task_rms(image, lengths, tensions, q):
    pred = image.joint_angles_qpos(lengths, tensions)
    idx = np.concatenate([image.qpos_index(g) for g in image.groups])
    return float(np.degrees(np.sqrt(np.mean((pred[:, idx] - q[:, idx]) ** 2))))


def _far_rms(image, far, which):
    errs = []
    for name, pair in far.items():
        s = pair[which]
        errs.append(np.mean((image.group_angles(name, s.lengths, s.tensions) - s.angles) ** 2))
    return float(np.degrees(np.sqrt(np.mean(errs))))


def _learn(image, robot, plant, replay, rounds=8):
    teacher = TeacherData.for_robot(robot)
    for r in range(rounds):
        lengths, tensions, q = plant.task(50, seed=r)
        teacher.append(lengths, tensions, q, round_=r)
        report = update(image, teacher, replay, UpdateConfig())
        assert set(report.new_samples) == set(robot.groups)
    return teacher


def test_update_learns_deformation_without_forgetting(image, robot):
    plant = _Deformed(robot)
    test = plant.task(600, seed=99)
    far = plant.far(1000, seed=7)
    before = _task_rms(image, *test)
    far_deformed_before = _far_rms(image, far, 0)
    assert before > 3.0  # the geometric body image is wrong on the deformed robot

    with_replay = image.copy()
    _learn(with_replay, robot, plant, Replay.from_pretraining(robot))
    without = image.copy()
    _learn(without, robot, plant, None)

    after = _task_rms(with_replay, *test)
    assert after < 0.5 * before, (before, after)
    # Far from the teacher data: the deformed robot is not predicted worse than before ...
    assert _far_rms(with_replay, far, 0) < far_deformed_before
    # ... and the geometric model there is kept better with replay than without it.
    assert _far_rms(with_replay, far, 1) < 0.8 * _far_rms(without, far, 1)


def test_update_uses_only_accepted_samples(image, robot):
    plant = _Deformed(robot)
    teacher = TeacherData.for_robot(robot)
    lengths, tensions, q = plant.task(20, seed=1)
    teacher.append(lengths, tensions, q, valid={"left_arm": True})
    learned = image.copy()
    report = update(learned, teacher, None)
    assert set(report.new_samples) == {"left_arm"}
    for name in ("left_scapula", "right_scapula", "right_arm"):
        for a, b in zip(
            learned.networks[name].parameters(), image.networks[name].parameters(), strict=True
        ):
            assert np.array_equal(a.detach().numpy(), b.detach().numpy())


def test_stacked_update_equals_one_group_at_a_time(image, robot):
    """Training the groups together is the per-group update (Adam is element-wise)."""
    plant = _Deformed(robot)
    teacher = TeacherData.for_robot(robot)
    lengths, tensions, q = plant.task(30, seed=4)
    teacher.append(lengths, tensions, q)
    config = UpdateConfig(epochs=10, max_steps=10, batch_new=30)  # every batch: all 30 samples
    together = image.copy()
    update(together, teacher, None, config)
    for name in robot.groups:
        alone = image.copy()
        only = {g: g == name for g in robot.groups}
        one = TeacherData.for_robot(robot)
        one.append(lengths, tensions, q, valid=only)
        update(alone, one, None, config)
        for a, b in zip(
            alone.networks[name].parameters(), together.networks[name].parameters(), strict=True
        ):
            np.testing.assert_allclose(a.detach().numpy(), b.detach().numpy(), atol=1e-6)


def test_adam_state_carries_over_between_updates(image, robot):
    plant = _Deformed(robot)
    teacher = TeacherData.for_robot(robot)
    memory: dict = {}
    learned = image.copy()
    for r in range(2):
        lengths, tensions, q = plant.task(20, seed=10 + r)
        teacher.append(lengths, tensions, q, round_=r)
        config = UpdateConfig(epochs=7, max_steps=7)
        update(learned, teacher, None, config, optimizer_state=memory)
    assert set(memory) == set(robot.groups)
    assert {state["step"] for state in memory.values()} == {14.0}  # one Adam over both updates


def test_a_group_left_out_of_an_update_keeps_its_adam_state(image, robot):
    """Adam's state is per group: an update that trains only some groups (the others had no
    accepted sample) neither drops nor restarts the others' moments, and their next update
    continues them, exactly as updates of that group alone would."""
    plant = _Deformed(robot)
    lengths, tensions, q = plant.task(20, seed=30)
    config = UpdateConfig(epochs=5, max_steps=5)
    left_only = {g: g.startswith("left") for g in robot.groups}
    mixed, memory = image.copy(), {}
    teacher = TeacherData.for_robot(robot)
    teacher.append(lengths, tensions, q, round_=0)
    update(mixed, teacher, None, config, optimizer_state=memory)
    before = {g: memory[g]["exp_avg"][0].clone() for g in robot.groups}
    teacher.append(lengths, tensions, q, valid=left_only, round_=1)
    update(mixed, teacher, None, config, optimizer_state=memory)
    for g in robot.groups:
        trained = g.startswith("left")
        assert memory[g]["step"] == (10.0 if trained else 5.0)
        assert torch.equal(memory[g]["exp_avg"][0], before[g]) != trained
    # All trained once more: the left groups go on to 15 steps, the right ones to 10.
    teacher.append(lengths, tensions, q, round_=2)
    update(mixed, teacher, None, config, optimizer_state=memory)
    assert {memory[g]["step"] for g in robot.groups} == {15.0, 10.0}


@pytest.mark.parametrize("huber", [True, False])
def test_the_written_out_backward_is_autograds_bit_for_bit(image, robot, huber):
    """The update's hand-written backward and its direct fused Adam step give the weights, the
    losses and Adam's state of ``loss.backward()`` with ``torch.optim.Adam(fused=True)``
    (selfimage_learning_reference.py) exactly, over updates that carry Adam's state, with
    geometric replay, teacher replay, and a group left out of one update."""
    import selfimage_learning_reference as reference
    from bodyimage.experiments.learning import ONLINE_UPDATE

    plant = _Deformed(robot)
    config = ONLINE_UPDATE if huber else dataclasses.replace(ONLINE_UPDATE, huber_delta=None)
    runs = {}
    for name, train in (("fast", None), ("autograd", reference.train_stacked)):
        learned, memory, reports = image.copy(), {}, []
        teacher = TeacherData.for_robot(robot)
        replay = Replay.from_pretraining(robot)
        for r in range(4):
            lengths, tensions, q = plant.task(3, seed=50 + r)
            valid = {g: r != 2 or g.startswith("left") for g in robot.groups}
            teacher.append(lengths, tensions, q, valid=valid, round_=r)
            reports.append(
                update(
                    learned, teacher, replay, config, optimizer_state=memory, stacked_trainer=train
                )
            )
        runs[name] = (learned, memory, reports)
    (fast, fast_memory, fast_reports), (slow, slow_memory, slow_reports) = runs.values()
    for group in robot.groups:
        for a, b in zip(
            fast.networks[group].parameters(), slow.networks[group].parameters(), strict=True
        ):
            assert torch.equal(a, b), group
        assert fast_memory[group]["step"] == slow_memory[group]["step"]
        for moment in ("exp_avg", "exp_avg_sq"):
            for a, b in zip(fast_memory[group][moment], slow_memory[group][moment], strict=True):
                assert torch.equal(a, b), (group, moment)
    for a, b in zip(fast_reports, slow_reports, strict=True):
        assert a.rms_before_deg == b.rms_before_deg and a.rms_after_deg == b.rms_after_deg
    assert (
        fast.networks["left_arm"].hidden.weight.ne(image.networks["left_arm"].hidden.weight).any()
    )


def test_the_autograd_path_is_the_stacked_update(image, robot, monkeypatch):
    """Network types without the stacked fast path train through autograd: on the paper's
    network the two give the same weights (to float32 rounding) and losses."""
    from bodyimage.selfimage import learning

    plant = _Deformed(robot)
    teacher = TeacherData.for_robot(robot)
    lengths, tensions, q = plant.task(40, seed=12)
    teacher.append(lengths, tensions, q)
    config = UpdateConfig(epochs=3, max_steps=6, batch_new=16)
    fast, slow = image.copy(), image.copy()
    fast_report = update(fast, teacher, Replay.from_pretraining(robot, seed=3), config)
    monkeypatch.setattr(learning, "OneHiddenLayer", type(None))  # nothing is stackable
    slow_report = update(slow, teacher, Replay.from_pretraining(robot, seed=3), config)
    assert slow_report.steps == fast_report.steps
    for name in robot.groups:
        assert slow_report.rms_after_deg[name] == pytest.approx(
            fast_report.rms_after_deg[name], rel=1e-4
        )
        for a, b in zip(
            slow.networks[name].parameters(), fast.networks[name].parameters(), strict=True
        ):
            np.testing.assert_allclose(a.detach().numpy(), b.detach().numpy(), atol=1e-6)


def test_a_deeper_network_learns_online_and_keeps_its_adam_state(robot):
    from bodyimage.selfimage import BodyImage

    plant = _Deformed(robot)
    deeper = BodyImage.untrained(robot, hidden=16, seed=2, network="two-hidden-layers")
    teacher, memory = TeacherData.for_robot(robot), {}
    lengths, tensions, q = plant.task(60, seed=20)
    teacher.append(lengths, tensions, q)
    config = UpdateConfig(epochs=20, max_steps=20, lr=3e-3)
    first = update(deeper, teacher, None, config, optimizer_state=memory)
    second = update(deeper, teacher, None, config, new=np.ones(len(teacher), bool),
                    optimizer_state=memory)  # fmt: skip
    for name in robot.groups:
        assert first.rms_after_deg[name] < first.rms_before_deg[name]
        assert second.rms_after_deg[name] < first.rms_after_deg[name]
        assert memory[name]["step"] == 40.0
        assert len(memory[name]["exp_avg"]) == 6  # three layers' weights and biases


def test_a_fresh_copy_of_a_replay_excludes_nothing_and_draws_on_its_own(robot):
    replay = Replay.from_pretraining(robot, seed=1)
    group = next(iter(robot.groups))
    replay.exclude_near(group, replay.geometric[group].angles[:50], np.arange(50))
    assert replay.state()[f"allowed.{group}"].mean() < 1.0
    copy = replay.fresh_copy(seed=4)
    assert copy.geometric[group] is replay.geometric[group]  # the samples are shared
    assert copy.state()[f"allowed.{group}"].all() and not len(copy.state()[f"seen.{group}"])
    np.testing.assert_array_equal(copy.draw(group, 8), replay.fresh_copy(4).draw(group, 8))
    assert replay.state()[f"allowed.{group}"].mean() < 1.0  # the original keeps its exclusions
