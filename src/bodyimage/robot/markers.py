"""ArUco markers of the robot and the task, as plain data: ids, sizes, poses on their carriers.

Both the simulated robot (``sim.markers`` builds them into a model) and vision (which detects
them) read these definitions; nothing here depends on either.

Dictionary: OpenCV's ``DICT_4X4_50`` (few, large cells: robust at the 5–15 px per cell a head
camera gets at 0.4–0.6 m). Ids: 0 the object (wheel hub, or its stand when the wheel is
removed), 1 the left hand, 2 the right hand.

Sizes are the side of the black square (what pose estimation needs); every marker is printed
with a white quiet border one cell wide, so the printed plate is 8/6 of that side.

- Hand markers, 45 mm (a 60 mm plate): the back of an adult hand is ~80 mm wide and ~90 mm long.
  In the 9-and-3 o'clock grip the dorsal surface faces outward, away from the head camera, so
  the plate sits on a short bracket on the back of the fist (thumb side, near the wrist) and is
  tilted toward where the head camera is in the grip posture (45° between plate and dorsum).
- Hub marker, 70 mm (a 93 mm plate): fits the 110 mm hub (airbag cover) of a passenger-car wheel.

Marker frame (OpenCV's convention for ``SOLVEPNP_IPPE_SQUARE``): origin at the centre of the
printed face, x to the right and y up in the marker image, z out of the printed face toward the
viewer; corners (−s/2, s/2, 0), (s/2, s/2, 0), (s/2, −s/2, 0), (−s/2, −s/2, 0) in ArUco's order.
Each marker's pose is given in its carrier body's frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import mujoco
import numpy as np

from bodyimage.exceptions import UnknownNameError
from bodyimage.transforms import invert, quaternion, transform

DICTIONARY_ID: int = cv2.aruco.DICT_4X4_50
MARKER_CELLS = 6  # 4x4 data cells plus the black border, per side
QUIET_CELLS = 1  # white border, cells per side

OBJECT_MARKER_ID = 0
HAND_MARKER_IDS: dict[str, int] = {"left": 1, "right": 2}
HAND_MARKER_SIZE = 0.045
HUB_MARKER_SIZE = 0.07

#: Carrier body of the object marker when the wheel is mounted / removed (see bodyimage.sim.wheel).
WHEEL_BODY = "steering_wheel"
STAND_BODY = "marker_stand"
#: The hub face (driver side) is 20 mm in front of the rim plane, toward the driver (wheel +z).
HUB_FACE_Z = 0.02
PLATE_THICKNESS = 0.002


def dictionary() -> cv2.aruco.Dictionary:
    """The ArUco dictionary of every marker."""
    return cv2.aruco.getPredefinedDictionary(DICTIONARY_ID)


@dataclass(frozen=True)
class MarkerSpec:
    """One marker and where it is.

    Attributes:
        name: ``object``, ``left_hand`` or ``right_hand``.
        marker_id: ArUco id in :data:`DICTIONARY_ID`.
        size: side of the black square, m.
        body: carrier body name in the simulated robot.
        pos: marker-frame origin in the carrier body's frame, m.
        rotation: carrier ← marker rotation matrix.
    """

    name: str
    marker_id: int
    size: float
    body: str
    pos: np.ndarray = field(repr=False)
    rotation: np.ndarray = field(repr=False)

    @property
    def quat(self) -> np.ndarray:
        """Carrier ← marker rotation as a quaternion [w, x, y, z]."""
        return quaternion(self.rotation)

    @property
    def plate_size(self) -> float:
        """Side of the printed plate including the quiet border, m."""
        return self.size * (MARKER_CELLS + 2 * QUIET_CELLS) / MARKER_CELLS

    def corners(self) -> np.ndarray:
        """The black square's corners in the marker frame (4, 3), in ArUco's order, m."""
        h = self.size / 2.0
        return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def _hub_rotation() -> np.ndarray:
    # Upright for the driver: marker y along the wheel's 12 o'clock (x), z along the column toward
    # the driver (wheel z), x = y × z toward the driver's right.
    return np.column_stack([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _hand_rotation(side: str) -> np.ndarray:
    # Plate normal in the hand frame: toward the head camera in the grip posture of keyframe
    # ``initial`` (thumb side up, a little toward the palm, toward the wrist); marker y toward the
    # wrist. The right hand mirrors the left (y -> -y).
    sign = 1.0 if side == "left" else -1.0
    z = np.array([0.8, -0.3 * sign, 0.5])
    z /= np.linalg.norm(z)
    wrist = np.array([0.0, 0.0, 1.0])
    y = wrist - (wrist @ z) * z
    y /= np.linalg.norm(y)
    return np.column_stack([np.cross(y, z), y, z])


def object_marker(wheel: str = "mounted") -> MarkerSpec:
    """The object marker: on the hub (``mounted``) or on the stand (``removed``).

    Its carrier's frame is the wheel frame of :class:`bodyimage.robot.wheel.WheelGeometry` (for the
    stand, at wheel angle 0), so the marker pose in that frame is the same in both modes.
    """
    if wheel not in ("mounted", "removed"):
        raise UnknownNameError("object-marker mode", wheel, ("mounted", "removed"))
    body = WHEEL_BODY if wheel == "mounted" else STAND_BODY
    pos = np.array([0.0, 0.0, HUB_FACE_Z + PLATE_THICKNESS])
    return MarkerSpec("object", OBJECT_MARKER_ID, HUB_MARKER_SIZE, body, pos, _hub_rotation())


def hand_marker(side: str) -> MarkerSpec:
    """The marker on the back of ``side``'s hand (carrier ``{side}_hand``)."""
    if side not in HAND_MARKER_IDS:
        raise UnknownNameError("side", side, HAND_MARKER_IDS)
    rot = _hand_rotation(side)
    # Plate centre 2 cm above the thumb side of the fist, 3 cm from the wrist; the face is the
    # plate's outer side.
    pos = np.array([0.06, 0.0, -0.03]) + rot[:, 2] * PLATE_THICKNESS / 2.0
    return MarkerSpec(
        f"{side}_hand", HAND_MARKER_IDS[side], HAND_MARKER_SIZE, f"{side}_hand", pos, rot
    )


def grip_in_hand_marker(model: mujoco.MjModel, side: str) -> np.ndarray:
    """T_marker←grip: the ``{side}_hand_grip`` site's pose in the hand marker's frame (4×4).

    Args:
        model: a model that has the hand (the nominal robot's model is enough: the marker's mount
            is known to the robot's software).
        side: ``left`` or ``right``.
    """
    marker = hand_marker(side)
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{side}_hand_grip")
    if sid < 0:
        raise UnknownNameError("site", f"{side}_hand_grip", [])
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, model.site_quat[sid])
    hand_grip = transform(r.reshape(3, 3), model.site_pos[sid])
    return invert(transform(marker.rotation, marker.pos)) @ hand_grip


def object_marker_in_body(angle: float = 0.0, geometry=None) -> np.ndarray:
    """T_body←object marker (4×4) from the wheel geometry, at wheel ``angle`` (rad).

    The stand's marker is the hub marker at angle 0.
    """
    from bodyimage.robot.wheel import WheelGeometry

    g = geometry or WheelGeometry()
    centre, rot = g.pose(angle)
    marker = object_marker("mounted")
    return transform(rot, centre) @ transform(marker.rotation, marker.pos)
