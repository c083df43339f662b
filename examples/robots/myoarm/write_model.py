"""Write MyoArm's MJCF for bodyimage from the installed ``myo-sim`` package (issue 28, part 5).

MyoSuite's MyoArm (``myo_sim.load_spec("myoarm_r")``, from the MoBL-ARMS OpenSim model of
Holzbaur et al. 2005) is the right arm from the shoulder girdle to the hand: its clavicle and
scapula joints follow the humerus's elevation by joint equality constraints (``polycoef``),
which bodyimage takes as coupled joints and as the arm's rhythm (docs/robot.md, "Coupled
joints"). This script adds what a robot description needs and leaves out what bodyimage's
format cannot hold (README.md beside it):

- the hand and finger muscles (every tendon that moves a finger joint) and the four passive
  glenohumeral ligaments are removed: a muscle may move only joints of its group, and the finger
  joints are no arm's (the fingers are not solved; they stay where the keyframes put them);
- a body ``body_frame`` on the torso with x forward, y left, z up (docs/architecture.md,
  "Conventions"; MyoArm's world has the person facing −y);
- the hand site ``hand_grip`` at the third metacarpal, and a head camera ``head_camera``;
- keyframes ``home`` and ``initial`` on the equalities (``initial`` the arm raised forward, the
  elbow bent).

With ``--girdle free`` (default ``--girdle model``) the girdle is set free of the humerus
(``myoarm_free.xml``): the equalities that tie the five girdle joints (:data:`GIRDLE`) to
``shoulder_elv_r`` are removed, and each "unrot" joint, tied to ``shoulder_elv_r`` by the
negative of its girdle joint's coefficient (:func:`unrot_pairs` finds the pairs), is re-tied to
that girdle joint by ``polycoef="0 -1 0 0 0"``, so it still undoes the girdle's rotation for the
humerus; ``shoulder1_r2_r = -elv_angle_r`` stays. The keyframes are computed on the model's own
equalities (the girdle where the model's rhythm puts it) and hold the new ones too. bodyimage
refuses a description of that model: no muscle of MyoArm drives the girdle on its own
(README.md, "With the paper's ratio"). With ``--girdle upward`` (``myoarm_upward.xml``) only the
scapula's upward rotation ``acromioclavicular_r3_r`` is set free, its unrot joint
``unrothum_r3_r`` re-tied to it by -1; the other girdle joints keep following
``shoulder_elv_r``. That model is described by ``myoarm_ratio.toml``, the paper's ratio on the
upward rotation.

Usage: ``python write_model.py [--girdle model|free|upward] [--output myoarm.xml]`` (needs ``pip
install 'bodyimage[myosuite]'``). The meshes stay in the installed package: the file names them
there.
"""

from __future__ import annotations

import argparse
import math
import re
import warnings
from pathlib import Path

import mujoco
import numpy as np

HERE = Path(__file__).resolve().parent
#: Tendons that are not muscles of the arm's groups (passive ligaments).
LIGAMENTS = ("s_glenohum_ligament", "m_glenohum_ligament", "i_glenohum_ligament",
             "coracohum_ligament")  # fmt: skip
#: The independent joints of the keyframes (rad); the coupled ones follow their equalities.
#: How far the head camera is turned toward the right hand, degrees (see build).
CAMERA_TURN_DEG = 15.0
KEYFRAMES = {
    "home": {"elv_angle_r": 0.2, "shoulder_elv_r": 0.3, "elbow_flexion_r": 0.5},
    "initial": {"elv_angle_r": 0.6, "shoulder_elv_r": 0.7, "elbow_flexion_r": 1.4},
}
#: The clavicle and scapula joints that ``--girdle free`` sets free of the humerus's elevation.
GIRDLE = ("sternoclavicular_r2_r", "sternoclavicular_r3_r", "acromioclavicular_r2_r",
          "acromioclavicular_r3_r", "acromioclavicular_r1_r")  # fmt: skip
#: The girdle joints each ``--girdle`` choice sets free of the humerus's elevation.
FREED = {"model": (), "free": GIRDLE, "upward": ("acromioclavicular_r3_r",)}
#: The output file of each ``--girdle`` choice, beside this script.
OUTPUTS = {"model": "myoarm.xml", "free": "myoarm_free.xml", "upward": "myoarm_upward.xml"}


