"""The robot's own software as one loop: what it reads and commands (``interface``), posture
solving, moving to a posture (``motion``), looking (``looking``), keeping screened estimates as
teacher data and updating the body image (``learning``) and the tasks' hand targets
(``targets``). It runs against
:class:`~bodyimage.loop.interface.RobotInterface` only, never the simulator
(docs/architecture.md, "The robot's software and its interface")."""

from bodyimage.loop.interface import MuscleSensors, RobotInterface
from bodyimage.loop.learning import OnlineUpdater, TeacherCollector
from bodyimage.loop.looking import look
from bodyimage.loop.motion import PostureSolver, move_to
from bodyimage.loop.targets import TargetSpread, reach_targets, wheel_targets

__all__ = [
    "MuscleSensors",
    "OnlineUpdater",
    "PostureSolver",
    "RobotInterface",
    "TargetSpread",
    "TeacherCollector",
    "look",
    "move_to",
    "reach_targets",
    "wheel_targets",
]
