"""Accuracy of vision: object-relative vs camera-relative hand pose, and the hub wheel angle.

For each seed, the deformed robot takes postures around the steering grip (commanded with the
geometric lengths of random postures near keyframe ``initial``, wheel removed, marker on its
stand); the head camera's image goes through the estimator; the estimated hand poses are compared
with the simulator's truth. Then, with the wheel mounted and the hands off, the wheel is turned
by hand to known angles and the hub-marker angle is compared with the truth.
"""

from __future__ import annotations

import numpy as np

from bodyimage.robot.model import RobotModel, robot_or_default
from bodyimage.robot.muscles import GeometricMuscleModel
from bodyimage.sim.oracle import Oracle
from bodyimage.sim.plant import Plant
from bodyimage.sim.rig import turn_wheel_by_hand
from bodyimage.transforms import invert, rotation_angle
from bodyimage.vision.estimator import JointAngleEstimator, MarkerLayout
from bodyimage.vision.wheel_angle import WheelAngleMeter

# Spread of the postures around the grip (rad): what the learning experiment explores.
POSTURE_SPREAD = {
    "scapula": np.radians(4.0),
    "shoulder": np.radians(12.0),
    "elbow": np.radians(12.0),
    "servo": np.radians(10.0),
}


def posture_near_initial(robot: RobotModel, rng: np.random.Generator) -> np.ndarray:
    """A random full qpos around keyframe ``initial``, within limits."""
    q = robot.keyframe("initial")
    for name in robot.joint_names:
        part = name.split("_", 1)[1].split("_")[0]
        spread = POSTURE_SPREAD["servo" if part in ("forearm", "wrist") else part]
        i = robot.qpos_index(name)[0]
        q[i] += rng.uniform(-spread, spread)
    lim = robot.joint_limits()
    return np.clip(q, lim[:, 0], lim[:, 1])


def _rot_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(rotation_angle(a, b)))


def hand_pose_errors(
    seed: int,
    postures: int,
    width: int,
    height: int,
    settle_s: float = 0.6,
    robot: RobotModel | None = None,
) -> dict[str, list]:
    """Per-sample hand pose errors (object- and camera-relative) and rejection reasons
    (``robot`` default: Kengoro, the plant's robot)."""
    robot = robot_or_default(robot)
    muscles = GeometricMuscleModel(robot)
    plant = Plant(seed, wheel="removed", robot=robot)
    plant.initial_posture()
    oracle = Oracle(plant)
    estimator = JointAngleEstimator(robot, MarkerLayout.nominal(robot), width, height)
    servo_idx = robot.qpos_index(robot.servo_joint_names)
    rng = np.random.default_rng([seed, 5])
    out: dict[str, list] = {k: [] for k in ("obj_mm", "obj_deg", "cam_mm", "cam_deg", "joint_deg")}
    out["rejected"] = []
    for _ in range(postures):
        q = posture_near_initial(robot, rng)
        plant.command_lengths(muscles.lengths(q))
        plant.command_servos(q[servo_idx])
        plant.step(settle_s)
        est = estimator.estimate(plant.camera_image(width, height))
        truth_q = oracle.qpos_nominal_order()
        for side in robot.arms:
            h = est.hands[side]
            if h.joints is None:
                out["rejected"].append(h.reason)
                continue
            pos, rot = oracle.hand_pose(side)
            out["obj_mm"].append(1000 * float(np.linalg.norm(h.hand_in_body[:3, 3] - pos)))
            out["obj_deg"].append(_rot_angle_deg(h.hand_in_body[:3, :3], rot))
            cam = h.hand_in_body_camera_relative
            out["cam_mm"].append(1000 * float(np.linalg.norm(cam[:3, 3] - pos)))
            out["cam_deg"].append(_rot_angle_deg(cam[:3, :3], rot))
            idx = robot.qpos_index(list(h.joints))
            err = np.array(list(h.joints.values())) - truth_q[idx]
            out["joint_deg"].append(float(np.degrees(np.sqrt(np.mean(err**2)))))
    plant.close()
    return out


def wheel_angle_errors(
    seed: int, width: int, height: int, angles_deg=None, robot: RobotModel | None = None
) -> list[float]:
    """Hub-marker wheel angle minus the truth (deg) at wheel angles turned by hand (``robot``
    default: Kengoro)."""
    robot = robot_or_default(robot)
    plant = Plant(seed, wheel="mounted", robot=robot)
    oracle = Oracle(plant)
    estimator = JointAngleEstimator(robot, MarkerLayout.nominal(robot), width, height)
    layout = estimator.layout
    meter = WheelAngleMeter(
        layout.object_marker_id,
        (invert(estimator.camera_in_body_nominal) @ layout.object_in_body)[:3, :3],
    )
    angles = np.arange(-30.0, 31.0, 5.0) if angles_deg is None else np.asarray(angles_deg)
    turn_wheel_by_hand(plant, 0.0)
    meter.set_zero(estimator.detector.detect(plant.camera_image(width, height)))
    errors = []
    for a in angles:
        turn_wheel_by_hand(plant, np.radians(a))
        measured = meter.angle(estimator.detector.detect(plant.camera_image(width, height)))
        if measured is not None:
            errors.append(float(np.degrees(measured - oracle.wheel_angle())))
    plant.close()
    return errors


def run(
    seeds=(0, 1, 2, 3, 4),
    postures_per_seed: int = 20,
    width: int = 960,
    height: int = 720,
    robot: RobotModel | None = None,
) -> dict:
    """The issue-5 accuracy figures over ``seeds``; hand samples = 2 × postures per seed
    (``robot`` default: Kengoro)."""
    robot = robot_or_default(robot)
    per = [hand_pose_errors(s, postures_per_seed, width, height, robot=robot) for s in seeds]
    pool = {k: [v for p in per for v in p[k]] for k in per[0]}
    wheel = [e for s in seeds for e in wheel_angle_errors(s, width, height, robot=robot)]
    med = {k: float(np.median(pool[k])) for k in ("obj_mm", "obj_deg", "cam_mm", "cam_deg")}
    reasons: dict[str, int] = {}
    for r in pool["rejected"]:
        key = r.split(" (")[0]
        reasons[key] = reasons.get(key, 0) + 1
    return {
        "seeds": list(seeds),
        "resolution": [width, height],
        "hand_samples": len(pool["obj_mm"]),
        "rejected": len(pool["rejected"]),
        "rejection_reasons": reasons,
        "object_relative": {
            "position_error_mm_median": med["obj_mm"],
            "position_error_mm_p90": float(np.percentile(pool["obj_mm"], 90)),
            "orientation_error_deg_median": med["obj_deg"],
        },
        "camera_relative": {
            "position_error_mm_median": med["cam_mm"],
            "orientation_error_deg_median": med["cam_deg"],
        },
        "camera_to_object_error_ratio": med["cam_mm"] / med["obj_mm"],
        "estimated_joint_error_deg_rms_median": float(np.median(pool["joint_deg"])),
        "wheel_angle_rms_error_deg": float(np.sqrt(np.mean(np.square(wheel)))),
        "wheel_angle_samples": len(wheel),
    }
