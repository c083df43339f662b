"""Translation in the shoulder's open joints: the humeral head in its glenoid, the scapula at its
pivot.

Kengoro's glenohumeral joint is an *open* spherical joint: the humeral head is held in a shallow
socket by the muscles around it (which is what the deep rotator cuff is for), not captured by a
ball-and-socket bearing, so it translates a few millimetres as the muscles' pull changes. The
scapula glides on the thorax over soft padding, pivoting on a clavicle strut whose sternoclavicular
ball joint has play. The geometric model knows neither: its joint centres are fixed.

Each open joint gets three spring-loaded slide joints *before* its rotations (the centre of
rotation moves in the parent's frame), with stops at the socket's rim. Magnitudes, at severity 1:

- Glenohumeral: shear (across the glenoid face: anterior-posterior, superior-inferior)
  100 N/mm, into the socket 400 N/mm. Sources and reasoning: the human humeral head translates
  1-3 mm on the glenoid during active elevation with rotator-cuff loads of a few hundred newtons
  (in vivo, e.g. Graichen et al., J. Biomech. 2000; Massimini et al., J. Bone Joint Surg. 2012);
  a robot's socket is a printed cup with a compliant liner and no labrum, no stiffer. Shear loads
  here are ~50-300 N (the unbalanced part of 7 muscles at 20-250 N): 0.5-3 mm. Stops at ±4 mm
  (the socket's rim; beyond it the head would dislocate). Compression: ~300 N of the muscles'
  pull into the socket squeezes a 2-3 mm polyurethane liner (E ~ 10 MPa over ~4 cm²) by ~0.7 mm.
- Scapula at its pivot: 150 N/mm per axis, stops at ±3 mm: the clavicle strut (a printed
  ~14 cm link) bends and its SC ball joint has ~0.5 mm of play; the blade rides on a soft pad on
  the ribs. The scapula muscles' net force is ~50-200 N: 0.3-1.3 mm.

Each stiffness ×exp(N(0, 0.2)) per robot (print and liner variation); the compliance (1/k) and its
spread scale with the severity like every compliance (docs/architecture.md, "Severity"); the
stops are the parts' geometry and do not. Damping: a damping ratio of ~0.3 against the moving
segment's mass (the whole arm, ~3 kg; the shoulder girdle with the arm, ~4.5 kg).
"""

from __future__ import annotations

import mujoco
import numpy as np

from bodyimage.robot.model import SIDES

GLENOHUMERAL_SHEAR = 1.0e5  # N/m
GLENOHUMERAL_NORMAL = 4.0e5  # N/m
GLENOHUMERAL_STOP = 0.004  # m
GLENOHUMERAL_MASS = 3.0  # kg: upper arm, forearm and hand
SCAPULA_STIFFNESS = 1.5e5  # N/m
SCAPULA_STOP = 0.003  # m
SCAPULA_MASS = 4.5  # kg: the shoulder girdle with the arm
STIFFNESS_LOGSTD = 0.2
DAMPING_RATIO = 0.3

#: The open joints: {body whose rotations get a movable centre: ((axis label, axis in the parent
#: frame of the left side, stiffness N/m) × 3, stop m, moving mass kg)}; the right side mirrors
#: y. The glenoid faces laterally (+y on the left), so x and z are shear across its face and y is
#: into the socket.
OPEN_JOINTS = {
    "upper_arm": (
        (
            ("x", (1.0, 0.0, 0.0), GLENOHUMERAL_SHEAR),
            ("y", (0.0, 1.0, 0.0), GLENOHUMERAL_NORMAL),
            ("z", (0.0, 0.0, 1.0), GLENOHUMERAL_SHEAR),
        ),
        GLENOHUMERAL_STOP,
        GLENOHUMERAL_MASS,
    ),
    "scapula": (
        (
            ("x", (1.0, 0.0, 0.0), SCAPULA_STIFFNESS),
            ("y", (0.0, 1.0, 0.0), SCAPULA_STIFFNESS),
            ("z", (0.0, 0.0, 1.0), SCAPULA_STIFFNESS),
        ),
        SCAPULA_STOP,
        SCAPULA_MASS,
    ),
}

_JOINT_FIELDS = (
    "type", "axis", "pos", "range", "limited", "damping", "armature", "frictionloss",
    "stiffness", "springref", "ref", "margin", "group", "solref_limit", "solimp_limit",
    "solref_friction", "solimp_friction", "actfrclimited", "actfrcrange",
)  # fmt: skip


def slide_joint_name(side: str, body: str, axis: str) -> str:
    """Name of an open joint's slide, e.g. ``left_upper_arm_slide_x``."""
    return f"{side}_{body}_slide_{axis}"


def add_joint_play(
    spec: mujoco.MjSpec, rng: np.random.Generator, severity: float
) -> dict[str, dict[str, float]]:
    """Put three spring-loaded slides before the rotations of each open joint; return
    ``{joint: {"stiffness" N/m, "damping" N s/m, "stop" m}}``."""
    report: dict[str, dict[str, float]] = {}
    for side in SIDES:
        mirror = np.array([1.0, 1.0 if side == "left" else -1.0, 1.0])
        for body_name, (axes, stop, mass) in OPEN_JOINTS.items():
            body = spec.body(f"{side}_{body_name}")
            hinges = [{f: _copy(getattr(j, f)) for f in _JOINT_FIELDS} | {"name": j.name}
                      for j in body.joints]  # fmt: skip
            for j in list(body.joints):
                spec.delete(j)
            for label, axis, k0 in axes:
                k = float(k0 * np.exp(severity * rng.normal(0.0, STIFFNESS_LOGSTD)) / severity)
                c = float(2.0 * DAMPING_RATIO * np.sqrt(k * mass))
                name = slide_joint_name(side, body_name, label)
                body.add_joint(
                    name=name,
                    type=mujoco.mjtJoint.mjJNT_SLIDE,
                    axis=np.asarray(axis) * mirror,
                    stiffness=[k, 0.0, 0.0],
                    damping=[c, 0.0, 0.0],
                    armature=0.0,
                    range=[-stop, stop],
                    limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                )
                report[name] = {"stiffness": k, "damping": c, "stop": stop}
            for h in hinges:
                joint = body.add_joint(name=h.pop("name"))
                for f, v in h.items():
                    setattr(joint, f, v)
    return report


def _copy(value):
    return value.copy() if isinstance(value, np.ndarray) else value
