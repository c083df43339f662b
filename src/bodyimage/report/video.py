"""MP4 video (H.264, plays in every browser) of rendered frames, with an on-screen caption,
finished atomically. Encoded by the ffmpeg that the ``imageio-ffmpeg`` package ships."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bodyimage.exceptions import BodyImageError, InvalidInputError
from bodyimage.io import output_target, replace_file

#: Height of the caption band at the top of each frame, px.
CAPTION_HEIGHT = 26


def draw_caption(rgb: np.ndarray, text: str) -> np.ndarray:
    """A copy of ``rgb`` with ``text`` in white on a dark band across its top."""
    import cv2

    out = np.ascontiguousarray(rgb).copy()
    band = min(CAPTION_HEIGHT, out.shape[0])
    out[:band] = (0.35 * out[:band]).astype(np.uint8)
    scale = 0.5 * band / CAPTION_HEIGHT
    cv2.putText(
        out,
        text,
        (8, int(0.72 * band)),
        cv2.FONT_HERSHEY_SIMPLEX,
        scale,
        (255, 255, 255),
        1,
        cv2.LINE_AA,
    )
    return out


class VideoRecorder:
    """Append RGB frames and write an H.264 MP4 (yuv420p, ``+faststart``) on :meth:`close`.

    The file is written under a temporary name and renamed when complete, so an interrupted run
    never leaves a truncated video under the final name.

    Args:
        path: the .mp4 file.
        fps: frames per second.
        size: (width, height) in px, both even (H.264 in yuv420p).
    """

    def __init__(self, path: str | Path, fps: float, size: tuple[int, int]):
        import imageio_ffmpeg

        self.path = Path(path)
        if size[0] % 2 or size[1] % 2 or min(size) < 16:
            raise BodyImageError(f"Video size must be even and at least 16 px; got {size}.")
        # Through a link, the link's target is replaced; a FIFO or a device is refused: the
        # encoder seeks back into the file (+faststart), which only a regular file allows.
        self._target, direct = output_target(self.path)
        if direct:
            raise InvalidInputError(
                f"video {self.path} is a FIFO or a device; an MP4 video is written to a regular "
                "file only."
            )
        self._target.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self._target.with_name(f".{self._target.stem}.partial.mp4")
        self.size = (int(size[0]), int(size[1]))
        self.fps = float(fps)
        try:
            self._writer = imageio_ffmpeg.write_frames(
                str(self._tmp),
                self.size,
                fps=self.fps,
                codec="libx264",
                pix_fmt_out="yuv420p",
                macro_block_size=1,
                quality=None,
                ffmpeg_log_level="error",
                output_params=["-preset", "veryfast", "-crf", "23", "-movflags", "+faststart"],
            )
            self._writer.send(None)  # start ffmpeg
        except (OSError, RuntimeError) as exc:
            raise BodyImageError(
                f"Could not start the video encoder for {self.path}: {exc}"
            ) from exc
        self.frames = 0

    def add(self, rgb: np.ndarray, caption: str | None = None) -> None:
        """Append one RGB uint8 frame of the recorder's size, with ``caption`` drawn on it."""
        if rgb.shape[:2] != (self.size[1], self.size[0]):
            raise BodyImageError(f"Frame of shape {rgb.shape} does not match size {self.size}.")
        frame = draw_caption(rgb, caption) if caption else np.ascontiguousarray(rgb)
        self._writer.send(frame)
        self.frames += 1

    def close(self) -> Path:
        """Finish the file and move it to its final name."""
        if self.frames == 0:
            self._abort()
            raise BodyImageError(f"No frames were recorded for {self.path}.")
        self._writer.close()
        try:
            replace_file(self._tmp, self._target)
        except BaseException:
            self._tmp.unlink(missing_ok=True)
            raise
        return self.path

    def _abort(self) -> None:
        try:
            self._writer.close()
        except (OSError, RuntimeError, StopIteration):
            pass
        self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self._abort()
