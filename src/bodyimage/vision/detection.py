"""ArUco detection and per-marker pose in the camera frame, with quality checks.

Camera frame: OpenCV's (x right, y down, z forward along the optical axis), metres. Marker frame:
origin at the marker centre, x toward the marker image's right edge, y toward its top edge, z out
of the printed face toward the viewer (OpenCV's ``SOLVEPNP_IPPE_SQUARE`` convention).

A marker gives no pose, with a reason, when it is not seen, is too small in the image, seen at a
grazing angle, its pose is ambiguous (the two planar solutions fit about equally well), or the
best solution reprojects badly (blur, noise, partial occlusion).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.markers import DICTIONARY_ID
from bodyimage.transforms import rotation_angle

#: Smallest image side the detector takes, px: an ArUco marker needs a few pixels per cell.
MIN_IMAGE_SIDE = 8

#: Fixed part of a tracked marker's search window beyond its last bounding box, px (on top of
#: a quarter of its side): the adaptive threshold's 15 px neighbourhood, the detector's 3 px
#: border and a few pixels of motion.
WINDOW_MARGIN_PX = 16

#: Half-length of the first corner-refinement pass's edge profiles, and the largest corner
#: shift it accepts, px.
REFINE_REACH_PX = 8.0
REFINE_SHIFT_PX = 8.0


@dataclass(frozen=True)
class DetectionLimits:
    """Acceptance thresholds of a marker pose.

    Attributes:
        max_reprojection_px: RMS corner reprojection error of the chosen solution (px). Sub-pixel
            corners of a sharp marker fit to ~0.1 px; 1 px means a corner is off.
        min_ambiguity_ratio: ratio of the second solution's reprojection error to the first's
            above which the best solution is taken as it is. Below it the two IPPE solutions are
            hard to tell apart (the planar-pose ambiguity): they are accepted only if they agree to
            ``ambiguity_tolerance``, or if a prior orientation picks one clearly.
        ambiguity_tolerance: orientation difference (rad) below which two ambiguous solutions
            are the same pose for our purposes.
        max_viewing_angle: largest angle between the marker normal and the line of sight (rad); at
            grazing angles the corners crowd together and the orientation is unreliable.
        min_side_px: smallest accepted length of the marker's longest side in the image (px).
    """

    max_reprojection_px: float = 1.0
    min_ambiguity_ratio: float = 4.0
    ambiguity_tolerance: float = np.radians(0.5)
    max_viewing_angle: float = np.radians(70.0)
    min_side_px: float = 24.0


@dataclass(frozen=True)
class MarkerObservation:
    """Pose of one marker in the camera frame.

    Attributes:
        marker_id: ArUco id.
        corners: image corners (4, 2) in px, OpenCV order (top-left, top-right, bottom-right,
            bottom-left of the marker image).
        rotation: camera ← marker rotation (3, 3).
        translation: marker centre in the camera frame (3,), m.
        reprojection_px: RMS reprojection error of the chosen solution (px).
        ambiguity_ratio: second-best / best reprojection error of the two planar solutions.
        viewing_angle: angle between the marker normal and the line of sight (rad).
    """

    marker_id: int
    corners: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    reprojection_px: float
    ambiguity_ratio: float
    viewing_angle: float

    def transform(self) -> np.ndarray:
        """Homogeneous camera ← marker transform (4, 4)."""
        t = np.eye(4)
        t[:3, :3] = self.rotation
        t[:3, 3] = self.translation
        return t


@dataclass
class Detections:
    """What one image gave: accepted marker poses and, for the rest, why not."""

    observations: dict[int, MarkerObservation] = field(default_factory=dict)
    rejected: dict[int, str] = field(default_factory=dict)

    def reason(self, marker_id: int) -> str | None:
        """Why ``marker_id`` has no pose (None if it has one)."""
        if marker_id in self.observations:
            return None
        return self.rejected.get(marker_id, f"marker {marker_id} not seen")


class MarkerDetector:
    """ArUco detection (OpenCV ``ArucoDetector``) and pose (``solvePnP``, IPPE square).

    Args:
        intrinsics: camera matrix (3, 3) in px.
        marker_sizes: printed side length (m) of every marker id to estimate.
        dictionary: OpenCV predefined ArUco dictionary id.
        limits: acceptance thresholds.
        track: search the next image only in windows around where the last image showed every
            marker of ``marker_sizes`` (see :meth:`detect`); False: always the whole image.
    """

    def __init__(
        self,
        intrinsics: np.ndarray,
        marker_sizes: Mapping[int, float],
        dictionary: int = DICTIONARY_ID,
        limits: DetectionLimits | None = None,
        track: bool = True,
    ):
        k = np.asarray(intrinsics, dtype=float)
        if k.shape != (3, 3):
            raise InvalidInputError(f"Camera intrinsics must be 3x3; got shape {k.shape}.")
        for mid, size in marker_sizes.items():
            if not size > 0:
                raise InvalidInputError(f"Marker {mid} has a non-positive size {size!r} m.")
        self.intrinsics = k
        self.marker_sizes = dict(marker_sizes)
        self.limits = limits or DetectionLimits()
        params = cv2.aruco.DetectorParameters()
        # Corners are refined below by fitting lines to the four outer edges (~0.1 px), several
        # times more accurate than OpenCV's corner refiners on small markers.
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE
        # Speed: one adaptive-threshold pass (window 15 px) instead of three; a threshold 15 grey
        # levels below the local mean (default 7), which printed black-on-white markers pass
        # easily but weak texture edges do not; and no candidate shorter than a marker we would
        # accept anyway: ~0.9 ms instead of ~6 ms at 640x480, the same markers found. (ArUco 3's
        # downscaled search is fast too, but lost markers in our tests.)
        params.adaptiveThreshWinSizeMin = 15
        params.adaptiveThreshWinSizeMax = 15
        params.adaptiveThreshConstant = 15
        params.minMarkerPerimeterRate = 0.8 * 4 * self.limits.min_side_px / 1280.0
        self._detector = cv2.aruco.ArucoDetector(
            cv2.aruco.getPredefinedDictionary(dictionary), params
        )
        self.track = bool(track)
        self._last: dict[int, np.ndarray] = {}  # corners (4, 2) px of the last image's markers
        self.searches = {"windows": 0, "whole": 0}  # images searched each way (speed reports)

    def detect(
        self, image: np.ndarray, priors: Mapping[int, np.ndarray] | None = None
    ) -> Detections:
        """Find the known markers in an RGB (H, W, 3) or grey (H, W) or (H, W, 1) uint8 image.

        Args:
            image: the camera image.
            priors: optional expected camera ← marker rotation per marker id, used only to
                resolve the planar-pose ambiguity (it must be within 45° of one solution and at
                least twice as far from the other).

        Where to search: when the last image showed every known marker (and ``track``), only a
        window around each of them (:func:`search_window`) is searched, for that marker; if one
        is not found in its window, the whole image is searched instead. A marker found in its
        window has the corners the whole-image search finds, bit for bit (the window's margin
        covers the detector's thresholding and edges, and the corner refinement reads the same
        pixels), so tracking changes the time, not the result; the one exception is a second,
        false copy of a marker outside its window, which only the whole-image search sees.
        """
        img = np.asarray(image)
        if img.ndim == 3 and img.shape[2] == 1:
            img = img[:, :, 0]
        if (
            img.dtype != np.uint8
            or img.ndim not in (2, 3)
            or (img.ndim == 3 and img.shape[2] != 3)
            or min(img.shape[:2], default=0) < MIN_IMAGE_SIDE
        ):
            raise InvalidInputError(
                "Expected a uint8 grey (H, W) or RGB (H, W, 3) image at least "
                f"{MIN_IMAGE_SIDE} px on a side; got dtype {img.dtype}, shape {np.shape(image)}."
            )
        grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
        seen = self._search_windows(grey) if self.track else None
        if seen is None:
            seen = self._search(grey)
            self.searches["whole"] += 1
        else:
            self.searches["windows"] += 1
        out = Detections()
        self._last = {mid: found[0] for mid, found in seen.items() if mid in self.marker_sizes}
        if not seen:
            return out
        wanted = []
        for mid, found in seen.items():
            if mid not in self.marker_sizes:
                continue
            if len(found) > 1:
                out.rejected[mid] = f"marker {mid} seen {len(found)} times (a false detection)"
                continue
            wanted.append(mid)
        refined = self._refine(grey, [seen[mid][0] for mid in wanted])
        for mid, corners_px in zip(wanted, refined, strict=True):
            if corners_px is None:
                out.rejected[mid] = f"marker {mid}: its edges could not be located (blur, noise)"
                continue
            result = self._pose(mid, corners_px, (priors or {}).get(mid))
            if isinstance(result, str):
                out.rejected[mid] = result
            else:
                out.observations[mid] = result
        return out

    def _search(self, grey: np.ndarray) -> dict[int, list[np.ndarray]]:
        """Every marker the ArUco detector finds in ``grey``: id → its corners (4, 2) in px,
        one entry per time it was found."""
        corners, ids, _ = self._detector.detectMarkers(grey)
        seen: dict[int, list[np.ndarray]] = {}
        if ids is not None:
            for c, i in zip(corners, ids.ravel(), strict=True):
                seen.setdefault(int(i), []).append(c.reshape(4, 2).astype(float))
        return seen

    def _search_windows(self, grey: np.ndarray) -> dict[int, list[np.ndarray]] | None:
        """The markers found in the windows around the last image's markers; None when the
        whole image must be searched (a known marker was missing last time or now)."""
        if set(self._last) != set(self.marker_sizes):
            return None
        seen = {}
        for mid, last in self._last.items():
            x0, y0, x1, y1 = search_window(last, grey.shape)
            found = self._search(grey[y0:y1, x0:x1]).get(mid)
            if found is None:
                return None
            seen[mid] = [c + np.array([x0, y0], dtype=float) for c in found]
        return seen

    @staticmethod
    def _refine(grey: np.ndarray, corners: list[np.ndarray]) -> list[np.ndarray | None]:
        """Sub-pixel corners of the markers (:func:`refine_corners_many`, two passes), from the
        image region the refinement reads, converted to float once."""
        if not corners:
            return []
        # The second pass starts up to the first pass's shift away and reaches less far; one
        # more pixel for bilinear interpolation and one for rounding.
        pad = REFINE_SHIFT_PX + REFINE_REACH_PX + 2
        x0, y0, x1, y1 = _bounds(np.concatenate(corners).tolist(), pad, grey.shape)
        region = grey[y0:y1, x0:x1].astype(np.float32)
        # Two passes: the detector's corners can be a pixel or two off; the first pass with long
        # profiles finds the edges, the second with short ones fits them precisely.
        coarse = refine_corners_many(
            region, corners, max_reach=REFINE_REACH_PX, max_shift=REFINE_SHIFT_PX, origin=(x0, y0)
        )
        refined: list[np.ndarray | None] = [None] * len(corners)
        ok = [k for k, cc in enumerate(coarse) if cc is not None]
        fine = refine_corners_many(region, [coarse[k] for k in ok], origin=(x0, y0))
        for k, corners_px in zip(ok, fine, strict=True):
            refined[k] = corners_px
        return refined

    def _pose(
        self, mid: int, corners: np.ndarray, prior: np.ndarray | None
    ) -> MarkerObservation | str:
        lim = self.limits
        sides = np.linalg.norm(corners - corners[[3, 0, 1, 2]], axis=1)
        if sides.max() < lim.min_side_px:  # far away; foreshortening is the grazing test's job
            return f"marker {mid} too small in the image ({sides.max():.1f} px side)"
        s = 0.5 * self.marker_sizes[mid]
        obj = np.array([[-s, s, 0.0], [s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0]])
        n, rvecs, tvecs, errors = cv2.solvePnPGeneric(
            obj, corners, self.intrinsics, None, flags=cv2.SOLVEPNP_IPPE_SQUARE
        )
        if n == 0:
            return f"marker {mid}: no pose solution"
        errors = np.asarray(errors, dtype=float).ravel()
        rots = [cv2.Rodrigues(r)[0] for r in rvecs]
        order = np.argsort(errors)
        best = int(order[0])
        ratio = float(errors[order[1]] / max(errors[best], 1e-9)) if n > 1 else np.inf
        if ratio < lim.min_ambiguity_ratio:
            other = int(order[1])
            if rotation_angle(rots[best], rots[other]) > lim.ambiguity_tolerance:
                if prior is None:
                    return f"marker {mid} pose ambiguous (two solutions {ratio:.1f}x apart)"
                d_best, d_other = (rotation_angle(prior, rots[k]) for k in (best, other))
                if d_other < d_best:
                    best, other, d_best, d_other = other, best, d_other, d_best
                if d_best > np.radians(45.0) or d_other < 2.0 * d_best:
                    return f"marker {mid} pose ambiguous and the prior does not decide it"
        err = float(errors[best])
        rot = rots[best]
        t = np.asarray(tvecs[best], dtype=float).ravel()
        view = float(np.arccos(np.clip(-rot[:, 2] @ (t / np.linalg.norm(t)), -1.0, 1.0)))
        if view > lim.max_viewing_angle:
            return f"marker {mid} seen at a grazing angle ({np.degrees(view):.0f} deg)"
        if err > lim.max_reprojection_px:
            return f"marker {mid} reprojects badly ({err:.2f} px): blurred, noisy or occluded"
        return MarkerObservation(mid, corners, rot, t, err, ratio, view)


def search_window(corners: np.ndarray, shape: tuple[int, ...]) -> tuple[int, int, int, int]:
    """The image window ``(x0, y0, x1, y1)`` (px, end exclusive, within ``shape``) searched for
    a marker last seen at ``corners`` (4, 2): its bounding box grown by a quarter of its longest
    side plus :data:`WINDOW_MARGIN_PX`, for the marker's motion between frames and the
    detector's neighbourhood."""
    pts = corners.tolist()  # four points: plain floats are cheaper than NumPy here
    side = max(math.dist(pts[k], pts[k - 1]) for k in range(4))
    return _bounds(pts, 0.25 * side + WINDOW_MARGIN_PX, shape)


