"""Shared helpers of the self-body image and control tests: one pretraining per session."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from bodyimage.robot.model import RobotModel
from bodyimage.selfimage import BodyImage, PretrainConfig, pretrain, pretraining_domain

_IMAGES: dict[str, BodyImage] = {}
_DIRS: dict[str, Path] = {}


def pretrained(robot: RobotModel, cache_dir: Path) -> BodyImage:
    """The default pretraining (cached on disk by robot, config and code; once per session)."""
    key = str(cache_dir)
    if key not in _IMAGES:
        torch.set_num_threads(2)
        _IMAGES[key] = pretrain(robot, PretrainConfig(), cache_dir=cache_dir)[0]
    return _IMAGES[key].copy()


def cache_dir(request) -> Path:
    """pytest's cache folder for the pretraining, or a temporary one without the cache plugin."""
    cache = getattr(request.config, "cache", None)
    if cache is not None:
        return cache.mkdir("bodyimage_pretrain")
    if "tmp" not in _DIRS:  # one folder for the whole session
        _DIRS["tmp"] = request.getfixturevalue("tmp_path_factory").mktemp("bodyimage_pretrain")
    return _DIRS["tmp"]


def task_postures(robot: RobotModel, n: int, std: float, seed: int) -> np.ndarray:
    """Postures (n, nq) about keyframe ``initial``, within the pretraining domain."""
    lim = pretraining_domain(robot)
    rng = np.random.default_rng(seed)
    q = robot.keyframe("initial") + rng.normal(0.0, std, (n, robot.model.nq))
    return np.clip(q, lim[:, 0], lim[:, 1])
