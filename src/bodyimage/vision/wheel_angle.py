"""The steering-wheel angle from the hub marker (the paper's Fig. of §V).

The hub marker turns with the wheel about the column axis (the marker's z axis). The angle is the
twist of the marker's rotation about that axis relative to a reference view taken when the wheel
is known to be at zero (after the initial posture), so a constant camera pose error cancels. With
no reference, the nominal camera pose and the wheel's known zero orientation are used instead.
"""

from __future__ import annotations

import numpy as np

from bodyimage.vision.detection import Detections


def twist_about_z(rotation: np.ndarray) -> float:
    """Angle (rad) of the twist about z in the swing-twist decomposition of ``rotation``."""
    r = rotation
    return float(np.arctan2(r[1, 0] - r[0, 1], r[0, 0] + r[1, 1]))


class WheelAngleMeter:
    """Wheel angle from successive head-camera detections of the hub marker.

    Args:
        hub_marker_id: ArUco id of the hub marker.
        camera_to_hub_at_zero: camera ← hub rotation expected at wheel angle 0 from the nominal
            camera pose and the known wheel pose; used until :meth:`set_zero` is called.
    """

    def __init__(self, hub_marker_id: int, camera_to_hub_at_zero: np.ndarray):
        self.hub_marker_id = hub_marker_id
        self.reference = np.asarray(camera_to_hub_at_zero, dtype=float)
        self.calibrated = False

    def set_zero(self, detections: Detections) -> bool:
        """Take the current hub orientation as wheel angle 0; False if the hub is not seen."""
        obs = detections.observations.get(self.hub_marker_id)
        if obs is None:
            return False
        self.reference = obs.rotation.copy()
        self.calibrated = True
        return True

    def angle(self, detections: Detections) -> float | None:
        """Wheel angle (rad, positive counterclockwise as the driver sees it), None if unseen."""
        obs = detections.observations.get(self.hub_marker_id)
        if obs is None:
            return None
        return twist_about_z(self.reference.T @ obs.rotation)
