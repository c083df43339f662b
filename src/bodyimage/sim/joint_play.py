"""Translation in open joints: spring-loaded slides before a body's rotations, so that its
centre of rotation moves in its parent's frame (a humeral head in its glenoid, a scapula at its
pivot), which the geometric model's fixed joint centres do not know.

Which joints are open, their stiffness, stops and moving mass are the description's data
(``[simulator.joint_play]``, docs/robot.md, "Simulator"; Kengoro's glenohumeral joints and
scapulae in ``robot/kengoro.toml``, with their reasoning). Each slide's stiffness ×exp(N(0, 0.2))
per robot (print and liner variation); the compliance (1/k) and its spread scale with the
severity like every compliance (docs/architecture.md, "Severity"); the stops are the parts'
geometry and do not. Damping: a damping ratio of ~0.3 against the moving mass.
"""

from __future__ import annotations

import mujoco
import numpy as np

from bodyimage.exceptions import ModelError
from bodyimage.robot.description import JointPlayDescription

STIFFNESS_LOGSTD = 0.2
DAMPING_RATIO = 0.3

_JOINT_FIELDS = (
    "type", "axis", "pos", "range", "limited", "damping", "armature", "frictionloss",
    "stiffness", "springref", "ref", "margin", "group", "solref_limit", "solimp_limit",
    "solref_friction", "solimp_friction", "actfrclimited", "actfrcrange",
)  # fmt: skip


def slide_joint_name(body: str, label: str) -> str:
    """Name of an open joint's slide, e.g. ``left_upper_arm_slide_x``."""
    return f"{body}_slide_{label}"


def add_joint_play(
    spec: mujoco.MjSpec,
    rng: np.random.Generator,
    severity: float,
    open_joints: tuple[JointPlayDescription, ...],
) -> dict[str, dict[str, float]]:
    """Put the spring-loaded slides of each of ``open_joints`` before its body's rotations;
    return ``{joint: {"stiffness" N/m, "damping" N s/m, "stop" m}}``."""
    report: dict[str, dict[str, float]] = {}
    for entry in open_joints:
        body = spec.body(entry.body)
        if body is None:
            raise ModelError(
                f"simulator.joint_play.{entry.name}.body: {entry.body!r} is no body of the model "
                "(docs/robot.md, 'Simulator')."
            )
        hinges = [{f: _copy(getattr(j, f)) for f in _JOINT_FIELDS} | {"name": j.name}
                  for j in body.joints]  # fmt: skip
        for j in list(body.joints):
            spec.delete(j)
        for label, axis, k0 in entry.slides:
            k = float(k0 * np.exp(severity * rng.normal(0.0, STIFFNESS_LOGSTD)) / severity)
            c = float(2.0 * DAMPING_RATIO * np.sqrt(k * entry.moving_mass))
            name = slide_joint_name(entry.body, label)
            body.add_joint(
                name=name,
                type=mujoco.mjtJoint.mjJNT_SLIDE,
                axis=np.asarray(axis),
                stiffness=[k, 0.0, 0.0],
                damping=[c, 0.0, 0.0],
                armature=0.0,
                range=[-entry.stop, entry.stop],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            )
            report[name] = {"stiffness": k, "damping": c, "stop": entry.stop}
        for h in hinges:
            joint = body.add_joint(name=h.pop("name"))
            for f, v in h.items():
                setattr(joint, f, v)
    return report


def _copy(value):
    return value.copy() if isinstance(value, np.ndarray) else value
