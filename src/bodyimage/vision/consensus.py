"""Estimates that a single faulty frame cannot make: a hand pose counts only once it repeats.

A head-camera frame can be wrong in ways that pass every check of one image (a shifted or zoomed
frame gives markers that are sharp, unambiguous and reproject well, and a hand pose 3–15 mm off;
``sim.camera_faults`` makes such frames). The robot is at rest when it estimates, so the hand's
pose relative to the object does not change from one frame to the next; a frame that is off
disagrees with the others. :class:`FrameConsensus` takes frames from the camera one at a time
(at least ``min_frames``, at most ``max_frames``) and, per arm, uses the hand pose of the first
two frames that agree to ``position_tolerance`` and ``rotation_tolerance`` (a later frame,
taken while the other arm's frames did not yet agree, confirms it if it agrees with that pose);
an arm with no agreeing pair has no estimate ("did not repeat").

Tolerances: the pose of a resting hand repeats to 0.1–0.6 mm and ~0.2° between clean frames, and
sensor noise or motion blur move it by ≤ 1.2 mm (measured on seeds 0 and 1 with
``sim.camera_faults``); the shifts and zooms that matter move it by 3 mm and more. 1.5 mm and
1.5° lie between: two clean frames always agree, a harmful frame never agrees with a clean one.
Two independent faulty frames agreeing by chance would need the same fault with the same
magnitude. Frames come ``FRAME_INTERVAL`` apart (a 30 fps camera).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.transforms import rotation_angle
from bodyimage.vision.estimator import Estimate, HandEstimate, JointAngleEstimator, Observation

#: Time between two frames of the head camera, s (30 fps).
FRAME_INTERVAL = 1.0 / 30.0


@dataclass(frozen=True)
class ConsensusConfig:
    """How many frames an estimate takes and how well they must agree.

    Attributes:
        min_frames: frames always taken (1: a single frame, no check).
        max_frames: frames at most, while an arm seen in some frame has no agreeing pair.
        position_tolerance: largest distance between two agreeing hand poses, m.
        rotation_tolerance: largest rotation between two agreeing hand poses, rad.
    """

    min_frames: int = 2
    max_frames: int = 4
    position_tolerance: float = 0.0015
    rotation_tolerance: float = float(np.radians(1.5))

    def __post_init__(self) -> None:
        if not 1 <= self.min_frames <= self.max_frames:
            raise InvalidInputError(
                "Frames per estimate: need 1 <= min_frames <= max_frames; got "
                f"{self.min_frames} and {self.max_frames}."
            )
        if not (self.position_tolerance > 0 and self.rotation_tolerance > 0):
            raise InvalidInputError("Consensus tolerances must be positive.")


class FrameConsensus:
    """Joint-angle estimates from a run of frames whose hand poses agree.

    Args:
        estimator: turns one frame into hand poses and a hand pose into joint angles.
        config: frames and tolerances.
    """

    def __init__(self, estimator: JointAngleEstimator, config: ConsensusConfig | None = None):
        self.estimator = estimator
        self.config = config or ConsensusConfig()

    def estimate(
        self,
        grab: Callable[[int], np.ndarray],
        sides: tuple[str, ...] | None = None,
        relative_to: str = "object",
        anchor: np.ndarray | None = None,
    ) -> tuple[Estimate, list[Observation]]:
        """Take frames with ``grab(k)`` (k = 0, 1, ...) until every arm seen has two agreeing
        poses or ``max_frames`` were taken; return the estimate and every frame's poses
        (``sides``: default every arm of the robot; ``anchor``: the full qpos the ``anchored``
        estimation IK is pulled toward, see :meth:`JointAngleEstimator.solve`)."""
        cfg = self.config
        sides = self.estimator.robot.arms if sides is None else tuple(sides)
        seen: list[Observation] = []
        pairs: dict[str, tuple[int, int] | None] = {}
        while len(seen) < cfg.max_frames:
            seen.append(self.estimator.observe(grab(len(seen)), sides, relative_to))
            pairs = {side: self._agreeing(seen, side) for side in sides}
            if len(seen) < cfg.min_frames:
                continue
            pending = [s for s in sides if pairs[s] is None and _seen_in(seen, s)]
            if not pending or cfg.min_frames == 1:
                break
        out = Estimate(detections=seen[0].detections, frames_taken=len(seen))
        for side in sides:
            pair = pairs[side] if cfg.min_frames > 1 else (0,)
            if pair is None:
                out.hands[side] = self._unrepeated(seen, side)
                continue
            hand = seen[pair[0]].hands[side]
            # An estimator's solve(seen) without an anchor stays enough for the paper's IKs.
            out.hands[side] = (
                self.estimator.solve(hand) if anchor is None else self.estimator.solve(hand, anchor)
            )
            used = seen[pair[0]].hands[side].pose
            if used is not None:  # the pair, and any later frame that confirms it
                out.frames[side] = tuple(
                    k
                    for k, o in enumerate(seen)
                    if k in pair
                    or (o.hands[side].pose is not None and self.agree(used, o.hands[side].pose))
                )
        return out, seen

    def agree(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether two hand poses (4×4) agree to the tolerances."""
        cfg = self.config
        return bool(
            np.linalg.norm(a[:3, 3] - b[:3, 3]) <= cfg.position_tolerance
            and rotation_angle(a[:3, :3], b[:3, :3]) <= cfg.rotation_tolerance
        )

    def _agreeing(self, seen: list[Observation], side: str) -> tuple[int, int] | None:
        """The first pair of frames (i < j) whose poses of ``side`` agree, or None."""
        poses = [o.hands[side].pose for o in seen]
        for j in range(1, len(poses)):
            for i in range(j):
                a, b = poses[i], poses[j]
                if a is not None and b is not None and self.agree(a, b):
                    return i, j
        return None

    def _unrepeated(self, seen: list[Observation], side: str) -> HandEstimate:
        first = seen[0].hands[side]
        if not _seen_in(seen, side):
            return HandEstimate(side, None, None, None, first.reason)
        reason = (
            f"the {side} hand's pose did not repeat in {len(seen)} frames (a faulty frame: "
            "vision.consensus)"
        )
        return HandEstimate(side, first.object_relative, first.camera_relative, None, reason)


def _seen_in(frames: list[Observation], side: str) -> bool:
    """Whether some frame gave a pose of ``side``'s hand."""
    return any(o.hands[side].pose is not None for o in frames)
