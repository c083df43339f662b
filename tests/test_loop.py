"""The robot's software runs against the robot interface alone: a fake robot that is not the
simulator drives posture solving, moving and looking; the simulated robot is one such robot."""

import numpy as np
import pytest

from bodyimage.control.controller import BodyImageController
from bodyimage.experiments.learning import (
    LR_DECAY_UPDATES,
    ONLINE_UPDATE,
    LearningConfig,
    task_targets,
)
from bodyimage.loop import (
    MuscleSensors,
    OnlineUpdater,
    PostureSolver,
    RobotInterface,
    TeacherCollector,
    look,
    move_to,
)
from bodyimage.robot.muscles import GeometricMuscleModel
from bodyimage.selfimage import PretrainConfig, Replay, TeacherData
from bodyimage.selfimage.screening import TeacherScreen
from bodyimage.selfimage.servo import ServoCalibration
from bodyimage.vision.consensus import FRAME_INTERVAL, ConsensusConfig, FrameConsensus
from bodyimage.vision.estimator import Estimate, HandEstimate, JointAngleEstimator, MarkerLayout
from selfimage_helpers import cache_dir, pretrained


class FakeRobot:
    """A robot of NumPy only: its muscles reach the commanded lengths, stretched 1 mm, at
    40 N; its camera sees a grey wall. It has the interface's methods and nothing else, and it
    logs every call."""

    __slots__ = ("_clock", "_lengths", "calls")

    def __init__(self, n_muscles: int):
        self._clock, self._lengths, self.calls = 0.0, np.full(n_muscles, 0.25), []

    @property
    def time(self) -> float:
        return self._clock

    def sensors(self) -> MuscleSensors:
        self.calls.append("sensors")
        n = len(self._lengths)
        stretched = self._lengths + 0.001
        return MuscleSensors(self._clock, stretched, np.full(n, 40.0), np.zeros(n, bool))

    def camera_image(self, width: int, height: int) -> np.ndarray:
        self.calls.append("camera")
        return np.full((height, width, 3), 128, np.uint8)

    def command_lengths(self, lengths: np.ndarray) -> None:
        self.calls.append("lengths")
        self._lengths = np.array(lengths, float)

    def command_tensions(self, tensions: np.ndarray) -> None:
        self.calls.append("tensions")

    def command_servos(self, angles: np.ndarray) -> None:
        self.calls.append("servos")

    def step(self, duration: float) -> None:
        self.calls.append(f"step {duration:.4f}")
        self._clock += duration


def test_the_fake_robot_and_the_simulated_one_are_robots():
    from bodyimage.sim.plant import Plant

    assert isinstance(FakeRobot(3), RobotInterface)
    plant = Plant(0, ideal=True, wheel="removed")
    assert isinstance(plant, RobotInterface)
    plant.close()
    assert not isinstance(object(), RobotInterface)


@pytest.fixture(scope="module")
def software(robot, request):
    image = pretrained(robot, cache_dir(request))
    estimator = JointAngleEstimator(robot, MarkerLayout.nominal(robot), 320, 240)
    consensus = FrameConsensus(estimator, ConsensusConfig(min_frames=2, max_frames=3))
    return image, BodyImageController(image, robot), consensus


def test_the_loop_moves_and_looks_through_the_interface_only(robot, software):
    image, controller, consensus = software
    fake = FakeRobot(robot.model.ntendon)
    rng = np.random.default_rng(0)
    (targets,) = task_targets(rng, 1, LearningConfig(offset_m=0.01, wheel_range_deg=10))
    theta = PostureSolver(robot).solve(targets)
    assert theta is not None
    cmd = move_to(fake, controller, theta, 1.0, refinements=2, refine_s=0.5)
    assert fake.calls == [
        "servos", "lengths", "step 1.0000",
        "sensors", "lengths", "step 0.5000",
        "sensors", "lengths", "step 0.5000",
    ]  # fmt: skip
    # The second command inverts the body image at the tensions the robot measured.
    measured = np.full(len(cmd.lengths), 40.0)
    np.testing.assert_array_equal(
        fake._lengths, controller.command(theta, measured_tensions=measured).lengths
    )
    # ... a real command: within 2 cm of the geometric model's lengths at θ*.
    assert np.abs(cmd.lengths - GeometricMuscleModel(robot).lengths(theta)).max() < 0.02
    fake.calls.clear()
    estimate, frames = look(fake, consensus, 320, 240)
    # A grey wall has no markers: no arm is estimated, and the robot was given the frames' time.
    assert all(hand.joints is None for hand in estimate.hands.values())
    assert len(frames) == 2 and fake.calls == ["camera", f"step {FRAME_INTERVAL:.4f}", "camera"]


