"""Control: target joint angles to muscle-length, tension and servo commands."""

from bodyimage.control.controller import BodyImageController, MuscleCommand
from bodyimage.control.inverse import InverseResult, inverse_lengths
from bodyimage.control.tensions import (
    HoldingTorques,
    TensionLimits,
    TensionSolution,
    solve_tensions,
)

__all__ = [
    "BodyImageController",
    "HoldingTorques",
    "InverseResult",
    "MuscleCommand",
    "TensionLimits",
    "TensionSolution",
    "inverse_lengths",
    "solve_tensions",
]
