"""Offscreen rendering of a MuJoCo model from one of its cameras to PNG.

Uses MuJoCo's renderer; on a machine without a screen set ``MUJOCO_GL=egl`` (done by
:func:`ensure_offscreen_gl` before mujoco is first used for rendering).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from bodyimage.exceptions import UnknownNameError
from bodyimage.io import atomic_write_bytes


def ensure_offscreen_gl() -> None:
    """Select EGL for headless rendering unless the user chose a GL backend already."""
    os.environ.setdefault("MUJOCO_GL", "egl")


def render_camera(model, data, camera: str, width: int = 640, height: int = 480) -> np.ndarray:
    """Render ``camera`` at ``data``'s state; returns an RGB image (height, width, 3), uint8."""
    ensure_offscreen_gl()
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