def test_what_the_software_sees_goes_through_on_frame(robot, software):
    _, _, consensus = software
    fake, seen = FakeRobot(robot.model.ntendon), []

    def record(frame: np.ndarray) -> np.ndarray:
        seen.append(frame.mean())
        return np.zeros_like(frame)

    look(fake, consensus, 320, 240, on_frame=record)
    assert seen == [128.0, 128.0]



def test_the_loop_learns_from_what_the_robot_senses(robot, software):
    """The estimate → screen → teacher data → update cycle, on the fake robot's sensors and an
    estimate as vision would give it: nothing of the simulator is needed."""
    image = software[0].copy()
    controller = BodyImageController(image, robot)
    fake = FakeRobot(robot.model.ntendon)
    rng = np.random.default_rng(1)
    (targets,) = task_targets(rng, 1, LearningConfig(offset_m=0.01, wheel_range_deg=10))
    theta = PostureSolver(robot).solve(targets)
    move_to(fake, controller, theta, 1.0)
    sensors = fake.sensors()
    # Vision saw the left arm where the body image says it is; the right arm not at all.
    believed = image.joint_angles_qpos(sensors.lengths, sensors.tensions, base=theta)
    left = {j: float(believed[robot.qpos_index([j])[0]]) for j in robot.arm_joints("left")}
    estimate = Estimate(
        hands={
            "left": HandEstimate("left", None, None, left, None),
            "right": HandEstimate("right", None, None, None, "marker 2 not seen"),
        }
    )
    teacher = TeacherData.for_robot(robot)
    screen = TeacherScreen(image, robot)
    collector = TeacherCollector(robot, teacher, screen, ServoCalibration(image))
    q_est, usable = collector.keep(estimate, theta, sensors, round_index=0)
    assert usable == {"left": True, "right": False}
    assert len(teacher) == 1
    by_group = dict(zip(teacher.groups, teacher.valid[0], strict=True))
    assert by_group == {g.name: g.side == "left" for g in robot.groups.values()}
    left_arm = robot.qpos_index(robot.arm_joints("left"))
    np.testing.assert_allclose(q_est[left_arm], list(left.values()))
    # One online update trains on that sample and moves the image (here, barely: it agreed).
    replay = Replay.from_pretraining(robot, PretrainConfig(range_samples=500, task_samples=500))
    updater = OnlineUpdater(image, replay, ONLINE_UPDATE, lr_decay=LR_DECAY_UPDATES)
    report = updater.update(teacher, np.ones(len(teacher), bool))
    # Only the groups whose estimate was used train.
    assert {g for g, n in report.new_samples.items() if n} == {
        g.name for g in robot.groups.values() if g.side == "left"
    }
    assert updater.updates == 1 and updater.adam


def test_steering_runs_through_the_interface_only(robot, software):
    """The steering software on the fake robot: it reads the first frame (no hub there, so the
    nominal grips), then each tick commands lengths and servos, steps, senses, and at a camera
    tick looks; nothing else."""
    from bodyimage.loop import SteeringLoop, WheelSteering

    image = software[0]
    fake = FakeRobot(robot.model.ntendon)
    settings = SteeringLoop(0.02, camera_every=2, angle_gain=2.0, max_correction=0.1,
                            width=320, height=240)  # fmt: skip
    steering = WheelSteering(robot, image, PostureSolver(robot), settings, fake)
    assert steering.grips_at_zero == {"left": None, "right": None}
    assert fake.calls == ["camera", "sensors"]
    fake.calls.clear()
    first = steering.tick(fake, 0, target_angle=np.radians(2.0))
    second = steering.tick(fake, 1, target_angle=np.radians(2.0))
    assert fake.calls == [
        "lengths", "servos", "step 0.0200", "sensors", "camera",
        "lengths", "servos", "step 0.0200", "sensors",
    ]  # fmt: skip
    assert first.image is not None and first.measured_angle is None  # a grey wall: no hub
    assert second.image is None and steering.correction == 0.0
    # The wheel turned 2°: the targets are the nominal grips turned with it.
    from bodyimage.loop.steering import hand_targets
    from bodyimage.robot.wheel import WheelGeometry

    turned = hand_targets(WheelGeometry(), steering.grips_at_zero, np.radians(2.0))
    for side in robot.arms:
        np.testing.assert_array_equal(first.targets[side].position, turned[side].position)
