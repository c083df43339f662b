"""Marker detection and pose on synthetic camera images with a known marker pose."""

import cv2
import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError
from bodyimage.transforms import intrinsics_from_fovy
from bodyimage.vision.detection import MarkerDetector

W, H = 640, 480
K = intrinsics_from_fovy(np.radians(60), W, H)
DICT = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


# A marker facing the camera: its z axis points back at the camera (camera z forward, y down).
FACING = rot_x(np.pi)


def draw_marker(rot, t, marker_id=1, size=0.045, canvas=None, supersample=4):
    """Project a printed marker (with a white quiet zone) into a grey image, anti-aliased.

    Drawn at ``supersample`` times the resolution and area-averaged down, as a camera's pixels
    integrate light; pixel centres sit at integer coordinates at both scales.
    """
    px = 240
    border = px // 6  # quiet zone of 1/6 of the marker side on each side
    tex = np.full((px + 2 * border, px + 2 * border), 255, np.uint8)
    tex[border:-border, border:-border] = cv2.aruco.generateImageMarker(DICT, marker_id, px)
    ss = supersample
    k_hi = K.copy()
    k_hi[:2] *= ss
    k_hi[:2, 2] += (ss - 1) / 2
    s = size / 2 * (px + 2 * border) / px
    obj = np.array([[-s, s, 0], [s, s, 0], [s, -s, 0], [-s, -s, 0]], float)
    img_pts, _ = cv2.projectPoints(obj, cv2.Rodrigues(rot)[0], t, k_hi, None)
    n = tex.shape[0]
    src = np.array([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]], np.float32)
    hmat = cv2.getPerspectiveTransform(src, img_pts.reshape(4, 2).astype(np.float32))
    size_hi = (W * ss, H * ss)
    warped = cv2.warpPerspective(tex, hmat, size_hi, flags=cv2.INTER_LINEAR, borderValue=0)
    mask = cv2.warpPerspective(np.full_like(tex, 255), hmat, size_hi, borderValue=0)
    hi = (
        np.full((H * ss, W * ss), 90, np.uint8)
        if canvas is None
        else cv2.resize(canvas, size_hi, interpolation=cv2.INTER_NEAREST)
    )
    hi = np.where(mask > 128, warped, hi).astype(np.uint8)
    return cv2.resize(hi, (W, H), interpolation=cv2.INTER_AREA)


def angle(a, b):
    return np.degrees(np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1, 1)))


@pytest.fixture()
def detector():
    return MarkerDetector(K, {0: 0.07, 1: 0.045, 2: 0.045})


@pytest.mark.parametrize("tilt_deg", [20, 35, 50])
def test_pose_of_a_tilted_marker(detector, tilt_deg):
    rot = rot_y(np.radians(tilt_deg)) @ FACING
    t = np.array([0.05, 0.03, 0.45])
    det = detector.detect(draw_marker(rot, t))
    obs = det.observations[1]
    # A 4.5 cm marker at 0.45 m is ~40 px wide at 640x480: sub-0.2 px corners give ~1 deg.
    assert np.linalg.norm(obs.translation - t) < 2e-3
    assert angle(obs.rotation, rot) < 1.5
    assert obs.reprojection_px < 0.5
    assert obs.viewing_angle == pytest.approx(
        np.arccos(-rot[:, 2] @ t / np.linalg.norm(t)), abs=np.radians(1.5)
    )


def test_missing_marker_has_a_reason(detector):
    det = detector.detect(draw_marker(rot_y(0.4) @ FACING, np.array([0, 0, 0.45]), marker_id=1))
    assert 2 not in det.observations
    assert det.reason(2) == "marker 2 not seen"
    assert det.reason(1) is None


def test_occluded_marker_gives_no_pose(detector):
    img = draw_marker(rot_y(0.4) @ FACING, np.array([0, 0, 0.45]))
    img[:, 300:] = 30  # a forearm covering half of the marker
    det = detector.detect(img)
    assert 1 not in det.observations
    assert det.reason(1)


def test_grazing_angle_is_rejected(detector):
    rot = rot_y(np.radians(78)) @ FACING
    det = detector.detect(draw_marker(rot, np.array([0, 0, 0.35]), size=0.07, marker_id=0))
    assert 0 not in det.observations
    # Foreshortened to a sliver: refused at the angle check, or before it when its thin border
    # leaves no edge to fit, or not found at all.
    assert any(w in det.reason(0) for w in ("grazing", "edges could not be located", "not seen"))


