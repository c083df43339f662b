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


#: The smallest learning run of the command line: one posture, one round.
SMALLEST_RUN = ["learn", "--seed", "1", "--postures", "1"]


@pytest.fixture(scope="session")
def smallest_learning_run(tmp_path_factory, request):
    """The output folder of :data:`SMALLEST_RUN`, with its checkpoint: made once per session
    (~6 s with the pretraining cached), to read, or to copy and damage."""
    from typer.testing import CliRunner

    from bodyimage.cli import app
    from selfimage_helpers import cache_dir

    out = tmp_path_factory.mktemp("learning") / "run"
    result = CliRunner().invoke(
        app, [*SMALLEST_RUN, "--cache", str(cache_dir(request)), "-o", str(out)]
    )
    assert result.exit_code == 0, result.output
    return out
