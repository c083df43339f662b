"""What the simulated robot can be built from (docs/robot.md, "Simulator"), checked without
building it: a command refuses a robot here before it pretrains. Imports MuJoCo only (not the
simulator's modules, which load OpenCV)."""

from __future__ import annotations

import mujoco

from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.model import RobotModel


def check_simulable(robot: RobotModel) -> None:
    """Refuse, in one line naming the muscle, the surface and the file, a robot the simulated
    robot cannot be built from: it rebuilds every muscle from its sites (the wires, the via-point
    offsets, the description's wraps), so a muscle of the model that wraps over a sphere or a
    cylinder, as MyoArm's do, would lose its wrapping (docs/robot.md, "Simulator"). Cheap: a
    command checks it before it pretrains."""
    m = robot.model
    for t in range(m.ntendon):
        muscle = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TENDON, t)
        for k in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]):
            kind = int(m.wrap_type[k])
            if kind == int(mujoco.mjtWrap.mjWRAP_SITE):
                continue
            if kind in (int(mujoco.mjtWrap.mjWRAP_SPHERE), int(mujoco.mjtWrap.mjWRAP_CYLINDER)):
                surface = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, m.wrap_objid[k])
                what = f"wraps over geom {surface!r}"
            else:
                what = f"has a {mujoco.mjtWrap(kind).name.removeprefix('mjWRAP_').lower()} element"
            raise InvalidInputError(
                f"{robot.path}: muscle {muscle!r} {what}; the simulated robot builds its muscles "
                "from sites only (docs/robot.md, 'Simulator'): the geometric commands (model "
                "info, ik, table1, pretraining) work on this robot, learn and steer do not."
            )