def finger_tendons(model: mujoco.MjModel, arm_last_joint: str = "flexion_r") -> list[str]:
    """The tendons whose moment arms move a joint beyond the wrist (a finger's), at qpos0."""
    from bodyimage.robot.tendons import moment_arms_at

    last = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, arm_last_joint)
    arms = moment_arms_at(model, model.qpos0.copy())
    beyond = np.arange(model.nv) > model.jnt_dofadr[last]
    return [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TENDON, t)
        for t in range(model.ntendon)
        if np.any(np.abs(arms[t, beyond]) > 1e-9)
    ]


def build(girdle: str = "model") -> mujoco.MjSpec:
    """MyoArm's spec with the changes of the module docstring; ``girdle="free"`` or
    ``"upward"``: those girdle joints (:data:`FREED`) set free of the humerus
    (:func:`free_girdle`), after the keyframes are computed."""
    import myo_sim

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # myo_sim's "empty prefix" note on attaching
        spec = myo_sim.load_spec("myoarm_r")
        model = spec.compile()
    drop = set(finger_tendons(model)) | set(LIGAMENTS)
    for actuator in list(spec.actuators):
        if actuator.target in drop:
            spec.delete(actuator)
    for tendon in list(spec.tendons):
        if tendon.name in drop:
            spec.delete(tendon)
    spec.body("thirdmc_r").add_site(name="hand_grip", size=[0.008, 0, 0])
    data = mujoco.MjData(model)
    model_keys = {name: keyframe(model, joints) for name, joints in KEYFRAMES.items()}
    data.qpos[:] = model_keys["initial"]
    mujoco.mj_forward(model, data)
    torso, head = (data.xmat[model.body(b).id].reshape(3, 3) for b in ("torso", "head"))
    # The body frame: x forward (the person faces world −y), y left (world +x), z up; MyoArm's
    # torso and head frames are turned from the world's, so the axes are set in the world.
    forward, left, up = np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.eye(3)[2]
    frame = spec.body("torso").add_body(
        name="body_frame", quat=_quat(torso.T @ np.column_stack([forward, left, up]))
    )
    frame.add_site(name="body_frame_origin", size=[0.005, 0, 0])
    # The head camera, 11 cm before the head's centre and 5 cm above it, looks down at the hand's
    # height at keyframe `initial` and is turned toward the hand by CAMERA_TURN_DEG, so that the
    # hand is right of the image's centre and the reach task's marker board, placed across the
    # image from the hand (bodyimage.robot.reach), as far left.
    head_pos = data.xpos[model.body("head").id]
    cam_pos = head_pos + 0.11 * forward + 0.05 * up
    hand = data.xpos[model.body("thirdmc_r").id] - cam_pos
    down = math.atan2(-hand @ up, hand @ forward)
    turn = math.radians(CAMERA_TURN_DEG)
    ahead = math.cos(turn) * forward - math.sin(turn) * left  # turned to the right
    look = math.cos(down) * ahead - math.sin(down) * up
    image_right = np.cross(look, up)
    image_right /= np.linalg.norm(image_right)
    image_up = np.cross(image_right, look)
    spec.body("head").add_camera(
        name="head_camera",
        pos=head.T @ (cam_pos - head_pos),
        quat=_quat(head.T @ np.column_stack([image_right, image_up, -look])),
        fovy=70.0,
    )
    model = spec.compile()
    for name, joints in KEYFRAMES.items():
        spec.add_key(name=name, qpos=keyframe(model, joints))
    if girdle not in FREED:
        raise ValueError(f"girdle must be one of {', '.join(FREED)}; got {girdle!r}")
    if FREED[girdle]:
        free_girdle(spec, FREED[girdle])
    return spec


def _quat(rotation: np.ndarray) -> list[float]:
    """The unit quaternion (w, x, y, z) of a rotation matrix."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rotation).reshape(-1))
    return q.tolist()


def unrot_pairs(spec: mujoco.MjSpec, girdle: tuple[str, ...] = GIRDLE) -> dict[str, str]:
    """{girdle joint: its unrot joint} from the model's joint equalities: the joint tied to the
    same partner by the negative of the girdle joint's polynomial (exactly one for each)."""
    ties = {e.name1: (e.name2, tuple(e.data[:5])) for e in spec.equalities
            if e.type == mujoco.mjtEq.mjEQ_JOINT and e.active}  # fmt: skip
    out = {}
    for joint in girdle:
        partner, coef = ties[joint]
        undo = [j for j, (p, c) in ties.items()
                if j not in GIRDLE and p == partner and c == tuple(-x for x in coef)]  # fmt: skip
        assert len(undo) == 1, (joint, undo)
        out[joint] = undo[0]
    assert len(set(out.values())) == len(girdle), out
    return out


