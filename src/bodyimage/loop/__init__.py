"""The robot's own software as one loop: what it reads and commands (``interface``), posture
solving, moving to a posture (``motion``), looking (``looking``), keeping screened estimates as
teacher data and updating the body image (``learning``), steering the wheel (``steering``) and
the tasks' hand targets and protocol (``targets``). It runs against
:class:`~bodyimage.loop.interface.RobotInterface` only, never the simulator
(docs/architecture.md, "The robot's software and its interface")."""

from bodyimage.loop.interface import MuscleSensors, RobotInterface
from bodyimage.loop.learning import OnlineUpdater, TeacherCollector
from bodyimage.loop.looking import look
from bodyimage.loop.motion import PostureSolver, move_to
from bodyimage.loop.steering import SteeringLoop, SteeringStep, WheelSteering
from bodyimage.loop.targets import TargetSpread, protocol_value, reach_targets, wheel_targets

__all__ = [
    "MuscleSensors",
    "OnlineUpdater",
    "PostureSolver",
    "RobotInterface",
    "SteeringLoop",
    "SteeringStep",
    "TargetSpread",
    "TeacherCollector",
    "WheelSteering",
    "look",
    "move_to",
    "protocol_value",
    "reach_targets",
    "wheel_targets",
]
