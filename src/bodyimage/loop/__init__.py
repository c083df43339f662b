"""The robot's own software as one loop: what it reads and commands (``interface``), posture
solving, moving to a posture (``motion``), looking (``looking``) and hand targets around the
known object (``targets``). It runs against
:class:`~bodyimage.loop.interface.RobotInterface` only, never the simulator
(docs/architecture.md, "The robot's software and its interface")."""

from bodyimage.loop.interface import MuscleSensors, RobotInterface
from bodyimage.loop.looking import look
from bodyimage.loop.motion import PostureSolver, move_to
from bodyimage.loop.targets import TargetSpread, wheel_targets

__all__ = [
    "MuscleSensors",
    "PostureSolver",
    "RobotInterface",
    "TargetSpread",
    "look",
    "move_to",
    "wheel_targets",
]