def _bounds(points: list, pad: float, shape: tuple[int, ...]) -> tuple[int, int, int, int]:
    """Integer box (x0, y0, x1, y1) around ``points`` ((x, y) pairs, px), ``pad`` px wider on
    every side, clipped to an image of ``shape`` (H, W, ...)."""
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    height, width = shape[:2]
    return (
        max(math.floor(min(xs) - pad), 0),
        max(math.floor(min(ys) - pad), 0),
        min(math.ceil(max(xs) + pad) + 1, width),
        min(math.ceil(max(ys) + pad) + 1, height),
    )


#: Positions along an edge profile, in units of its half-length.
_PROFILE_STEPS = np.linspace(-1.0, 1.0, 21)


@functools.cache
def _edge_positions(samples: int) -> np.ndarray:
    """Where the profiles cross an edge, as fractions of the edge from its first corner."""
    positions = np.linspace(0.12, 0.88, samples)
    positions.flags.writeable = False
    return positions


def refine_corners_many(
    grey: np.ndarray,
    corners: list[np.ndarray],
    samples: int = 24,
    max_reach: float = 4.0,
    max_shift: float = 3.0,
    origin: tuple[int, int] = (0, 0),
) -> list[np.ndarray | None]:
    """Sub-pixel corners from lines fitted to each marker's four outer edges.

    Along each edge, the dark-to-bright step (black border to white quiet zone) is located at
    its half-intensity crossing on short profiles normal to the edge; a line is fitted through
    those points (total least squares) and adjacent lines are intersected. Every edge of every
    marker is sampled in one ``cv2.remap`` call. A marker whose edges show no clear step, or
    whose refined corners leave the given ones by more than ``max_shift`` px, gives None.

    Args:
        grey: the image (uint8 or float32).
        corners: per marker, (4, 2) image corners in ArUco's order.
        samples: profiles per edge.
        max_reach: half-length of each profile, px (also capped at 0.7 of a marker cell, so a
            profile stays inside the black border).
        max_shift: largest accepted corner change, px.
        origin: the image pixel (x, y) of ``grey``'s first pixel when ``grey`` is a region of
            the image the corners are in: the profiles are sampled at the same image points.
    """
    if not corners:
        return []
    c = np.asarray(corners, dtype=float).reshape(-1, 4, 2)  # (M, 4, 2)
    m = len(c)
    base, n, reach, maps = _edge_profiles(c, samples, max_reach)
    if origin != (0, 0):  # exact in float32: an integer off a coordinate below 2^24
        maps[0] -= np.float32(origin[0])
        maps[1] -= np.float32(origin[1])
    g = grey if grey.dtype == np.float32 else grey.astype(np.float32)
    prof = cv2.remap(g, maps[0], maps[1], cv2.INTER_LINEAR)  # float32; exact in float64
    u, good = _step_crossings(prof)
    u = u.reshape(m, 4, samples) * reach[:, None, None]
    edge = base + u[..., None] * n[:, :, None, :]  # (M, 4, S, 2)
    mean, direction, count = _fit_edge_lines(edge, good.reshape(m, 4, samples))
    out = _intersect_edges(mean, direction)
    bad = (count < 6).any(axis=1) | ~np.isfinite(out).all(axis=(1, 2))
    with np.errstate(invalid="ignore"):  # a NaN corner is bad already
        bad |= np.abs(out - c).max(axis=(1, 2)) > max_shift
    return [None if bad[k] else out[k] for k in range(m)]


