"""Shared fixtures. Rendering is offscreen (EGL) everywhere in the tests."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from bodyimage.robot.model import RobotModel  # noqa: E402
from bodyimage.robot.muscles import GeometricMuscleModel  # noqa: E402


def pytest_addoption(parser):
    parser.addoption(
        "--slow-install",
        action="store_true",
        help="also run the tests marked slow_install: they build the wheel and install it in a "
        "fresh virtual environment (minutes; `make test-install`, CI)",
    )


def pytest_collection_modifyitems(config, items):
    if config.getoption("--slow-install"):
        return
    skip = pytest.mark.skip(reason="builds and installs the wheel: run with --slow-install")
    for item in items:
        if "slow_install" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture(scope="session")
def muscles(robot: RobotModel) -> GeometricMuscleModel:
    return GeometricMuscleModel(robot)


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
