"""The robot as a Gymnasium environment: sensed observations, muscle and servo commands.

Observation (``Box``, float64), in this order (names in :attr:`RobotEnv.observation_names`):

- ``length_measured_m`` (34 on Kengoro): the encoders' muscle lengths, m, muscle order;
- ``tension_N`` (34): the load cells' tensions (with their bias and noise), N;
- ``servo_commanded_rad`` (6): the forearm and wrist servo targets now in force, rad (the servos
  track them to about 0.02 deg; the plant has no other servo reading);
- then the task's own entries (the task's command: target wheel angle, hand targets);
- with ``camera=True`` the observation is a ``Dict`` of that vector (``"sensors"``) and the
  head-camera image (``"image"``, uint8, height x width x 3).

Action (``Box`` in [-1, 1], float32, 40): the first 34 set each muscle's length command to its
length held after the initial posture plus ``a * length_range_m`` (m), the last 6 each servo's
target to its angle in keyframe ``initial`` plus ``a * servo_range_rad`` (rad), left forearm yaw,
wrist roll, wrist pitch, then the right's. One step is ``control_dt`` (0.02 s, 50 Hz, as the
steering experiment's controller).

Reset draws a robot: ``reset(seed=s)`` seeds the environment's generator, which draws the
robot's seed (0 .. 9999; ``options={"robot_seed": n}`` picks one), and the robot takes the
paper's initial posture (docs/architecture.md, "Initial posture"). A simulation that diverges
under the commands ends the episode (``terminated``, ``info["diverged"]``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.model import RobotModel, robot_or_default
from bodyimage.sim.oracle import Oracle
from bodyimage.sim.plant import Plant
from bodyimage.sim.severity import DEFAULT_SEVERITY, check_severity
from bodyimage.sim.squeeze import FINGER_SQUEEZE, check_squeeze

#: Robot seeds a reset draws from.
ROBOT_SEEDS = 10_000


class RobotEnv(gym.Env):
    """Base of the tasks: the plant, its sensors as observations, commands as actions.

    Args:
        severity: how wrong the simulated robots are (0 ideal, 1 default, at most 5).
        control_dt: one step, s.
        length_range_m: muscle-length command per unit of action about the held length, m.
        servo_range_rad: servo command per unit of action about keyframe ``initial``, rad.
        camera: add the head-camera image to the observation.
        width: head-camera image width, px.
        height: head-camera image height, px.
        render_mode: None or ``rgb_array`` (the outside camera, 640 x 480).
        robot: the nominal robot (default Kengoro); a task on the wheel takes Kengoro only, the
            reach task any robot (docs/architecture.md, "Tasks").
        grip_squeeze: the hands' squeeze on the rim, N (``sim.squeeze.GRIP_SQUEEZE_RANGE``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    wheel = "mounted"
    #: Whether the task can run on a robot other than Kengoro (then on the reach task's plant).
    any_robot = False

    def __init__(
        self,
        severity: float = DEFAULT_SEVERITY,
        control_dt: float = 0.02,
        length_range_m: float = 0.005,
        servo_range_rad: float = 0.3,
        camera: bool = False,
        width: int = 320,
        height: int = 240,
        render_mode: str | None = None,
        robot: RobotModel | None = None,
        grip_squeeze: float = FINGER_SQUEEZE,
    ):
        check_squeeze(grip_squeeze)  # in the finger motor's range
        self.grip_squeeze = float(grip_squeeze)
        if render_mode not in (None, "rgb_array"):
            raise InvalidInputError(
                f"render_mode must be None or 'rgb_array'; got {render_mode!r}."
            )
        if not control_dt > 0 or not length_range_m > 0 or not servo_range_rad > 0:
            raise InvalidInputError("control_dt, length_range_m and servo_range_rad must be > 0.")
        self.severity = check_severity(severity)
        self.control_dt = float(control_dt)
        self.length_range_m = float(length_range_m)
        self.servo_range_rad = float(servo_range_rad)
        self.camera, self.width, self.height = bool(camera), int(width), int(height)
        self.render_mode = render_mode
        self.robot = robot_or_default(robot)
        if not self.robot.is_kengoro:
            if not self.any_robot:
                self.robot.require_kengoro(f"{type(self).__name__}, a task on the wheel,")
            self.wheel = "none"  # the reach task's plant: the marker board, no wheel
        self.servo_joints = list(self.robot.servo_joint_names)
        n_m, n_s = len(self.robot.muscle_names), len(self.servo_joints)
        #: The servo joints' angles in the initial keyframe, rad (servo actions are relative).
        self.servo_initial_rad = self.robot.keyframe("initial")[
            self.robot.qpos_index(self.servo_joints)
        ]
        self.observation_names = (
            [f"length_measured_m.{m}" for m in self.robot.muscle_names]
            + [f"tension_N.{m}" for m in self.robot.muscle_names]
            + [f"servo_commanded_rad.{j}" for j in self.servo_joints]
            + list(self.task_observation_names())
        )
        sensors = gym.spaces.Box(-np.inf, np.inf, (len(self.observation_names),), np.float64)
        if self.camera:
            image = gym.spaces.Box(0, 255, (self.height, self.width, 3), np.uint8)
            self.observation_space = gym.spaces.Dict({"sensors": sensors, "image": image})
        else:
            self.observation_space = sensors
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n_m + n_s,), np.float32)
        self._n_muscles = n_m
        self.plant: Plant | None = None
        self.oracle: Oracle | None = None
        self.robot_seed: int | None = None
        #: The plant's last sensor reading (what the observation holds), None before reset().
        self.sensors = None

    # ------------------------------------------------------------------ the task's part
    def task_observation_names(self) -> tuple[str, ...]:
        """Names of the task's observation entries (after the sensors)."""
        return ()

    def task_observation(self) -> np.ndarray:
        """The task's observation entries now."""
        return np.zeros(0)

    def task_reset(self) -> None:
        """Start the task on the new plant (draw targets with ``self.np_random``)."""

    def task_reward(self) -> tuple[float, bool, dict]:
        """(reward, terminated, info) after a step, from the truth (``self.oracle``)."""
        return 0.0, False, {}

    max_steps = 100

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        robot_seed = options.get("robot_seed")
        if robot_seed is None:
            robot_seed = int(self.np_random.integers(ROBOT_SEEDS))
        self.close()
        self.robot_seed = int(robot_seed)
        self.plant = Plant(
            self.robot_seed,
            severity=self.severity,
            wheel=self.wheel,
            robot=self.robot,
            grip_squeeze=self.grip_squeeze,
            task="wheel" if self.robot.is_kengoro else "reach",
        )
        self.plant.initial_posture()
        self.oracle = Oracle(self.plant)
        self.sensors = self.plant.sensors()
        self._hold_lengths = self.sensors.lengths.copy()
        self._servos = self.servo_initial_rad.copy()
        self.plant.command_servos(self._servos)
        self.steps = 0
        self.task_reset()
        return self._observation(), {"robot_seed": self.robot_seed}

    def step(self, action):
        if self.plant is None:
            raise InvalidInputError("Call reset() before step().")
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
        if a.shape != self.action_space.shape:
            raise InvalidInputError(
                f"Action must have shape {self.action_space.shape}; got {a.shape}."
            )
        n = self._n_muscles
        self._servos = self.servo_initial_rad + a[n:] * self.servo_range_rad
        self.plant.command_lengths(self._hold_lengths + a[:n] * self.length_range_m)
        self.plant.command_servos(self._servos)
        self.steps += 1
        truncated = self.steps >= self.max_steps
        try:
            self.plant.step(self.control_dt)
        except InvalidInputError:  # diverged: the episode ends with the last observation
            return self._last_obs, -1.0, True, False, {"diverged": True}
        self.sensors = self.plant.sensors()
        reward, terminated, info = self.task_reward()
        return self._observation(), float(reward), bool(terminated), truncated, info

    def render(self):
        if self.render_mode == "rgb_array" and self.plant is not None:
            return self.plant.observer_image(640, 480)
        return None

    def close(self) -> None:
        if self.plant is not None:
            self.plant.close()
        self.plant = self.oracle = None

    # ------------------------------------------------------------------ helpers
    def _observation(self):
        s = self.sensors
        vec = np.concatenate([s.lengths, s.tensions, self._servos, self.task_observation()])
        obs = vec.astype(np.float64)
        if self.camera:
            obs = {"sensors": obs, "image": self.plant.camera_image(self.width, self.height)}
        self._last_obs = obs
        return obs
