"""The Gymnasium environments: API conformance, sensed-only observations, seeded robots,
rewards and terminations as documented."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import bodyimage.envs  # noqa: E402, F401  (registers the environments)
from bodyimage.envs.tasks import ReachEnv, SteeringEnv  # noqa: E402
from bodyimage.exceptions import InvalidInputError  # noqa: E402

SENSED = ("length_measured_m.", "tension_N.", "servo_commanded_rad.")


@pytest.mark.parametrize("env_id", ["bodyimage/Steering-v0", "bodyimage/Reach-v0"])
def test_check_env_passes(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_observations_are_sensed_quantities_and_the_task_command():
    env = SteeringEnv()
    obs, info = env.reset(seed=5)
    names = env.observation_names
    assert len(names) == obs.shape[0] == 34 + 34 + 6 + 2
    task = [n for n in names if not n.startswith(SENSED)]
    assert task == ["wheel_angle_target_rad", "protocol_time_s"]
    assert not any("true" in n for n in names)
    # The observation is the plant's reading, nothing else.
    np.testing.assert_allclose(obs[:34], env.sensors.lengths)
    np.testing.assert_allclose(obs[34:68], env.sensors.tensions)
    action = np.zeros(40, np.float32)
    action[34] = 1.0  # left forearm yaw: +servo_range about keyframe initial
    obs, *_ = env.step(action)
    assert obs[68] == pytest.approx(env.servo_initial_rad[0] + env.servo_range_rad)
    assert obs[-1] == pytest.approx(env.control_dt)
    env.close()


def test_seeded_reset_draws_a_robot():
    env = ReachEnv()
    a, info_a = env.reset(seed=7)
    b, info_b = env.reset(seed=7)
    c, info_c = env.reset(seed=8)
    assert info_a == info_b and info_a["robot_seed"] != info_c["robot_seed"]
    np.testing.assert_array_equal(a, b)  # same robot, same settling, same targets
    assert not np.allclose(a[-6:], c[-6:])  # another pair of hand targets
    _, info = env.reset(options={"robot_seed": 3})
    assert info["robot_seed"] == 3 == env.robot_seed
    env.close()


def test_reach_reward_is_minus_the_hands_distances():
    env = ReachEnv(episode_s=0.1)
    obs, _ = env.reset(seed=2)
    for k in range(5):
        obs, reward, terminated, truncated, info = env.step(np.zeros(40, np.float32))
        assert reward == pytest.approx(-sum(info["hand_distance_m"].values()))
        assert 0.0 < -reward < 0.5 and not terminated
        assert truncated == (k == 4)
    targets = obs[-6:].reshape(2, 3)
    for side, t in zip(("left", "right"), targets, strict=True):
        hand = env.oracle.hand_pose(side)[0]
        assert info["hand_distance_m"][side] == pytest.approx(np.linalg.norm(hand - t))
    env.close()


def test_steering_ends_when_a_hand_comes_off():
    env = SteeringEnv(length_range_m=0.02)
    env.reset(seed=1)
    env.action_space.seed(0)
    for _ in range(200):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["grip_lost"] and reward == -env.grip_lost_penalty
    env.close()


def test_steering_reward_is_the_wheel_angle_error_and_the_episode_is_the_protocol():
    env = SteeringEnv(amplitude_deg=5.0)
    assert env.max_steps == round(env.duration / env.control_dt) == 650
    env.reset(seed=4)
    _, reward, terminated, truncated, info = env.step(np.zeros(40, np.float32))
    assert reward == pytest.approx(-info["wheel_angle_error_rad"]) and not terminated
    assert env.render() is None
    env.close()


def test_camera_observation_and_render():
    env = ReachEnv(camera=True, width=160, height=120, render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs["image"].shape == (120, 160, 3) and obs["image"].std() > 5
    assert env.render().shape == (480, 640, 3)
    env.close()


def test_reach_runs_on_any_robot_and_steering_is_kengoros():
    from bodyimage.exceptions import ModelError
    from bodyimage.robot.model import RobotModel
    from robot_files import OTHER_TOML

    tern = RobotModel.from_file(OTHER_TOML)
    env = ReachEnv(robot=tern)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert env.plant.task == "reach" and env.plant.wheel == "none"
    n = len(tern.muscle_names)
    assert obs.shape == (2 * n + len(tern.servo_joint_names) + 3,)
    assert env.action_space.shape == (n + len(tern.servo_joint_names),)
    _, reward, terminated, _, info = env.step(np.zeros(env.action_space.shape))
    assert reward == pytest.approx(-info["hand_distance_m"]["right"]) and not terminated
    env.close()
    with pytest.raises(ModelError, match="SteeringEnv, a task on the wheel.*Kengoro only"):
        SteeringEnv(robot=tern)


def test_the_steering_environment_follows_the_experiments_protocol():
    """The environment's targets come from the loop's protocol, tick for tick the steering
    experiment's."""
    from bodyimage.experiments.steering import SteeringConfig, target_angle

    env = SteeringEnv(amplitude_deg=7.0, cycles=2)
    config = SteeringConfig(amplitude_deg=7.0, cycles=2, control_dt=env.control_dt)
    assert env.duration == config.duration
    for k in range(env.max_steps):
        env.steps = k
        assert env.task_observation()[0] == target_angle(k * env.control_dt, config)
    with pytest.raises(InvalidInputError, match="cycles must be >= 1"):
        SteeringEnv(cycles=0)