def _edge_profiles(
    c: np.ndarray, samples: int, max_reach: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[np.ndarray]]:
    """Where :func:`refine_corners_many` samples the edges of markers with corners ``c``
    (M, 4, 2), px: the profiles' centres on each edge ``base`` (M, 4, S, 2), the edges' outward
    normals ``n`` (M, 4, 2), each marker's profile half-length ``reach`` (M,) and the profile
    points as ``cv2.remap`` maps, x and y (M·4·S, K) in float32."""
    nxt = [1, 2, 3, 0]
    a, b = c, c[:, nxt]  # edge i runs from corner i to corner i+1
    ab = b - a
    length = np.linalg.norm(ab, axis=2)  # (M, 4)
    side = length.mean(axis=1)  # (M,)
    reach = np.clip(side / 6.0 * 0.7, 1.0, max_reach)  # stay inside the one-cell black border
    steps = _PROFILE_STEPS
    d = ab / length[..., None]
    n = np.stack([-d[..., 1], d[..., 0]], axis=2)
    outward = np.sign(np.einsum("mij,mij->mi", n, a - c.mean(axis=1, keepdims=True)))
    n = n * outward[..., None]  # outward normal: dark inside, bright outside
    ts = _edge_positions(samples)
    base = a[:, :, None, :] + ts[None, None, :, None] * ab[:, :, None, :]  # (M,4,S,2)
    off = steps[None, :] * reach[:, None]  # (M, K) offsets in px
    # Profile points base + off · n, (M·4·S, K) per image axis, in float32 for cv2.remap.
    off_n = off[:, None, :, None] * n[:, :, None, :]  # (M, 4, K, 2)
    maps = [
        (base[..., axis][..., None] + off_n[..., axis][:, :, None, :])
        .reshape(-1, len(steps))
        .astype(np.float32)
        for axis in (0, 1)
    ]
    return base, n, reach, maps


