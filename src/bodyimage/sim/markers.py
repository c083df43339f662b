"""Markers built into a simulated scene: a textured plate per marker on its carrier body.

The definitions (ids, sizes, poses) are :mod:`bodyimage.robot.markers`.
"""

from __future__ import annotations

import cv2
import mujoco
import numpy as np

from bodyimage.exceptions import UnknownNameError
from bodyimage.robot.markers import (
    MARKER_CELLS,
    PLATE_THICKNESS,
    QUIET_CELLS,
    MarkerSpec,
    dictionary,
)


def marker_texture(marker_id: int, pixels_per_cell: int = 32) -> np.ndarray:
    """RGB image (uint8) of a marker with its white quiet border, top row first."""
    side = MARKER_CELLS * pixels_per_cell
    img = cv2.aruco.generateImageMarker(dictionary(), marker_id, side)
    pad = QUIET_CELLS * pixels_per_cell
    img = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    return np.repeat(img[:, :, None], 3, axis=2)


def add_marker(spec: mujoco.MjSpec, marker: MarkerSpec, body: mujoco.MjsBody | None = None) -> None:
    """Add ``marker`` as a thin textured box to its carrier body in ``spec``.

    The texture lies on the box's +z face (MuJoCo maps a 2D texture onto each box face with the
    image's right along the face's x and its top along y), so the box frame is the marker frame
    moved half a plate thickness into the carrier.

    Args:
        spec: the model being built.
        marker: which marker.
        body: the carrier body (looked up by ``marker.body`` if None).
    """
    if body is None:
        body = spec.body(marker.body)
        if body is None:
            raise UnknownNameError("body", marker.body, [b.name for b in spec.bodies])
    tex_name = f"aruco_{marker.name}"
    img = marker_texture(marker.marker_id)
    tex = spec.add_texture(
        name=tex_name,
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        width=img.shape[1],
        height=img.shape[0],
        nchannel=3,
    )
    tex.data = img.tobytes()
    mat = spec.add_material(name=tex_name)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex_name
    mat.specular = 0.0
    mat.shininess = 0.0
    half = marker.plate_size / 2.0
    body.add_geom(
        name=f"{marker.name}_marker",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[half, half, PLATE_THICKNESS / 2.0],
        pos=marker.pos - marker.rotation[:, 2] * PLATE_THICKNESS / 2.0,
        quat=marker.quat,
        material=tex_name,
        contype=0,
        conaffinity=0,
        group=1,
        mass=0.005,
    )
