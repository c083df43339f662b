"""Moving the robot: every arm's θ* for hand targets (the rhythm IK), and θ* commanded through
the body image with its refinements at the measured tensions."""

from __future__ import annotations

import numpy as np

from bodyimage.control.controller import BodyImageController
from bodyimage.exceptions import InvalidInputError
from bodyimage.loop.interface import RobotInterface
from bodyimage.posture.ik import HandIK
from bodyimage.posture.rhythm import RhythmIK
from bodyimage.posture.target import HandTarget
from bodyimage.robot.model import RobotModel


class PostureSolver:
    """Every arm's θ* for a set of hand targets by the rhythm IK (None if unreachable).

    Args:
        robot: the nominal robot.
        rhythm: the rhythm IK, on ``robot`` (default: a new one on ``robot``).
    """

    def __init__(self, robot: RobotModel, rhythm: RhythmIK | None = None):
        if rhythm is not None and rhythm.robot is not robot:
            raise InvalidInputError("The posture solver's rhythm IK must be on its robot.")
        self.robot = robot
        self.rhythm = rhythm if rhythm is not None else RhythmIK(HandIK(robot))
        self._arm = {s: robot.qpos_index(robot.arm_joints(s)) for s in robot.arms}

    def solve(self, targets: dict[str, HandTarget]) -> np.ndarray | None:
        q = self.robot.keyframe("initial")
        for side, target in targets.items():
            result = self.rhythm.solve(target)
            if not result.converged:
                return None
            q[self._arm[side]] = result.qpos[self._arm[side]]
        return q


def move_to(
    plant: RobotInterface,
    controller: BodyImageController,
    theta: np.ndarray,
    duration: float,
    refinements: int = 0,
    refine_s: float = 0.5,
    closed_loop: bool = False,
):
    """Command θ* through the body image, hold it for ``duration`` (s), then refine (``plant``:
    the robot, simulated or not).

    Each refinement inverts the body image again at the tensions the muscles now carry
    (measured), instead of the planned holding tensions, and holds for ``refine_s``: under
    length control the plant, not the plan, decides the tensions (13 N apart at the median on
    seed 2), and the network's answer depends on them. With ``closed_loop`` each refinement also
    moves its aim by what the body image's own estimate, from the measured lengths and tensions,
    still lacks of θ* (:meth:`BodyImageController.closed_loop_aim`): the tensions move again
    after each re-command, and a learned image's answer with them. (It was written when the
    inverse's full steps left a learned image 2–3.6° from θ*; with the line search it gains
    nothing measurable, +0.17 mm on 16 robots, so it is off by default.) The first
    refinement only re-inverts: what the image says is left after the first command is mostly
    the planned tensions' error, which re-inverting at the measured ones removes (moving the aim
    by it too corrects twice). From the second on, the aim moves by what is left; the gain
    starts at 1 and halves whenever the image's largest residual grew since the last
    refinement, so a loop through a strongly tension-dependent image does not run away.

    No slack guard while learning: its corrections move the robot away from the posture being
    learned (measured on seed 0: 9.5 mm hand error after 100 postures with it, 4.3 mm without).
    Returns the last muscle command (lengths and the planned tensions).
    """
    cmd = controller.command(theta)
    plant.command_servos(cmd.servo_angles)
    plant.command_lengths(cmd.lengths)
    plant.step(duration)
    aim, gain, last = theta, 1.0, np.inf
    for k in range(refinements):
        sensors = plant.sensors()
        if closed_loop and k > 0:
            residual = controller.own_residual(theta, sensors.lengths, sensors.tensions)
            largest = float(np.abs(residual).max())
            gain = gain if largest <= last else 0.5 * gain
            last = largest
            aim = controller.closed_loop_aim(aim, residual, gain)
        cmd = controller.command(aim, measured_tensions=sensors.tensions)
        plant.command_lengths(cmd.lengths)
        plant.step(refine_s)
    return cmd
