"""Shared fixtures. Rendering is offscreen (EGL) everywhere in the tests."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from bodyimage.robot.model import RobotModel  # noqa: E402
from bodyimage.robot.muscles import GeometricMuscleModel  # noqa: E402


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture(scope="session")
def muscles(robot: RobotModel) -> GeometricMuscleModel:
    return GeometricMuscleModel(robot)


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
