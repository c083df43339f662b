"""Shared helper of the robot-description tests: the second robot's files and edited copies, and
MuJoCo's own check of a posture's joint equalities."""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np

from bodyimage.robot.description import kengoro_path

OTHER = Path(__file__).parent / "data" / "other_robot"
OTHER_TOML = OTHER / "other.toml"
OTHER_XML = OTHER / "other.xml"


def edited_copy(folder: Path, source: Path, *edits: tuple[str, str], name: str = "") -> Path:
    """``source`` (a robot description) written into ``folder`` with each ``(pattern,
    replacement)`` applied once (a regular expression), its model path made absolute."""
    text = source.read_text()
    model = re.search(r'^model = "([^"]+)"', text, flags=re.M)
    assert model is not None
    absolute = (source.parent / model.group(1)).resolve()
    text = text.replace(model.group(0), f'model = "{absolute}"')
    text = re.sub(r"^scene = .*\n", "", text, flags=re.M)
    for pattern, replacement in edits:
        text, n = re.subn(pattern, replacement, text, count=1, flags=re.M)
        assert n == 1, pattern
    path = folder / (name or source.name)
    path.write_text(text)
    return path


def kengoro_copy(folder: Path, *edits: tuple[str, str]) -> Path:
    """Kengoro's description with ``edits`` (see :func:`edited_copy`)."""
    return edited_copy(folder, kengoro_path(), *edits)


def other_copy(folder: Path, *edits: tuple[str, str], model: str | None = None) -> Path:
    """The second robot's description with ``edits``; ``model``: another MJCF text for it."""
    path = edited_copy(folder, OTHER_TOML, *edits)
    if model is not None:
        xml = folder / "edited.xml"
        xml.write_text(model)
        text = re.sub(r'^model = "[^"]+"', f'model = "{xml}"', path.read_text(), flags=re.M)
        path.write_text(text)
    return path


def violation(robot, q: np.ndarray) -> float:
    """MuJoCo's own residual of the equality rows at ``q`` (rad): the convention checked."""
    data = mujoco.MjData(robot.model)
    data.qpos[:] = q
    mujoco.mj_forward(robot.model, data)
    rows = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    return float(np.abs(data.efc_pos[rows]).max())
