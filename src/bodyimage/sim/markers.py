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


def add_marker_board(
    spec: mujoco.MjSpec, board_in_body: np.ndarray, torso_pos: np.ndarray, torso_rot: np.ndarray
) -> None:
    """The reach task's marker board (``robot.reach``), fixed in the world where the body frame's
    nominal pose (``torso_pos``, ``torso_rot``: world ← body) puts ``board_in_body``, on a thin
    post that nothing touches."""
    from bodyimage.robot.reach import BOARD_BODY, board_marker
    from bodyimage.transforms import quaternion

    rot = torso_rot @ board_in_body[:3, :3]
    body = spec.worldbody.add_body(
        name=BOARD_BODY, pos=torso_pos + torso_rot @ board_in_body[:3, 3], quat=quaternion(rot)
    )
    marker = board_marker()
    # The post: 10 mm thick, 0.3 m down from behind the plate (world −z), visual only.
    down = rot.T @ np.array([0.0, 0.0, -0.3])
    back = -marker.rotation[:, 2] * 0.01
    body.add_geom(
        name="marker_board_post",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[0.005, 0.0, 0.0],
        fromto=[*back, *(back + down)],
        rgba=[0.35, 0.35, 0.38, 1.0],
        contype=0,
        conaffinity=0,
        group=1,
        mass=0.1,
    )
    add_marker(spec, marker, body)
    # The room's lamp over the robot's head, toward the board: the markers are lit as they are
    # under Kengoro's scene lights (a robot model without a scene may bring no light of its own).
    lamp = torso_pos + torso_rot @ np.array([-0.3, 0.0, 0.8])
    direction = body.pos - lamp
    spec.worldbody.add_light(
        name="reach_lamp",
        pos=lamp,
        dir=direction / np.linalg.norm(direction),
        diffuse=[0.7, 0.7, 0.7],
        ambient=[0.25, 0.25, 0.25],
    )
