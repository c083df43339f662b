"""RobotModel: the names of docs/architecture.md, keyframes, limits, groups and errors."""

import mujoco
import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError, ModelError, UnknownNameError
from bodyimage.robot.model import RobotModel

DESIGN_JOINTS = [
    f"{side}_{j}"
    for side in ("left", "right")
    for j in (
        "scapula_roll",
        "scapula_pitch",
        "scapula_yaw",
        "shoulder_roll",
        "shoulder_pitch",
        "shoulder_yaw",
        "elbow_pitch",
        "forearm_yaw",
        "wrist_roll",
        "wrist_pitch",
    )
]
DESIGN_SCAPULA_MUSCLES = [
    "rhomboid",
    "trapezius_upper",
    "trapezius_middle",
    "serratus_anterior",
    "trapezius_lower_1",
    "trapezius_lower_2",
]
DESIGN_ARM_MUSCLES = [
    "deltoid_anterior",
    "deltoid_middle",
    "deltoid_posterior",
    "teres_major",
    "subscapularis",
    "supraspinatus",
    "infraspinatus",
    "biceps",
    "triceps_long",
    "brachialis",
    "triceps_lateral",
]


def test_every_design_name_exists(robot):
    assert sorted(robot.joint_names) == sorted(DESIGN_JOINTS)
    expected = {
        f"{s}_{m}" for s in ("left", "right") for m in DESIGN_SCAPULA_MUSCLES + DESIGN_ARM_MUSCLES
    }
    assert set(robot.muscle_names) == expected
    assert len(robot.muscle_names) == 34
    for side in ("left", "right"):
        robot.site_id(f"{side}_hand_grip")
    assert "torso" in robot.body_names
    import mujoco

    assert mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_CAMERA, "head_camera") >= 0


def test_groups_match_design(robot):
    assert set(robot.groups) == {"left_scapula", "right_scapula", "left_arm", "right_arm"}
    for side in ("left", "right"):
        scap, arm = robot.group(f"{side}_scapula"), robot.group(f"{side}_arm")
        assert scap.muscles == tuple(f"{side}_{m}" for m in DESIGN_SCAPULA_MUSCLES)
        assert scap.joints == tuple(f"{side}_scapula_{a}" for a in ("roll", "pitch", "yaw"))
        assert arm.muscles == tuple(f"{side}_{m}" for m in DESIGN_ARM_MUSCLES)
        assert arm.joints == tuple(
            f"{side}_{j}"
            for j in ("shoulder_roll", "shoulder_pitch", "shoulder_yaw", "elbow_pitch")
        )


@pytest.mark.parametrize("key", ["home", "initial"])
def test_keyframes_within_limits(robot, key):
    q = robot.keyframe(key)
    lim = robot.joint_limits()
    assert np.all(q >= lim[:, 0]) and np.all(q <= lim[:, 1]), key


def test_initial_keyframe_is_the_steering_posture(robot):
    from bodyimage.robot.wheel import WheelGeometry

    wheel = WheelGeometry()
    q = robot.keyframe("initial")
    for side in ("left", "right"):
        pos, rot = robot.site_pose(q, f"{side}_hand_grip")
        assert np.linalg.norm(pos - wheel.grip_point(side)) < 1e-4
        cos = (np.trace(rot.T @ wheel.grip_rotation(side)) - 1) / 2
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))) < 0.05
        scapula = robot.qpos_index([f"{side}_scapula_{a}" for a in ("roll", "pitch", "yaw")])
        assert np.all(q[scapula] == 0.0)


