"""The robot: its model and description, the geometric muscle model, the tasks' objects (the
wheel, the reach task's marker board) and markers.

A robot is an MJCF model and a robot description (docs/robot.md) read together into a
:class:`RobotModel`; without one, the robot is Kengoro (the packaged model).
"""

from typing import TYPE_CHECKING

from bodyimage.lazy import lazy_names

if TYPE_CHECKING:  # what static tools (type checkers, the API reference) read
    from bodyimage.robot.description import (
        ArmDescription,
        MuscleGroup,
        RobotDescription,
        Table1Description,
        kengoro_description,
        load_description,
    )
    from bodyimage.robot.markers import MarkerSpec
    from bodyimage.robot.model import SIDES, RobotModel, default_robot, robot_or_default
    from bodyimage.robot.muscles import GeometricMuscleModel
    from bodyimage.robot.reach import TASKS, board_in_body, task_hand_marker
    from bodyimage.robot.wheel import WheelGeometry

__all__ = [
    "SIDES",
    "TASKS",
    "ArmDescription",
    "GeometricMuscleModel",
    "MarkerSpec",
    "MuscleGroup",
    "RobotDescription",
    "RobotModel",
    "Table1Description",
    "WheelGeometry",
    "board_in_body",
    "default_robot",
    "kengoro_description",
    "load_description",
    "robot_or_default",
    "task_hand_marker",
]
#: Where each name lives. They load on first use, so that ``bodyimage.robot.description`` can be
#: read without importing MuJoCo.
_HOME = {
    "ArmDescription": "bodyimage.robot.description",
    "MuscleGroup": "bodyimage.robot.description",
    "RobotDescription": "bodyimage.robot.description",
    "Table1Description": "bodyimage.robot.description",
    "kengoro_description": "bodyimage.robot.description",
    "load_description": "bodyimage.robot.description",
    "MarkerSpec": "bodyimage.robot.markers",
    "RobotModel": "bodyimage.robot.model",
    "SIDES": "bodyimage.robot.model",
    "default_robot": "bodyimage.robot.model",
    "robot_or_default": "bodyimage.robot.model",
    "GeometricMuscleModel": "bodyimage.robot.muscles",
    "WheelGeometry": "bodyimage.robot.wheel",
    "TASKS": "bodyimage.robot.reach",
    "board_in_body": "bodyimage.robot.reach",
    "task_hand_marker": "bodyimage.robot.reach",
}


__getattr__ = lazy_names(__name__, _HOME)