def test_noise_gives_no_wrong_pose(detector):
    rot = rot_y(np.radians(30)) @ FACING
    t = np.array([0.0, 0.0, 0.45])
    rng = np.random.default_rng(0)
    img = draw_marker(rot, t).astype(float) + rng.normal(0, 60, (H, W))
    det = detector.detect(np.clip(img, 0, 255).astype(np.uint8))
    if 1 in det.observations:  # if it passes, it must be right
        obs = det.observations[1]
        assert np.linalg.norm(obs.translation - t) < 5e-3 and angle(obs.rotation, rot) < 3
    else:
        assert det.reason(1)
    pure_noise = rng.integers(0, 256, (H, W), dtype=np.uint8)
    assert detector.detect(pure_noise).observations == {}


def test_frontal_ambiguity_is_resolved_or_reported(detector):
    """Nearly frontal and small: the two planar solutions are close in error."""
    rot = rot_y(np.radians(8)) @ FACING
    t = np.array([0.0, 0.0, 0.6])
    img = cv2.GaussianBlur(draw_marker(rot, t), (3, 3), 0.8)
    det = detector.detect(img)
    if 1 in det.observations:
        assert angle(det.observations[1].rotation, rot) < 3.0
    with_prior = detector.detect(img, priors={1: rot})
    assert 1 in with_prior.observations
    assert angle(with_prior.observations[1].rotation, rot) < 3.0


def test_bad_inputs(detector):
    with pytest.raises(InvalidInputError, match="uint8"):
        detector.detect(np.zeros((4, 4), float))
    for shape in ((0, 0, 3), (480, 0), (4, 640, 3), (480, 640, 4), (480, 640, 3, 1)):
        with pytest.raises(InvalidInputError, match=r"got dtype uint8, shape \(" + str(shape[0])):
            detector.detect(np.zeros(shape, np.uint8))


def test_a_one_channel_image_is_grey(detector):
    img = draw_marker(FACING, np.array([0.0, 0.0, 0.5]))
    grey = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    flat = detector.detect(grey)
    assert 1 in flat.observations
    one = detector.detect(grey[:, :, None])
    assert np.array_equal(one.observations[1].corners, flat.observations[1].corners)
    with pytest.raises(InvalidInputError, match="3x3"):
        MarkerDetector(np.eye(2), {1: 0.05})
    with pytest.raises(InvalidInputError, match="non-positive size"):
        MarkerDetector(K, {1: 0.0})


def _three_markers(shift_px):
    """The object marker (id 0) and two hand markers, each ``shift_px[k]`` px (x) off its place."""
    img = None
    places = ((0, 0.07, -0.09, 0.0), (1, 0.045, 0.0, 0.05), (2, 0.045, 0.1, -0.03))
    for (mid, size, x, y), dx in zip(places, shift_px, strict=True):
        t = np.array([x + dx * 0.45 / K[0, 0], y, 0.45])
        img = draw_marker(rot_y(0.45) @ FACING, t, marker_id=mid, size=size, canvas=img)
    return img


def test_tracking_finds_what_the_whole_image_search_finds_bit_for_bit():
    """Searching only windows around the last frame's markers gives the same corners and poses
    as searching the whole image, and falls back to the whole image when a marker jumped out
    of its window."""
    tracked = MarkerDetector(K, {0: 0.07, 1: 0.045, 2: 0.045})
    whole = MarkerDetector(K, {0: 0.07, 1: 0.045, 2: 0.045}, track=False)
    frames = [(0, 0, 0), (1.5, -2, 3), (3, -4, 6), (3, 60, 6), (4.5, 61, 8)]
    for shift in frames:
        img = _three_markers(shift)
        a, b = tracked.detect(img), whole.detect(img)
        assert set(a.observations) == set(b.observations) == {0, 1, 2}, shift
        for mid, obs in b.observations.items():
            got = a.observations[mid]
            assert np.array_equal(got.corners, obs.corners), (shift, mid)
            assert np.array_equal(got.rotation, obs.rotation)
            assert np.array_equal(got.translation, obs.translation)
    # Frame 1 and the 60 px jump of marker 1 searched the whole image; the other three only
    # the windows.
    assert tracked.searches == {"windows": 3, "whole": 2}
    assert whole.searches == {"windows": 0, "whole": len(frames)}
