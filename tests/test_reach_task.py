"""The reach task on a robot that is not Kengoro (tests/data/other_robot, "tern"): the simulator
built from its description, the marker board and hand markers derived from it, vision that sees
them, targets the rhythm IK reaches, and online learning that corrects the geometric image
(docs/architecture.md, "Tasks")."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bodyimage.exceptions import InvalidInputError, ModelError
from bodyimage.experiments.learning import LearningConfig, LearningRun
from bodyimage.loop import PostureSolver
from bodyimage.loop.targets import reach_targets
from bodyimage.robot.model import RobotModel
from bodyimage.robot.reach import board_in_body, task_hand_marker
from bodyimage.selfimage import PretrainConfig
from bodyimage.sim.oracle import Oracle
from bodyimage.sim.plant import Plant
from bodyimage.vision.estimator import JointAngleEstimator, MarkerLayout
from robot_files import OTHER_TOML, other_copy
from selfimage_helpers import cache_dir

#: A small pretraining (seconds): what the tests need of it, not the default's accuracy.
SMALL = {"range_samples": 3000, "task_samples": 1500, "hidden": 32, "lbfgs_iterations": 300}


def tern_with(tmp_path, toml: str) -> RobotModel:
    """Tern with ``toml`` added at the end of its description."""
    return RobotModel.from_file(other_copy(tmp_path, (r"\Z", toml)))


@pytest.fixture(scope="module")
def tern() -> RobotModel:
    return RobotModel.from_file(OTHER_TOML)


@pytest.fixture(scope="module")
def placed(tern) -> Plant:
    plant = Plant(4, robot=tern, task="reach", wheel="none")
    plant.initial_posture()
    return plant


def test_any_robot_gets_the_generic_deformations_and_not_kengoros_own(tern, placed):
    report = placed.deformation
    sites = {s for path in ("cap_rear", "dorsal", "extensor") for s in (f"{path}_via",)}
    assert set(report.guides.sites) == sites  # the via points inside the muscles' paths
    assert "levator_origin" in report.via_point_offsets
    assert max(np.abs(v).max() for v in report.via_point_offsets.values()) > 0.0
    assert set(report.mass_scale) == {"girdle", "humerus", "ulna", "palm", "head"}
    assert set(report.frictionloss) == set(tern.joint_names)
    assert set(report.marker_pos_error) == {"right"}
    # Kengoro's own parts (its wraps, spine and neck, open shoulder joints) are not invented.
    assert report.wraps == {} and report.compliance == {} and report.joint_play == {}
    # The person's placement and the settling leave a calibration error, as on Kengoro.
    truth = placed.calibration_truth
    assert truth is not None and truth["speed"] < 0.05


def test_the_wheel_task_is_refused_for_another_robot(tern):
    with pytest.raises(ModelError, match="wheel task.*Kengoro only"):
        Plant(0, robot=tern)


def test_the_markers_are_derived_from_the_description(tern):
    board = board_in_body(tern)
    marker = task_hand_marker(tern, "right")
    assert marker.body == "palm" and marker.marker_id == 1
    # The board is across the image from the hand, at the hand's distance from the camera.
    hand = tern.site_pose(tern.keyframe("initial"), "grip")[0]
    assert board[1, 3] > 0.0 > hand[1]
    assert np.allclose(board[:3, :3] @ board[:3, :3].T, np.eye(3), atol=1e-12)


def test_the_head_camera_sees_the_hand_relative_to_the_board(tern, placed):
    estimator = JointAngleEstimator(tern, MarkerLayout.nominal(tern, "reach"), 960, 720)
    estimate = estimator.estimate(placed.camera_image(960, 720))
    hand = estimate.hands["right"]
    assert hand.reason is None and hand.joints is not None
    true_pos, _ = Oracle(placed).hand_pose("right")
    assert np.linalg.norm(hand.hand_in_body[:3, 3] - true_pos) < 0.004  # m


def test_reach_targets_are_reached_by_the_rhythm_ik(tern):
    solver = PostureSolver(tern)
    targets = reach_targets(tern, np.random.default_rng(0), 20)
    solved = [solver.solve(pair) for pair in targets]
    assert sum(q is not None for q in solved) >= 18
    for pair, q in zip(targets, solved, strict=True):
        if q is not None:
            pos, _ = tern.site_pose(q, "grip")
            assert np.linalg.norm(pos - pair["right"].position) < 1e-3


def test_learning_on_the_reach_task_corrects_the_geometric_image(tern, tmp_path, request):
    config = LearningConfig(postures=30, postures_per_round=15, eval_postures=8)
    run = LearningRun(
        2,
        tmp_path,
        config,
        pretrain_config=PretrainConfig.for_robot(tern, **SMALL),
        cache_dir=cache_dir(request),
        robot=tern,
        task="reach",
        warn=lambda message: None,  # the small pretraining's fit warning
    )
    result = run.run()
    assert run.identity()["task"] == "reach"  # a wheel checkpoint is not resumed as reach
    assert result.teacher_screening["accepted"] >= 20
    assert result.final.hand_error_mm_median < 0.8 * result.geometric.hand_error_mm_median
    assert (tmp_path / "metrics.json").is_file() and (tmp_path / "body_image.pt").is_file()


def test_a_description_declares_the_compliant_hinges_the_simulator_adds(tmp_path):
    """Tern's head on a compliant neck, as Kengoro's lumbar spine and neck are declared: the
    plant adds the hinges with their stiffness drawn about the description's."""
    neck = (
        "\n[simulator.compliance.neck]\nbody = \"head\"\n"
        "stiffness_Nm_per_rad = { pitch = 30.0, yaw = 20.0 }\ndamping_Nms_per_rad = 0.5\n"
    )
    plant = Plant(1, robot=tern_with(tmp_path, neck), task="reach", wheel="none")
    compliance = plant.deformation.compliance
    assert set(compliance) == {"neck_pitch", "neck_yaw"}
    assert 20.0 < compliance["neck_pitch"]["stiffness"] < 45.0  # 30 N m/rad, ±20 % per robot
    m, _ = plant.physics
    assert m.jnt_stiffness[m.joint("neck_yaw").id] == compliance["neck_yaw"]["stiffness"]
    plant.close()


