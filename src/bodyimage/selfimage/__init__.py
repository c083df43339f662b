"""Self-body image: per-group networks from muscle length and tension to joint angles."""

from bodyimage.selfimage.body_image import BodyImage, robot_fingerprint
from bodyimage.selfimage.learning import Replay, TeacherData, UpdateConfig, UpdateReport, update
from bodyimage.selfimage.network import (
    NETWORK_TYPES,
    GroupNetwork,
    Normalisation,
    NumpyGroupNetwork,
    NumpyNetwork,
    NumpyTwoHiddenLayers,
    OneHiddenLayer,
    TwoHiddenLayers,
)
from bodyimage.selfimage.pretrain import (
    PretrainConfig,
    PretrainReport,
    evaluate_geometric,
    geometric_samples,
    pretrain,
    pretraining_domain,
)
from bodyimage.selfimage.samples import GroupSamples
from bodyimage.selfimage.servo import ServoCalibration

__all__ = [
    "NETWORK_TYPES",
    "BodyImage",
    "GroupNetwork",
    "GroupSamples",
    "Normalisation",
    "NumpyGroupNetwork",
    "NumpyNetwork",
    "NumpyTwoHiddenLayers",
    "OneHiddenLayer",
    "PretrainConfig",
    "PretrainReport",
    "Replay",
    "ServoCalibration",
    "TeacherData",
    "TwoHiddenLayers",
    "UpdateConfig",
    "UpdateReport",
    "evaluate_geometric",
    "geometric_samples",
    "pretrain",
    "pretraining_domain",
    "robot_fingerprint",
    "update",
]
