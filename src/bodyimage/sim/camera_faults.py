"""Faulty head-camera frames, for fault-injection experiments (``learn --corrupt-frames P``).

A real head camera now and then delivers a frame that is wrong in a way that vision's own checks
may not notice: the image shifted by a few tens of pixels (a rolling-shutter or transfer glitch,
a loose lens mount), zoomed by a few percent (autofocus breathing), a marker partly covered (a
cable, the other hand), a marker read as another id (another printed marker in view, a decoding
error), motion blur (the head or the hand moving during the exposure) or sensor noise (low light,
gain). :class:`FrameCorruptor` draws one of those for a share ``P`` of the frames, seeded, and
applies it to the RGB image *before* the robot's software sees it.

Magnitudes (each uniform in its range): shift 10–40 px in a random direction; zoom ±3–8 %
about the image centre; occlusion of 30–60 % of a marker's side over one of its corners, in a
random flat colour; a marker's pattern replaced by another id's (one of the dictionary's ids,
the robot's own among them); linear motion blur of 7–21 px at a random angle; Gaussian noise of
8–20 grey levels. Where a fault needs a marker, the corruptor finds the markers itself with
OpenCV's ArUco detector (the simulator's side of the boundary: this is the camera, not vision);
with no marker in view it falls back to sensor noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.markers import MARKER_CELLS, dictionary

#: The kinds of fault, drawn with equal probability.
FAULT_KINDS = ("shift", "zoom", "occlusion", "swapped_id", "motion_blur", "noise")

SHIFT_PX = (10.0, 40.0)
ZOOM = (0.03, 0.08)
OCCLUDED_SIDE = (0.3, 0.6)
BLUR_PX = (7, 21)
NOISE_GREY = (8.0, 20.0)
#: Ids a swapped marker can show: the first ten of DICT_4X4_50 (the robot's 0-2 among them).
SWAP_IDS = 10


@dataclass(frozen=True)
class Fault:
    """One fault applied to a frame: its kind and the drawn magnitude (px, share or grey
    levels, per kind), and the marker it hit (None for whole-image faults)."""

    kind: str
    magnitude: float
    marker_id: int | None = None


def check_share(share: float) -> float:
    """A share of corrupted frames, 0 to 1, or a clear error."""
    s = float(share)
    if not 0.0 <= s <= 1.0:
        raise InvalidInputError(f"The share of corrupted frames must be in [0, 1]; got {share!r}.")
    return s


class FrameCorruptor:
    """Corrupts a share of the head camera's frames with one seeded fault each.

    Args:
        share: probability that a frame is corrupted (0: never).
        rng: the fault stream (its state belongs in a checkpoint: ``rng.bit_generator.state``).
    """

    def __init__(self, share: float, rng: np.random.Generator):
        self.share = check_share(share)
        self.rng = rng
        self._detector = cv2.aruco.ArucoDetector(dictionary(), cv2.aruco.DetectorParameters())

    def __call__(self, image: np.ndarray) -> tuple[np.ndarray, Fault | None]:
        """The frame as the software receives it, and the fault (None: the frame is clean).

        One uniform draw decides whether the frame is corrupted, whatever ``share`` is, so two
        runs with different shares see the same faults on the same frames where both corrupt.
        """
        rng = self.rng
        if rng.random() >= self.share:
            return image, None
        kind = FAULT_KINDS[int(rng.integers(len(FAULT_KINDS)))]
        return getattr(self, f"_{kind}")(image, rng)

    # ------------------------------------------------------------------ whole-image faults
    def _shift(self, image, rng) -> tuple[np.ndarray, Fault]:
        size = rng.uniform(*SHIFT_PX)
        angle = rng.uniform(0.0, 2.0 * np.pi)
        warp = np.array([[1.0, 0.0, size * np.cos(angle)], [0.0, 1.0, size * np.sin(angle)]])
        return _affine(image, warp), Fault("shift", float(size))

    def _zoom(self, image, rng) -> tuple[np.ndarray, Fault]:
        change = rng.uniform(*ZOOM) * (1.0 if rng.random() < 0.5 else -1.0)
        h, w = image.shape[:2]
        warp = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), 0.0, 1.0 + change)
        return _affine(image, warp), Fault("zoom", float(change))

    def _motion_blur(self, image, rng) -> tuple[np.ndarray, Fault]:
        length = int(rng.integers(BLUR_PX[0], BLUR_PX[1] + 1))
        angle = rng.uniform(0.0, 180.0)
        kernel = np.zeros((length, length), np.float32)
        kernel[length // 2, :] = 1.0
        centre = ((length - 1) / 2.0, (length - 1) / 2.0)
        kernel = cv2.warpAffine(kernel, cv2.getRotationMatrix2D(centre, angle, 1.0), kernel.shape)
        kernel /= kernel.sum()
        return cv2.filter2D(image, -1, kernel), Fault("motion_blur", float(length))

    def _noise(self, image, rng) -> tuple[np.ndarray, Fault]:
        sigma = rng.uniform(*NOISE_GREY)
        noisy = image.astype(np.float32) + rng.normal(0.0, sigma, image.shape).astype(np.float32)
        return np.clip(np.rint(noisy), 0, 255).astype(np.uint8), Fault("noise", float(sigma))

    # ------------------------------------------------------------------ faults on a marker
    def _markers(self, image) -> list[tuple[int, np.ndarray]]:
        grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        corners, ids, _ = self._detector.detectMarkers(grey)
        if ids is None:
            return []
        found = zip(ids.ravel(), corners, strict=True)
        return sorted((int(i), c.reshape(4, 2).astype(np.float32)) for i, c in found)

    def _occlusion(self, image, rng) -> tuple[np.ndarray, Fault]:
        markers = self._markers(image)
        if not markers:
            return self._noise(image, rng)
        mid, quad = markers[int(rng.integers(len(markers)))]
        share = rng.uniform(*OCCLUDED_SIDE)
        corner = quad[int(rng.integers(4))]
        centre = quad.mean(axis=0)
        side = float(np.linalg.norm(quad[1] - quad[0]))
        # A square occluder of share × the marker's side, centred on the segment from the corner
        # toward the centre: it covers the corner and a share of the two edges that meet there.
        half = 0.5 * share * side
        toward = (centre - corner) / max(float(np.linalg.norm(centre - corner)), 1e-6)
        c = corner + toward * (0.7 * half)
        top_left = np.floor(c - half).astype(int)
        bottom_right = np.ceil(c + half).astype(int)
        colour = tuple(int(v) for v in rng.integers(0, 256, 3))
        out = image.copy()
        cv2.rectangle(out, tuple(top_left), tuple(bottom_right), colour, thickness=-1)
        return out, Fault("occlusion", float(share), mid)

    def _swapped_id(self, image, rng) -> tuple[np.ndarray, Fault]:
        markers = self._markers(image)
        if not markers:
            return self._noise(image, rng)
        mid, quad = markers[int(rng.integers(len(markers)))]
        other = int(rng.integers(SWAP_IDS - 1))
        other += other >= mid  # any id but its own
        cell = 16
        pattern = cv2.aruco.generateImageMarker(dictionary(), other, MARKER_CELLS * cell)
        src = np.array(
            [[0, 0], [MARKER_CELLS * cell, 0], [MARKER_CELLS * cell] * 2, [0, MARKER_CELLS * cell]],
            np.float32,
        )
        h, w = image.shape[:2]
        warp = cv2.getPerspectiveTransform(src, quad)
        patch = cv2.warpPerspective(pattern, warp, (w, h), flags=cv2.INTER_LINEAR)
        mask = cv2.warpPerspective(np.full_like(pattern, 255), warp, (w, h))
        out = image.copy()
        inside = mask > 127
        out[inside] = patch[inside][:, None]
        return out, Fault("swapped_id", float(other), mid)


def _affine(image: np.ndarray, warp: np.ndarray) -> np.ndarray:
    h, w = image.shape[:2]
    return cv2.warpAffine(
        image, warp, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
