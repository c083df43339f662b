"""What the simulated robot can be built from (docs/robot.md, "Simulator"), checked without
building it: a command refuses a robot here before it pretrains. Imports MuJoCo only (not the
simulator's modules, which load OpenCV)."""

from __future__ import annotations

import mujoco

from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.model import RobotModel

#: The path elements the simulated robot rebuilds a muscle from.
_WRAP = mujoco.mjtWrap
ALLOWED = tuple(int(k) for k in (_WRAP.mjWRAP_SITE, _WRAP.mjWRAP_SPHERE, _WRAP.mjWRAP_CYLINDER))


def check_simulable(robot: RobotModel) -> None:
    """Refuse, in one line naming the muscle and the file, a robot the simulated robot cannot be
    built from: it rebuilds every muscle (the wires, the via-point offsets, the guides, the
    description's wraps) from a path of sites and wrapping spheres and cylinders (MyoArm's),
    so a pulley (a branching tendon) or a joint tendon is refused (docs/robot.md,
    "Simulator"). Cheap: a command checks it before it pretrains."""
    m = robot.model
    for t in range(m.ntendon):
        muscle = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TENDON, t)
        for k in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]):
            kind = int(m.wrap_type[k])
            if kind in ALLOWED:
                continue
            what = f"has a {mujoco.mjtWrap(kind).name.removeprefix('mjWRAP_').lower()} element"
            raise InvalidInputError(
                f"{robot.path}: muscle {muscle!r} {what}; the simulated robot builds its muscles "
                "from sites and wrapping spheres and cylinders only (docs/robot.md, "
                "'Simulator'): the geometric commands (model info, ik, table1, pretraining) "
                "work on this robot, learn and steer do not."
            )
