"""Looking: the estimate of the posture the robot holds, from its head camera."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bodyimage.loop.interface import RobotInterface
from bodyimage.vision.consensus import FRAME_INTERVAL, FrameConsensus
from bodyimage.vision.estimator import Estimate, Observation


def look(
    robot: RobotInterface,
    consensus: FrameConsensus,
    width: int,
    height: int,
    relative_to: str = "object",
    anchor: np.ndarray | None = None,
    on_frame: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[Estimate, list[Observation]]:
    """Estimate the posture ``robot`` holds from head-camera frames ``FRAME_INTERVAL`` apart
    (the robot holds its commands meanwhile; ``vision.consensus``).

    Args:
        robot: the robot.
        consensus: the frame consensus and its estimator.
        width: frame width, px.
        height: frame height, px.
        relative_to: ``object`` (the paper's estimate) or ``camera``.
        anchor: the full qpos the ``anchored`` estimation IKs are pulled toward (rad).
        on_frame: called with each frame; what it returns is what the software sees (a fault
            injector, a recorder); default the frame itself.

    Returns:
        (the estimate, every frame's observation).
    """

    def grab(k: int) -> np.ndarray:
        if k:
            robot.step(FRAME_INTERVAL)
        frame = robot.camera_image(width, height)
        return frame if on_frame is None else on_frame(frame)

    return consensus.estimate(grab, relative_to=relative_to, anchor=anchor)
