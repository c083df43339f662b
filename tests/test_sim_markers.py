"""Markers on the plant: seen by the head camera, and where their definitions say they are."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from bodyimage.robot.markers import (
    HAND_MARKER_IDS,
    OBJECT_MARKER_ID,
    dictionary,
    grip_in_hand_marker,
    hand_marker,
    object_marker,
    object_marker_in_body,
)
from bodyimage.sim import Plant
from bodyimage.sim.deform import mounted_hand_marker
from bodyimage.sim.markers import marker_texture
from bodyimage.sim.oracle import Oracle
from bodyimage.transforms import invert, transform

MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


def _detect(image: np.ndarray) -> dict[int, np.ndarray]:
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    corners, ids, _ = cv2.aruco.ArucoDetector(dictionary(), params).detectMarkers(
        cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    )
    return {} if ids is None else {int(i): c[0] for i, c in zip(ids.ravel(), corners, strict=True)}


@pytest.fixture(scope="module", params=["mounted", "removed"])
def scene(request):
    plant = Plant(0, wheel=request.param)
    plant.initial_posture()
    image = plant.camera_image(640, 480)
    return plant, Oracle(plant), image


def test_texture_has_a_quiet_border_and_decodes():
    img = marker_texture(2, pixels_per_cell=10)
    assert img.shape == (80, 80, 3) and img.dtype == np.uint8
    assert np.all(img[:10] == 255) and np.all(img[:, -10:] == 255)
    assert img[15, 15, 0] == 0  # the black frame
    padded = cv2.copyMakeBorder(img, 20, 20, 20, 20, cv2.BORDER_CONSTANT, value=(255, 255, 255))
    assert list(_detect(padded)) == [2]


def test_head_camera_sees_every_marker_in_the_grip_posture(scene):
    _, _, image = scene
    assert sorted(_detect(image)) == sorted([OBJECT_MARKER_ID, *HAND_MARKER_IDS.values()])


def test_marker_poses_match_their_definitions(scene):
    plant, oracle, image = scene
    k = plant.camera_intrinsics(640, 480)
    cam_pos, cam_rot = oracle.camera_pose("torso")
    r_body_cv = cam_rot @ MUJOCO_TO_OPENCV
    found = _detect(image)
    names = {OBJECT_MARKER_ID: "object", 1: "left_hand", 2: "right_hand"}
    for mid, name in names.items():
        marker = object_marker(plant.wheel) if name == "object" else hand_marker(name[:-5])
        ok, rvec, tvec = cv2.solvePnP(
            marker.corners(), found[mid], k, None, flags=cv2.SOLVEPNP_IPPE_SQUARE
        )
        assert ok
        pos = cam_pos + r_body_cv @ tvec.ravel()
        rot = r_body_cv @ cv2.Rodrigues(rvec)[0]
        true_pos, true_rot = oracle.marker_pose(name)
        assert np.linalg.norm(pos - true_pos) < 0.006, name
        # The marker's in-plane axes (texture orientation) agree within a few degrees.
        cos = np.clip((np.trace(true_rot.T @ rot) - 1.0) / 2.0, -1.0, 1.0)
        assert np.degrees(np.arccos(cos)) < 6.0, name


def test_helpers_give_the_true_relative_poses(scene):
    plant, oracle, _ = scene
    for side in ("left", "right"):
        pos, rot = oracle.marker_pose(f"{side}_hand")
        t_marker = np.eye(4)
        t_marker[:3, :3], t_marker[:3, 3] = rot, pos
        hand_pos, hand_rot = oracle.hand_pose(side)
        # With the marker as this robot has it mounted, the relation is exact ...
        mounted = mounted_hand_marker(plant.deformation, side)
        nominal = hand_marker(side)
        t_nominal_mounted = invert(transform(nominal.rotation, nominal.pos)) @ transform(
            mounted.rotation, mounted.pos
        )
        grip = t_marker @ invert(t_nominal_mounted) @ grip_in_hand_marker(plant.robot.model, side)
        assert np.allclose(grip[:3, 3], hand_pos, atol=1e-9)
        assert np.allclose(grip[:3, :3], hand_rot, atol=1e-9)
        # ... and the software's nominal mount is off by the mounting error (mm, about 1°).
        seen = t_marker @ grip_in_hand_marker(plant.robot.model, side)
        assert 1e-5 < np.linalg.norm(seen[:3, 3] - hand_pos) < 0.008
    # The object's pose in the body frame is known to the software: the nominal geometry.
    pos, _ = oracle.marker_pose("object")
    assert np.linalg.norm(object_marker_in_body(0.0)[:3, 3] - pos) < 2e-3
