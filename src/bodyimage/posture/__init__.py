"""Posture generation: hand-pose IK and the scapulohumeral-rhythm procedure (paper §III)."""

from bodyimage.posture.ik import HandIK, IKResult
from bodyimage.posture.results import failure_reason
from bodyimage.posture.rhythm import DEFAULT_RHYTHM_RATIO, RhythmIK, RhythmResult
from bodyimage.posture.table1 import TABLE1_JOINTS, table1
from bodyimage.posture.target import HandTarget

__all__ = [
    "DEFAULT_RHYTHM_RATIO",
    "TABLE1_JOINTS",
    "HandIK",
    "HandTarget",
    "IKResult",
    "RhythmIK",
    "RhythmResult",
    "failure_reason",
    "table1",
]
