"""Offscreen rendering of a MuJoCo model from one of its cameras to PNG.

Uses MuJoCo's renderer, whose GL backend MuJoCo picks from ``MUJOCO_GL`` when it is first
imported. On a Linux machine without a display, set ``MUJOCO_GL=egl`` before that; the
``bodyimage`` command and the benchmarks do it for you (:func:`select_offscreen_gl`), importing
the library never does.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from bodyimage.exceptions import UnknownNameError
from bodyimage.io import atomic_write_bytes


def offscreen_backend(
    environ: Mapping[str, str] = os.environ, platform: str = sys.platform
) -> str | None:
    """The ``MUJOCO_GL`` a program needs to render: ``egl`` on Linux when ``MUJOCO_GL`` is unset
    and there is no display (neither ``DISPLAY`` nor ``WAYLAND_DISPLAY``); else None (MuJoCo's
    own choice, or the user's, stands)."""
    if "MUJOCO_GL" in environ or not platform.startswith("linux"):
        return None
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return None
    return "egl"


def select_offscreen_gl() -> None:
    """Set ``MUJOCO_GL`` to :func:`offscreen_backend`'s answer, if any. For programs (the CLI,
    benchmarks), before mujoco is imported; never called on import of the library."""
    backend = offscreen_backend()
    if backend is not None:
        os.environ["MUJOCO_GL"] = backend


def render_camera(model, data, camera: str, width: int = 640, height: int = 480) -> np.ndarray:
    """Render ``camera`` at ``data``'s state; returns an RGB image (height, width, 3), uint8."""
    import mujoco

    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
        raise UnknownNameError("camera", camera, names)
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        renderer.update_scene(data, camera=camera)
        return renderer.render().copy()


def save_png(image: np.ndarray, path: str | Path) -> Path:
    """Write an RGB uint8 image to ``path`` as PNG, atomically."""
    import cv2

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(image[:, :, ::-1]))
    if not ok:
        raise OSError(f"Could not encode PNG for {path}")
    return atomic_write_bytes(Path(path), buf.tobytes())
