"""Steering-wheel geometry in the body (torso) frame: the task's known object pose.

A passenger-car wheel: radius 0.185 m (a 37 cm wheel), centre 0.40 m in front of the
glenohumeral centres and 0.15 m below them, the wheel plane tilted 25° from vertical (the column
rises toward the driver, so the top of the rim is farther away than the bottom). The grip points
at 9 o'clock (left hand) and 3 o'clock (right hand) turn with the wheel.

Wheel frame: origin at the centre; z is the column axis pointing toward the driver (the normal of
the wheel face); x is the rim's "12 o'clock" direction in the wheel plane; y = z × x points to the
driver's left. Positive wheel angle turns the wheel counterclockwise as the driver sees it (a left
turn), i.e. a positive rotation about z.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bodyimage.robot.model import check_side
from bodyimage.transforms import rotation_about

# Glenohumeral centres of the nominal model at scapula neutral, torso frame (see kengoro.xml).
SHOULDER_CENTRE = np.array([-0.02, 0.0, -0.02])


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class WheelGeometry:
    """Where the steering wheel is, in the body frame.

    Attributes:
        radius: rim radius (m), to the centre line of the rim.
        centre: wheel centre in the torso frame (m).
        tilt: angle of the wheel plane from vertical (rad).
        grip_clock: angular position of each hand's grip point on the rim at wheel angle 0,
            measured from 12 o'clock, positive counterclockwise (rad): left hand at 9 o'clock
            (+90°), right at 3 o'clock (−90°).
        grip_obliquity: angle between the fist's axis and the rim tangent, about the palm normal
            (rad). A relaxed driving grip lets the rim cross the palm obliquely so that the hand
            continues the forearm; −35° puts the wrist near neutral (~13° extension) at the grip.
    """

    radius: float = 0.185
    centre: np.ndarray = field(
        default_factory=lambda: SHOULDER_CENTRE + np.array([0.40, 0.0, -0.15])
    )
    tilt: float = np.radians(25.0)
    grip_clock: dict[str, float] = field(
        default_factory=lambda: {"left": np.pi / 2, "right": -np.pi / 2}
    )
    grip_obliquity: float = np.radians(-35.0)

    @property
    def rotation(self) -> np.ndarray:
        """Rotation torso ← wheel frame at wheel angle 0.

        Starts from a vertical wheel facing the driver (z = −x_torso, x = +z_torso) and tilts it
        back about y_torso so that its face looks ``tilt`` upward.
        """
        vertical = np.column_stack([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
        return _rot_y(self.tilt) @ vertical

    def pose(self, angle: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Hub pose in the torso frame at wheel ``angle`` (rad): (position, rotation)."""
        return self.centre.copy(), self.rotation @ _rot_z(angle)

    def grip_point(self, side: str, angle: float = 0.0) -> np.ndarray:
        """Torso-frame position of ``side``'s grip point when the wheel is at ``angle`` (rad)."""
        check_side(side)
        phi = self.grip_clock[side] + angle
        local = self.radius * np.array([np.cos(phi), np.sin(phi), 0.0])
        return self.centre + self.rotation @ local

    def grip_rotation(self, side: str, angle: float = 0.0) -> np.ndarray:
        """Target orientation of ``{side}_hand_grip`` (torso frame) gripping the rim at ``angle``.

        Before the obliquity, the hand's x axis (thumb side) runs along the rim tangent toward
        12 o'clock and its z axis along the column toward the driver, so the palm faces the wheel
        centre; then the frame turns by ``grip_obliquity`` about the palm normal (its y axis).
        """
        check_side(side)
        phi = self.grip_clock[side] + angle
        _, r = self.pose(0.0)
        radial = r @ np.array([np.cos(phi), np.sin(phi), 0.0])
        z_axis = r[:, 2]
        # Tangent, oriented so that at 9 and 3 o'clock it points toward 12 o'clock.
        tangent = np.cross(z_axis, radial) * (-1.0 if side == "left" else 1.0)
        y_axis = np.cross(z_axis, tangent)
        rim_aligned = np.column_stack([tangent, y_axis, z_axis])
        return rotation_about(y_axis, self.grip_obliquity) @ rim_aligned
