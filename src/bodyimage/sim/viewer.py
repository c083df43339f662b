"""Watch a plant move: MuJoCo's interactive viewer (passive), paced to real time.

The viewer shows the simulated robot as it is (its deformed model and state): an observer's
view, like the outside camera, not a sensor. Space pauses and resumes; closing the window stops
the run. Needs a display (``display_available``).
"""

from __future__ import annotations

import os
import sys
import time

from bodyimage.exceptions import BodyImageError
from bodyimage.sim.plant import Plant


def display_available(environ=os.environ, platform: str = sys.platform) -> bool:
    """Whether a window can open: on Linux, ``DISPLAY`` or ``WAYLAND_DISPLAY`` is set; macOS and
    Windows always have a screen."""
    if platform.startswith("linux"):
        return bool(environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"))
    return True


class ViewerClosed(BodyImageError):
    """The person closed the viewer's window."""


class PlantViewer:
    """A passive viewer on ``plant``, synced by :meth:`show` at real-time pace.

    Args:
        plant: the plant to show.
        speed: simulated seconds per wall-clock second (1 = real time).
    """

    def __init__(self, plant: Plant, speed: float = 1.0):
        import mujoco
        import mujoco.viewer

        if not display_available():
            raise BodyImageError("No display: the viewer needs a screen (DISPLAY is not set).")
        self.plant, self.speed, self.paused = plant, float(speed), False
        model, data = plant.physics
        self._handle = mujoco.viewer.launch_passive(
            model, data, key_callback=self.key_callback, show_left_ui=False
        )
        camera = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "outside")
        if camera >= 0:  # start from the scene's observer camera (the video's view)
            with self._handle.lock():
                self._handle.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
                self._handle.cam.fixedcamid = camera
        self._wall0, self._sim0 = time.monotonic(), plant.time

    def key_callback(self, keycode: int) -> None:
        """The viewer's key handler (GLFW key codes): space pauses and resumes."""
        if keycode == 32:  # space
            self.paused = not self.paused

    def show(self) -> None:
        """Draw the plant's state now, after waiting until the wall clock catches up with the
        simulation; while paused, keep drawing until resumed. Raises ViewerClosed."""
        h = self._handle
        while True:
            if not h.is_running():
                raise ViewerClosed("The viewer was closed.")
            if not self.paused:
                break
            h.sync()
            time.sleep(0.05)
            self._wall0, self._sim0 = time.monotonic(), self.plant.time  # resume from here
        ahead = (self.plant.time - self._sim0) / self.speed - (time.monotonic() - self._wall0)
        if ahead > 0:
            time.sleep(ahead)
        h.sync()

    def close(self) -> None:
        self._handle.close()
