"""Vision: marker detection, object-relative joint-angle estimation, the wheel angle."""

from typing import TYPE_CHECKING

from bodyimage.lazy import lazy_names

if TYPE_CHECKING:  # what static tools (type checkers, the API reference) read
    from bodyimage.vision.consensus import ConsensusConfig, FrameConsensus
    from bodyimage.vision.detection import (
        DetectionLimits,
        Detections,
        MarkerDetector,
        MarkerObservation,
    )
    from bodyimage.vision.estimator import (
        ESTIMATION_SOLVERS,
        Estimate,
        HandEstimate,
        HandPose,
        JointAngleEstimator,
        MarkerLayout,
        Observation,
    )
    from bodyimage.vision.wheel_angle import WheelAngleMeter

__all__ = [
    "ESTIMATION_SOLVERS",
    "ConsensusConfig",
    "DetectionLimits",
    "Detections",
    "Estimate",
    "FrameConsensus",
    "HandEstimate",
    "HandPose",
    "JointAngleEstimator",
    "MarkerDetector",
    "MarkerLayout",
    "MarkerObservation",
    "Observation",
    "WheelAngleMeter",
]
#: Where each name lives. They load on first use (OpenCV and MuJoCo with them).
_HOME = {
    "ConsensusConfig": "bodyimage.vision.consensus",
    "FrameConsensus": "bodyimage.vision.consensus",
    "DetectionLimits": "bodyimage.vision.detection",
    "Detections": "bodyimage.vision.detection",
    "MarkerDetector": "bodyimage.vision.detection",
    "MarkerObservation": "bodyimage.vision.detection",
    "ESTIMATION_SOLVERS": "bodyimage.vision.estimator",
    "Estimate": "bodyimage.vision.estimator",
    "HandEstimate": "bodyimage.vision.estimator",
    "HandPose": "bodyimage.vision.estimator",
    "JointAngleEstimator": "bodyimage.vision.estimator",
    "MarkerLayout": "bodyimage.vision.estimator",
    "Observation": "bodyimage.vision.estimator",
    "WheelAngleMeter": "bodyimage.vision.wheel_angle",
}


__getattr__ = lazy_names(__name__, _HOME)