def test_sides_mirror_each_other(robot, muscles):
    """The same joint values on both sides give mirrored hands and equal muscle lengths."""
    rng = np.random.default_rng(0)
    lim = robot.joint_limits(robot.arm_joints("left"))
    left, right = (
        robot.qpos_index(robot.arm_joints("left")),
        robot.qpos_index(robot.arm_joints("right")),
    )
    for _ in range(5):
        q = np.zeros(robot.model.nq)
        q[left] = q[right] = rng.uniform(lim[:, 0], lim[:, 1])
        pl, _ = robot.site_pose(q, "left_hand_grip")
        pr, _ = robot.site_pose(q, "right_hand_grip")
        np.testing.assert_allclose(pl, pr * [1, -1, 1], atol=1e-12)
        ll = muscles.lengths(q, robot.group("left_arm").muscles)
        lr = muscles.lengths(q, robot.group("right_arm").muscles)
        np.testing.assert_allclose(ll, lr, atol=1e-12)


def test_human_like_dimensions_and_masses(robot):
    q = robot.keyframe("home")
    q[:] = 0.0
    import mujoco

    data = mujoco.MjData(robot.model)
    mujoco.mj_kinematics(robot.model, data)
    pos = {
        b: data.xpos[robot.body_id(b)]
        for b in ("left_upper_arm", "left_forearm", "left_hand", "right_upper_arm")
    }
    assert np.linalg.norm(pos["left_forearm"] - pos["left_upper_arm"]) == pytest.approx(0.28)
    assert np.linalg.norm(pos["left_hand"] - pos["left_forearm"]) == pytest.approx(0.25)
    assert 0.30 < np.linalg.norm(pos["left_upper_arm"] - pos["right_upper_arm"]) < 0.40
    m = robot.model.body_mass
    arm = sum(m[robot.body_id(f"left_{b}")] for b in ("upper_arm", "forearm", "radius", "hand"))
    assert 2.0 < arm < 4.0  # one arm ~5 % of 56.5 kg, plus actuators


def test_unknown_names_are_named(robot):
    with pytest.raises(UnknownNameError, match="left_elbow_yaw.*left_elbow_pitch"):
        robot.qpos_index("left_elbow_yaw")
    with pytest.raises(UnknownNameError, match="deltoid"):
        robot.muscle_index("left_deltoid")
    with pytest.raises(UnknownNameError, match="keyframe 'sitting'"):
        robot.keyframe("sitting")
    with pytest.raises(UnknownNameError, match="muscle group"):
        robot.group("left_leg")
    with pytest.raises(UnknownNameError, match="side 'middle'"):
        robot.arm_joints("middle")


def test_bad_inputs_and_models(robot, tmp_path):
    with pytest.raises(InvalidInputError, match=r"shape \(N, 20\)"):
        robot.check_qpos(np.zeros(7))
    with pytest.raises(InvalidInputError, match="NaN"):
        robot.check_qpos(np.full(20, np.nan))
    with pytest.raises(ModelError, match="not found"):
        RobotModel(tmp_path / "missing.xml")
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body name='torso'/></worldbody></mujoco>")
    with pytest.raises(ModelError, match="lacks the joint"):
        RobotModel(broken)


def test_kinematic_skeleton_has_the_same_kinematics(robot):
    skeleton = robot.kinematic_skeleton
    assert (skeleton.nq, skeleton.nbody, skeleton.ntendon, skeleton.ngeom) == (
        robot.model.nq,
        robot.model.nbody,
        0,
        0,
    )
    np.testing.assert_array_equal(skeleton.jnt_range, robot.model.jnt_range)
    lim = robot.joint_limits()
    full, bare = mujoco.MjData(robot.model), mujoco.MjData(skeleton)
    for q in np.random.default_rng(3).uniform(lim[:, 0], lim[:, 1], (20, robot.model.nq)):
        full.qpos[:], bare.qpos[:] = q, q
        mujoco.mj_kinematics(robot.model, full)
        mujoco.mj_kinematics(skeleton, bare)
        np.testing.assert_array_equal(bare.xpos, full.xpos)
        for side in ("left", "right"):
            a = robot.site_id(f"{side}_hand_grip")
            b = mujoco.mj_name2id(skeleton, mujoco.mjtObj.mjOBJ_SITE, f"{side}_hand_grip")
            np.testing.assert_array_equal(bare.site_xpos[b], full.site_xpos[a])
            np.testing.assert_array_equal(bare.site_xmat[b], full.site_xmat[a])
