"""What the robot's software reads from and commands to a robot, and nothing else.

The simulated robot (``sim.plant.Plant``) implements it; a real robot would implement the same
methods over its drivers. The object's pose is not read from the robot: it is known (the robot
description's wheel, ``robot.wheel.WheelGeometry``), as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class MuscleSensors:
    """One reading of the muscle units.

    Attributes:
        time: the robot's clock, s.
        lengths: measured muscle lengths (encoders, calibrated), m, (n_muscles,), muscle order.
        tensions: measured tensions (load cells, with bias and noise), N, (n_muscles,).
        saturated: whether each unit hit its tension limit since the previous reading,
            (n_muscles,).
    """

    time: float
    lengths: np.ndarray
    tensions: np.ndarray
    saturated: np.ndarray


@runtime_checkable
class RobotInterface(Protocol):
    """A musculoskeletal robot as its software sees it.

    Reads: the clock, the muscle units' lengths and tensions, head-camera frames. Commands:
    muscle lengths or tensions (the units' own controllers hold them), servo angles. ``step``
    lets the robot run for a while under the last commands (a real robot: wait that long).
    """

    @property
    def time(self) -> float:
        """The robot's clock, s."""
        ...

    def sensors(self) -> MuscleSensors:
        """Measured muscle lengths and tensions now; saturation since the previous reading."""
        ...

    def camera_image(self, width: int, height: int) -> np.ndarray:
        """RGB frame (height, width, 3), uint8, from the head camera."""
        ...

    def command_lengths(self, lengths: np.ndarray) -> None:
        """Length control of every muscle toward ``lengths`` (m, measured-length coordinates)."""
        ...

    def command_tensions(self, tensions: np.ndarray) -> None:
        """Tension control of every muscle toward ``tensions`` (N)."""
        ...

    def command_servos(self, angles: np.ndarray) -> None:
        """Servo targets (rad), in the robot description's servo-joint order."""
        ...

    def step(self, duration: float) -> None:
        """Let ``duration`` seconds pass under the last commands."""
        ...
