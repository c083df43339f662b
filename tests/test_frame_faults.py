"""Faulty camera frames (sim.camera_faults), the frame consensus that keeps them out of the
teacher data (vision.consensus) and the bookkeeping of a fault-injection run."""

from dataclasses import replace

import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError
from bodyimage.experiments.frame_faults import FrameLedger
from bodyimage.robot.model import RobotModel
from bodyimage.sim.camera_faults import FAULT_KINDS, FrameCorruptor, check_share
from bodyimage.sim.plant import Plant
from bodyimage.vision.consensus import ConsensusConfig, FrameConsensus
from bodyimage.vision.estimator import JointAngleEstimator, MarkerLayout, Observation

W, H = 960, 720


@pytest.fixture(scope="module")
def scene():
    robot = RobotModel()
    plant = Plant(1, wheel="removed")
    plant.initial_posture()
    estimator = JointAngleEstimator(robot, MarkerLayout.nominal(robot), W, H)
    image = plant.camera_image(W, H)
    yield estimator, image
    plant.close()


def fault_of(kind: str, image: np.ndarray, seed: int = 0):
    corruptor = FrameCorruptor(1.0, np.random.default_rng(seed))
    return getattr(corruptor, f"_{kind}")(image, corruptor.rng)


def test_share_zero_never_corrupts_share_one_always_and_the_stream_is_seeded(scene):
    _, image = scene
    clean = FrameCorruptor(0.0, np.random.default_rng(3))
    assert all(clean(image)[1] is None for _ in range(20))
    a, b = (FrameCorruptor(1.0, np.random.default_rng(3)) for _ in range(2))
    for _ in range(6):
        (img_a, fault_a), (img_b, fault_b) = a(image), b(image)
        assert fault_a is not None and fault_a == fault_b
        assert np.array_equal(img_a, img_b)
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(InvalidInputError, match="share of corrupted frames"):
            check_share(bad)


@pytest.mark.parametrize("kind", FAULT_KINDS)
def test_each_fault_changes_the_frame_within_its_range(scene, kind):
    _, image = scene
    out, fault = fault_of(kind, image)
    assert fault.kind == kind and out.shape == image.shape and out.dtype == np.uint8
    changed = np.any(out != image, axis=2)
    assert changed.any()
    if kind in ("occlusion", "swapped_id"):
        assert fault.marker_id in (0, 1, 2)
        assert changed.mean() < 0.01  # only a marker is touched
    if kind == "shift":
        assert 10.0 <= fault.magnitude <= 40.0
    if kind == "zoom":
        assert 0.03 <= abs(fault.magnitude) <= 0.08


def test_a_swapped_marker_reads_as_another_id(scene):
    estimator, image = scene
    out, fault = fault_of("swapped_id", image, seed=4)
    det = estimator.detector.detect(out)
    assert fault.marker_id not in det.observations


def test_two_clean_frames_agree_and_give_the_single_frame_estimate(scene):
    estimator, image = scene
    est, frames = FrameConsensus(estimator).estimate(lambda k: image)
    single = estimator.estimate(image)
    assert est.frames_taken == 2 and est.frames == {"left": (0, 1), "right": (0, 1)}
    for side in ("left", "right"):
        assert est.hands[side].joints == single.hands[side].joints


def test_a_shifted_frame_is_outvoted_by_the_next_clean_one(scene):
    estimator, image = scene
    shifted, _ = fault_of("shift", image)
    moved = estimator.observe(shifted).hands["left"].pose[:3, 3]
    clean = estimator.observe(image).hands["left"].pose[:3, 3]
    assert np.linalg.norm(moved - clean) > 0.0015  # the case the consensus is for
    frames = [shifted, image, image]
    est, _ = FrameConsensus(estimator).estimate(lambda k: frames[k])
    assert est.frames_taken == 3 and est.frames["left"] == (1, 2)
    assert est.hands["left"].joints == estimator.estimate(image).hands["left"].joints


class Scripted:
    """The scene's estimator, its k-th frame giving scripted hand poses (grab(k) returns k)."""

    def __init__(self, estimator: JointAngleEstimator, image: np.ndarray, poses: list[dict]):
        self.robot, self.inner, self.poses = estimator.robot, estimator, poses
        self.base = estimator.observe(image)

    def observe(self, k: int, sides, relative_to: str = "object") -> Observation:
        return Observation({s: replace(self.base.hands[s], pose=self.poses[k][s]) for s in sides})

    def solve(self, hand):
        return self.inner.solve(hand)


def test_frames_taken_for_the_other_arm_confirm_an_arm_that_already_agreed(scene):
    """The left hand agrees at once; the right one only in frames 2 and 3. The left hand's frames
    2 and 3 agree with its estimate: they confirm it (not rejected); the right hand's first two
    frames disagree and are rejected."""
    estimator, image = scene
    base = estimator.observe(image)
    left, right = base.hands["left"].pose, base.hands["right"].pose

    def moved(pose: np.ndarray, dx: float) -> np.ndarray:
        out = pose.copy()
        out[0, 3] += dx
        return out

    poses = [
        {"left": left, "right": moved(right, 0.005)},
        {"left": left, "right": moved(right, -0.005)},
        {"left": left, "right": right},
        {"left": left, "right": right},
    ]
    est, seen = FrameConsensus(Scripted(estimator, image, poses)).estimate(lambda k: k)
    assert est.frames_taken == 4
    assert est.frames == {"left": (0, 1, 2, 3), "right": (2, 3)}
    ledger = FrameLedger()
    ledger.record([(None, None)] * 4, seen, est.frames, {"left": None, "right": None})
    s = ledger.summary()
    assert s["clean"] == 8 and s["clean_rejected"] == 2
    assert s["clean_rejected_by"]["no_agreement"] == 2


def test_frames_that_never_agree_give_no_estimate_and_say_why(scene):
    estimator, image = scene
    frames = [fault_of("shift", image, seed=k)[0] for k in range(4)]
    est, seen = FrameConsensus(estimator, ConsensusConfig(max_frames=4)).estimate(
        lambda k: frames[k]
    )
    assert est.frames_taken == 4 and len(seen) == 4
    assert est.hands["left"].joints is None
    assert "did not repeat in 4 frames" in est.hands["left"].reason
    with pytest.raises(InvalidInputError, match="min_frames <= max_frames"):
        ConsensusConfig(min_frames=3, max_frames=2)


def test_ledger_counts_harmful_frames_and_wrongly_rejected_clean_ones(scene):
    estimator, image = scene
    shifted, fault = fault_of("shift", image)
    clean_obs, shifted_obs = estimator.observe(image), estimator.observe(shifted)
    ledger = FrameLedger()
    # Frames: shifted (rejected by the consensus), clean, clean; the left sample accepted, the
    # right one rejected afterwards (e.g. by the screening).
    ledger.record(
        faults=[(fault, clean_obs), (None, None), (None, None)],
        frames=[shifted_obs, clean_obs, clean_obs],
        used={"left": (1, 2), "right": (1, 2)},
        outcome={"left": None, "right": "screening"},
    )
    s = ledger.summary()
    assert s["corrupted"] == 2 and s["corrupted_rejected"] == 2
    assert s["clean"] == 4 and s["clean_rejected"] == 2  # the right arm's two
    assert s["clean_rejected_by"] == {"no_agreement": 0, "estimate": 0, "screening": 2}
    assert s["by_kind"]["shift"]["corrupted"] == 2
    assert s["harmful"] >= 1 and s["share_harmful_rejected"] == 1.0
    assert FrameLedger(dict(s)).counts["clean"] == 4  # restored from a checkpoint
