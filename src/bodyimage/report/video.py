"""MP4 video of rendered frames (OpenCV's writer), finished atomically."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from bodyimage.exceptions import BodyImageError


class VideoRecorder:
    """Append RGB frames and write an MP4 (``mp4v``) on :meth:`close`.

    The file is written under a temporary name and renamed when complete, so an interrupted run
    never leaves a truncated video under the final name.

    Args:
        path: the .mp4 file.
        fps: frames per second.
        size: (width, height) in px.
    """

    def __init__(self, path: str | Path, fps: float, size: tuple[int, int]):
        import cv2

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.stem}.partial.mp4")
        self.size = size
        self._writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
        if not self._writer.isOpened():
            raise BodyImageError(f"Could not open a video writer for {self.path}")
        self.frames = 0

    def add(self, rgb: np.ndarray) -> None:
        """Append one RGB uint8 frame of the recorder's size."""
        if rgb.shape[:2] != (self.size[1], self.size[0]):
            raise BodyImageError(f"Frame of shape {rgb.shape} does not match size {self.size}.")
        self._writer.write(np.ascontiguousarray(rgb[:, :, ::-1]))
        self.frames += 1

    def close(self) -> Path:
        """Finish the file and move it to its final name."""
        self._writer.release()
        os.replace(self._tmp, self.path)
        return self.path

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self._writer.release()
            self._tmp.unlink(missing_ok=True)
