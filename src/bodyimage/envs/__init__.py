"""Gymnasium environments of the simulated robot (optional extra: ``pip install bodyimage[gym]``).

Importing this package registers them:

- ``bodyimage/Steering-v0`` (:class:`~bodyimage.envs.tasks.SteeringEnv`): turn the steering wheel
  along the paper's protocol with both hands on the rim;
- ``bodyimage/Reach-v0`` (:class:`~bodyimage.envs.tasks.ReachEnv`): bring both hands to targets
  around the rim, the wheel removed.

Observations are what the robot senses, actions are its commands (:mod:`bodyimage.envs.robot`);
rewards and terminations are computed from the simulator's truth, which the observations never
contain (docs/architecture.md, "The truth boundary").

    import gymnasium as gym
    import bodyimage.envs  # registers the environments

    env = gym.make("bodyimage/Steering-v0")
    obs, info = env.reset(seed=0)  # draws a robot
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - depends on the installation
    raise ImportError(
        "bodyimage.envs needs gymnasium: pip install 'bodyimage[gym]' (or gymnasium)."
    ) from exc

from bodyimage.envs.robot import RobotEnv
from bodyimage.envs.tasks import ReachEnv, SteeringEnv

__all__ = ["ReachEnv", "RobotEnv", "SteeringEnv"]

for _id, _entry in (
    ("bodyimage/Steering-v0", "bodyimage.envs.tasks:SteeringEnv"),
    ("bodyimage/Reach-v0", "bodyimage.envs.tasks:ReachEnv"),
):
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point=_entry)