@pytest.mark.parametrize(
    ("entry", "named"),
    [
        ('body = "tail"\nstiffness_Nm_per_rad = { pitch = 3.0 }\ndamping_Nms_per_rad = 0.5',
         "simulator.compliance.neck.body: 'tail' is no body"),
        ('body = "head"\nstiffness_Nm_per_rad = { twist = 3.0 }\ndamping_Nms_per_rad = 0.5',
         "simulator.compliance.neck.stiffness_Nm_per_rad.twist: unknown key"),
        ('body = "head"\nstiffness_Nm_per_rad = { pitch = -3.0 }\ndamping_Nms_per_rad = 0.5',
         "stiffness_Nm_per_rad.pitch: must be > 0"),
    ],
)  # fmt: skip
def test_a_wrong_compliance_entry_is_refused_by_its_key(tmp_path, entry, named):
    with pytest.raises((InvalidInputError, ModelError), match=named):
        robot = tern_with(tmp_path, f"\n[simulator.compliance.neck]\n{entry}\n")
        Plant(1, robot=robot, task="reach", wheel="none")


def test_a_description_declares_the_surfaces_its_wires_wrap_over(tmp_path):
    """Tern's elbow extensor over a cylinder at the elbow, declared as Kengoro's triceps are:
    the plant's tendon wraps over it; a wrap before a site its path lacks is refused."""
    wrap = (
        '\n[simulator.wraps.elbow]\nbody = "humerus"\nshape = "cylinder"\nradius_m = 0.02\n'
        "pos_m = [0.0, 0.0, -0.26]\nquat = [0.7071067811865476, -0.7071067811865476, 0.0, 0.0]\n"
        'half_length_m = 0.03\nmuscles = [{ muscle = "extensor", before = "extensor_insertion",'
        " side_radii = [-2.5, 0.0, 0.0] }]\n"
    )
    plant = Plant(1, robot=tern_with(tmp_path, wrap), task="reach", wheel="none")
    wrapped = plant.deformation.wraps["extensor"]
    assert (wrapped["geom"], wrapped["type"]) == ("elbow_wrap", "cylinder")
    assert wrapped["radius"] == 0.02  # no radius_std_m: no spread
    m, _ = plant.physics
    t = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, "extensor")
    kinds = m.wrap_type[m.tendon_adr[t] : m.tendon_adr[t] + m.tendon_num[t]]
    assert list(kinds).count(mujoco.mjtWrap.mjWRAP_CYLINDER) == 1
    plant.close()
    bad = wrap.replace('before = "extensor_insertion"', 'before = "flexor_insertion"')
    with pytest.raises(ModelError, match="simulator.wraps.elbow: muscle 'extensor'.*not a site"):
        Plant(1, robot=tern_with(tmp_path, bad), task="reach", wheel="none")


def test_a_description_declares_its_open_joints(tmp_path):
    """Tern's humerus on a shallow socket, declared as Kengoro's glenohumeral joints are: slides
    before the shoulder's rotations, and after the initial posture the head has moved on them."""
    play = (
        '\n[simulator.joint_play.glenohumeral]\nbody = "humerus"\n'
        "axes = { x = [1.0, 0.0, 0.0], y = [0.0, 1.0, 0.0], z = [0.0, 0.0, 1.0] }\n"
        "stiffness_N_per_m = { x = 2.0e4, y = 8.0e4, z = 2.0e4 }\nstop_m = 0.003\n"
        "moving_mass_kg = 0.8\n"
    )
    plant = Plant(1, robot=tern_with(tmp_path, play), task="reach", wheel="none")
    plant.initial_posture()
    m, d = plant.physics
    slides = [f"humerus_slide_{a}" for a in "xyz"]
    assert set(plant.deformation.joint_play) == set(slides)
    shift = np.array([d.qpos[m.jnt_qposadr[m.joint(n).id]] for n in slides])
    assert 1e-5 < np.linalg.norm(shift) < 0.003 * np.sqrt(3)
    plant.close()
