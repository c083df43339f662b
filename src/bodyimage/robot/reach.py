"""The reach task's known geometry, for any robot description (docs/architecture.md, "Tasks").

The wheel is Kengoro's object. Any robot can instead reach: its hands go to targets around
keyframe ``initial`` while the head camera sees a marker on each hand and a **marker board**
fixed in front of the robot as the object whose pose the software knows. Everything here follows
from the description and its nominal model, so the robot's software and the simulator derive the
same layout:

- **The board** (ArUco id 0, 70 mm, the wheel hub's marker) at the mean distance of the hand
  sites from the camera at ``initial``, across the image from the hands' centre: in the middle
  of the image for two arms (where Kengoro's hub is), on the other side for one, so that the
  hands pass beside it rather than in front of it. It faces the camera tilted by
  :data:`FACE_TILT` about the image's horizontal: a square seen face-on has two poses that fit
  its corners almost equally well, and a tilt lets the pose prior decide between them (Kengoro's
  hub is seen 25–35° off face-on).
- **A hand marker** (ids 1, 2, … in the description's arm order; 45 mm like Kengoro's) on a
  bracket from the body that carries the hand site: its plate centre :data:`BRACKET_LENGTH`
  from the site toward where the head camera is at ``initial``, its face toward the camera
  tilted by :data:`FACE_TILT` as the board's. Kengoro keeps its own hand markers
  (``robot.markers.hand_marker``) in either task.

Poses are 4×4 transforms; the body frame is the description's ``body_frame``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from bodyimage.exceptions import UnknownNameError
from bodyimage.robot.markers import (
    HAND_MARKER_SIZE,
    HUB_MARKER_SIZE,
    OBJECT_MARKER_ID,
    PLATE_THICKNESS,
    MarkerSpec,
    hand_marker,
)
from bodyimage.robot.model import RobotModel
from bodyimage.transforms import invert, transform

#: The tasks a robot can be run on: ``wheel`` (Kengoro's: two arms on a steering wheel) and
#: ``reach`` (any robot: hand targets around the initial posture, a marker board as the object).
TASKS = ("wheel", "reach")
#: The board's carrier in a simulated scene (fixed to the world).
BOARD_BODY = "marker_board"
#: Plate centre from the hand site toward the head camera, m: a printed bracket of a few cm
#: clears a palm and its fingers (Kengoro's plate sits ~4 cm off the back of its fist).
BRACKET_LENGTH = 0.06
#: Tilt of the board's and the hand markers' faces away from facing the camera, rad.
FACE_TILT = np.radians(30.0)


def check_task(task: str) -> str:
    """``task`` if it is one of :data:`TASKS`, else a clear error naming the choices."""
    if task not in TASKS:
        raise UnknownNameError("task", task, TASKS)
    return task


def _camera_and_sites(robot: RobotModel) -> tuple[np.ndarray, np.ndarray, mujoco.MjData]:
    """The head camera's pose T_body←camera (MuJoCo's camera axes) and the data at ``initial``."""
    m = robot.model
    data = mujoco.MjData(m)
    data.qpos[:] = robot.keyframe("initial")
    mujoco.mj_fwdPosition(m, data)
    cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, robot.head_camera)
    pos, rot = robot.in_body_frame(data, data.cam_xpos[cam], data.cam_xmat[cam].reshape(3, 3))
    return pos, rot, data


def _facing(normal: np.ndarray, up_hint: np.ndarray) -> np.ndarray:
    """A marker rotation whose face (z) is ``normal`` tilted by :data:`FACE_TILT` about its x,
    and whose y is ``up_hint`` made orthogonal to the normal."""
    z = normal / np.linalg.norm(normal)
    y = up_hint - (up_hint @ z) * z
    y /= np.linalg.norm(y)
    face = np.column_stack([np.cross(y, z), y, z])
    c, s = np.cos(FACE_TILT), np.sin(FACE_TILT)
    return face @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def board_in_body(robot: RobotModel) -> np.ndarray:
    """T_body←board marker (4×4): see the module's text."""
    cam_pos, cam_rot, data = _camera_and_sites(robot)
    hands = np.array(
        [
            robot.in_body_frame(data, data.site_xpos[robot.site_id(robot.hand_site(s))], np.eye(3))[
                0
            ]
            for s in robot.arms
        ]
    )
    distance = float(np.mean(np.linalg.norm(hands - cam_pos, axis=1)))
    forward, right = -cam_rot[:, 2], cam_rot[:, 0]  # MuJoCo's camera looks along its −z
    across = float((hands.mean(axis=0) - cam_pos) @ right)  # the hands' centre, image right
    centre = cam_pos + distance * forward - across * right
    return transform(_facing(-forward, cam_rot[:, 1]), centre)


def board_marker() -> MarkerSpec:
    """The board's marker on its carrier (:data:`BOARD_BODY`, whose frame is the marker's)."""
    return MarkerSpec(
        "object", OBJECT_MARKER_ID, HUB_MARKER_SIZE, BOARD_BODY, np.zeros(3), np.eye(3)
    )


def hand_marker_id(robot: RobotModel, side: str) -> int:
    """ArUco id of ``side``'s hand marker: 1, 2, … in the description's arm order."""
    if side not in robot.arms:
        raise UnknownNameError("arm", side, robot.arms)
    return 1 + robot.arms.index(side)


def task_hand_marker(robot: RobotModel, side: str) -> MarkerSpec:
    """``side``'s hand marker on its carrier body, as the robot's software knows it (nominal).

    Kengoro's are its own (:func:`bodyimage.robot.markers.hand_marker`); any other robot's are
    built from its description as the module's text says.
    """
    if robot.is_kengoro:
        return hand_marker(side)
    m = robot.model
    cam_pos, cam_rot, data = _camera_and_sites(robot)
    site = robot.site_id(robot.hand_site(side))
    body = int(m.site_bodyid[site])
    r_wb = data.xmat[body].reshape(3, 3)  # carrier → world
    r_bw = data.xmat[robot.body_id(robot.body_frame)].reshape(3, 3)  # body frame → world
    cam_world = data.xpos[robot.body_id(robot.body_frame)] + r_bw @ cam_pos
    toward = r_wb.T @ (cam_world - data.site_xpos[site])  # in the carrier's frame
    toward /= np.linalg.norm(toward)
    rot = _facing(toward, r_wb.T @ r_bw @ cam_rot[:, 1])  # its y: up in the camera's image
    pos = m.site_pos[site] + BRACKET_LENGTH * toward + rot[:, 2] * PLATE_THICKNESS / 2.0
    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body)
    return MarkerSpec(f"{side}_hand", hand_marker_id(robot, side), HAND_MARKER_SIZE, name, pos, rot)


def grip_in_task_hand_marker(robot: RobotModel, side: str) -> np.ndarray:
    """T_marker←hand site (4×4): ``side``'s hand site in its hand marker's frame."""
    marker = task_hand_marker(robot, side)
    m = robot.model
    site = robot.site_id(robot.hand_site(side))
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, m.site_quat[site])
    return invert(transform(marker.rotation, marker.pos)) @ transform(
        r.reshape(3, 3), m.site_pos[site]
    )
