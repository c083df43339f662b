"""The two tasks: steering the wheel along the paper's protocol, and reaching hand targets.

Rewards and terminations (from the simulator's truth, never observed):

- ``SteeringEnv``: each step ``r = -|phi - phi*|``, the true wheel angle's error against the
  protocol's target, rad. A hand that comes off the rim ends the episode (``terminated``) with
  ``r = -grip_lost_penalty`` instead. The episode is truncated at the protocol's end (13 s, 650
  steps at the defaults). Task observation: the target wheel angle (rad) and the protocol time (s).
- ``ReachEnv``: on Kengoro the wheel removed, each episode drawing a pair of hand targets
  around the rim (as the learning experiment does); on any other robot the reach task's plant
  (docs/architecture.md, "Tasks"), the targets drawn by ``loop.targets.reach_targets``. Each
  step ``r = -Σ |p_side - t_side|``, the true hand sites' distances from their targets, m.
  Truncated after ``episode_s`` (2 s); no termination. Task observation: the target positions
  (body frame, m, arm by arm in the description's order).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bodyimage.envs.robot import RobotEnv
from bodyimage.exceptions import InvalidInputError
from bodyimage.loop.targets import (
    PROTOCOL_HOLD_S,
    PROTOCOL_RAMP_S,
    protocol_duration,
    protocol_value,
    reach_targets,
    wheel_targets,
)


class SteeringEnv(RobotEnv):
    """``bodyimage/Steering-v0``: turn the wheel 0 -> +A -> 0 -> -A -> 0 with both hands.

    Args:
        amplitude_deg: protocol amplitude A, deg.
        cycles: protocol cycles.
        grip_lost_penalty: reward of the step in which a hand comes off.
        **kwargs: :class:`~bodyimage.envs.robot.RobotEnv`'s settings.
    """

    wheel = "mounted"

    def __init__(
        self,
        amplitude_deg: float = 10.0,
        cycles: int = 1,
        grip_lost_penalty: float = 10.0,
        **kwargs: Any,
    ):
        super().__init__(**kwargs)
        if int(cycles) < 1 or not 0 < amplitude_deg <= 90:
            raise InvalidInputError(
                f"cycles must be >= 1 and the amplitude in (0, 90] deg; got {cycles} and "
                f"{amplitude_deg}."
            )
        #: The protocol's segments (four a cycle) and amplitude, rad (``loop.targets``).
        self.segments, self.amplitude = 4 * int(cycles), float(np.radians(amplitude_deg))
        self.duration = protocol_duration(PROTOCOL_RAMP_S, PROTOCOL_HOLD_S, self.segments)
        self.grip_lost_penalty = float(grip_lost_penalty)
        self.max_steps = int(round(self.duration / self.control_dt))

    def task_observation_names(self) -> tuple[str, ...]:
        return ("wheel_angle_target_rad", "protocol_time_s")

    def _target(self) -> float:
        t = self.steps * self.control_dt
        return protocol_value(t, self.amplitude, PROTOCOL_RAMP_S, PROTOCOL_HOLD_S, self.segments)[1]

    def task_observation(self) -> np.ndarray:
        return np.array([self._target(), self.steps * self.control_dt])

    def task_reward(self) -> tuple[float, bool, dict]:
        error = abs(self.oracle.wheel_angle() - self._target())
        grips = self.oracle.grip_state()
        lost = [s for s in self.robot.arms if not grips[s]["gripping"]]
        info = {"wheel_angle_error_rad": error, "grip_lost": lost}
        if lost:
            return -self.grip_lost_penalty, True, info
        return -error, False, info


class ReachEnv(RobotEnv):
    """``bodyimage/Reach-v0``: the hands to targets: on Kengoro around the rim, the wheel
    removed; on any other robot around its initial posture (the reach task).

    Args:
        episode_s: episode length, s.
        **kwargs: :class:`~bodyimage.envs.robot.RobotEnv`'s settings.
    """

    wheel = "removed"
    any_robot = True

    def __init__(self, episode_s: float = 2.0, **kwargs: Any):
        super().__init__(**kwargs)
        self.max_steps = max(1, int(round(episode_s / self.control_dt)))
        self._targets = np.zeros((len(self.robot.arms), 3))

    def task_observation_names(self) -> tuple[str, ...]:
        return tuple(f"hand_target_m.{s}_{axis}" for s in self.robot.arms for axis in "xyz")

    def task_reset(self) -> None:
        if self.robot.is_kengoro:
            pair = wheel_targets(self.np_random, 1, sides=self.robot.arms)[0]
        else:
            pair = reach_targets(self.robot, self.np_random, 1)[0]
        self._targets = np.array([pair[s].position for s in self.robot.arms])

    def task_observation(self) -> np.ndarray:
        return self._targets.reshape(-1).copy()

    def task_reward(self) -> tuple[float, bool, dict]:
        dist = [
            float(np.linalg.norm(self.oracle.hand_pose(s)[0] - t))
            for s, t in zip(self.robot.arms, self._targets, strict=True)
        ]
        return -sum(dist), False, {"hand_distance_m": dict(zip(self.robot.arms, dist, strict=True))}
