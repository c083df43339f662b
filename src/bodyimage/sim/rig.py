"""Test rigs: what a person does to the robot's surroundings during a calibration.

Used by experiments that measure one component alone (for example the hub-marker wheel angle),
never by posture, vision, control or learning code.
"""

from __future__ import annotations

import mujoco

from bodyimage.exceptions import BodyImageError
from bodyimage.sim.plant import Plant
from bodyimage.sim.wheel import WHEEL_JOINT


def turn_wheel_by_hand(plant: Plant, angle: float) -> None:
    """Set the steering wheel to ``angle`` (rad) and hold it still, as a person turning it would.

    Only meaningful while the robot's hands do not grip (before the initial posture).
    """
    m, d = plant.physics
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, WHEEL_JOINT)
    if j < 0:
        raise BodyImageError("This plant has no steering wheel (wheel mode 'mounted' needed).")
    d.qpos[m.jnt_qposadr[j]] = angle
    d.qvel[m.jnt_dofadr[j]] = 0.0
    mujoco.mj_forward(m, d)