def free_girdle(spec: mujoco.MjSpec, girdle: tuple[str, ...] = GIRDLE) -> None:
    """Remove the equalities that tie ``girdle`` (some of :data:`GIRDLE`) to their partner and
    re-tie each one's unrot joint to it, ``unrot = -girdle`` (module docstring), in place."""
    pairs = unrot_pairs(spec, girdle)
    unrot = {u: g for g, u in pairs.items()}
    for e in list(spec.equalities):
        if e.type != mujoco.mjtEq.mjEQ_JOINT:
            continue
        if e.name1 in pairs:
            spec.delete(e)
        elif e.name1 in unrot:
            e.name2 = unrot[e.name1]
            e.data[:5] = [0.0, -1.0, 0.0, 0.0, 0.0]


def keyframe(model: mujoco.MjModel, joints: dict[str, float]) -> np.ndarray:
    """qpos0 with ``joints`` set (rad) and every joint equality applied (MuJoCo's polycoef)."""
    q = model.qpos0.copy()
    for name, value in joints.items():
        q[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = value
    for i in range(model.neq):
        if model.eq_type[i] != mujoco.mjtEq.mjEQ_JOINT:
            continue
        a1 = model.jnt_qposadr[model.eq_obj1id[i]]
        c = model.eq_data[i, :5]
        d = 0.0
        if model.eq_obj2id[i] >= 0:
            a2 = model.jnt_qposadr[model.eq_obj2id[i]]
            d = q[a2] - model.qpos0[a2]
        q[a1] = model.qpos0[a1] + c[0] + d * (c[1] + d * (c[2] + d * (c[3] + d * c[4])))
    return q


def check_keyframes(model: mujoco.MjModel) -> None:
    """Every keyframe satisfies every active joint equality of ``model`` (to 1e-12 rad)."""
    for k in range(model.nkey):
        q = model.key_qpos[k]
        for i in range(model.neq):
            if model.eq_type[i] != mujoco.mjtEq.mjEQ_JOINT or not model.eq_active0[i]:
                continue
            a1 = model.jnt_qposadr[model.eq_obj1id[i]]
            c, d = model.eq_data[i, :5], 0.0
            if model.eq_obj2id[i] >= 0:
                a2 = model.jnt_qposadr[model.eq_obj2id[i]]
                d = q[a2] - model.qpos0[a2]
            y = model.qpos0[a1] + c[0] + d * (c[1] + d * (c[2] + d * (c[3] + d * c[4])))
            if abs(q[a1] - y) > 1e-12:
                key = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_KEY, k)
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_EQUALITY, i)
                raise AssertionError(f"keyframe {key!r} leaves the equality {name!r}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--girdle", choices=tuple(OUTPUTS), default="model",
                        help="model: the girdle on the model's equalities (default); free: the "
                        "girdle free of the humerus (myoarm_free.xml); upward: only the "
                        "scapula's upward rotation free (myoarm_upward.xml)")  # fmt: skip
    parser.add_argument("--output", type=Path, help="default: " + ", ".join(OUTPUTS.values()))
    args = parser.parse_args()
    output = args.output if args.output is not None else HERE / OUTPUTS[args.girdle]
    spec = build(args.girdle)
    spec.compile()
    xml = spec.to_xml()
    import myo_sim

    meshes = str(Path(myo_sim.MODELS_DIR))
    xml = re.sub(r'meshdir="[^"]*"', f'meshdir="{meshes}"', xml)
    xml = re.sub(r'texturedir="[^"]*"', f'texturedir="{meshes}"', xml)
    output.write_text(xml)
    check_keyframes(mujoco.MjModel.from_xml_path(str(output)))  # it loads, on its equalities
    print(f"wrote {output}")


if __name__ == "__main__":
    main()