def _step_crossings(prof: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each profile's (rows of ``prof``, sampled at :data:`_PROFILE_STEPS`) first crossing of
    its half intensity, in units of the profile's half-length along the outward normal, and
    whether the profile shows a clear step (more than 30 grey levels, not already bright at
    its start)."""
    steps = _PROFILE_STEPS
    lo, hi = prof.min(axis=1).astype(float), prof.max(axis=1).astype(float)
    half = 0.5 * (lo + hi)
    j = np.argmax(prof >= half[:, None], axis=1)  # first sample at or above half
    good = ((hi - lo) > 30.0) & (j > 0)
    jj = np.maximum(j, 1)
    rows = np.arange(len(prof))
    f0, f1 = prof[rows, jj - 1].astype(float), prof[rows, jj].astype(float)
    frac = (half - f0) / np.maximum(f1 - f0, 1e-9)
    return steps[jj - 1] + frac * (steps[jj] - steps[jj - 1]), good


def _fit_edge_lines(
    edge: np.ndarray, good: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Total-least-squares lines through each edge's points ``edge`` (M, 4, S, 2), px, those
    with ``good`` (M, 4, S) only: a point on each line (the points' mean, (M, 4, 2)), its unit
    direction (M, 4, 2) and the number of points it was fitted to (M, 4)."""
    w = good.astype(float)
    count = w.sum(axis=2)  # (M, 4)
    mean = (edge * w[..., None]).sum(axis=2) / np.maximum(count, 1)[..., None]
    dev = (edge - mean[:, :, None, :]) * w[..., None]
    sxx = (dev[..., 0] ** 2).sum(axis=2)
    syy = (dev[..., 1] ** 2).sum(axis=2)
    sxy = (dev[..., 0] * dev[..., 1]).sum(axis=2)
    angle = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # principal direction of each edge's points
    direction = np.stack([np.cos(angle), np.sin(angle)], axis=2)  # (M, 4, 2)
    return mean, direction, count


def _intersect_edges(mean: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """The corners (M, 4, 2), px: corner i where the line of edge i-1 meets that of edge i
    (lines through ``mean`` along ``direction``, (M, 4, 2)); NaN where they are parallel."""
    prv = [3, 0, 1, 2]
    p1, d1 = mean[:, prv], direction[:, prv]
    p2, d2 = mean, direction
    det = d1[..., 0] * (-d2[..., 1]) - d1[..., 1] * (-d2[..., 0])
    r = p2 - p1
    s1 = (r[..., 0] * (-d2[..., 1]) - r[..., 1] * (-d2[..., 0])) / np.where(
        np.abs(det) < 1e-6, np.nan, det
    )
    return p1 + s1[..., None] * d1
