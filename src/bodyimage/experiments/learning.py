"""Online self-body-image learning on the simulated robot (paper §IV-B), measured.

Wheel removed, marker on its stand at the wheel's centre of rotation. Each round: hand targets
around the task (the grip points of the wheel turned to random angles, with offsets) → rhythm IK
→ θ* → commands through the current body image → the robot moves → measured muscle lengths and
tensions plus joint angles estimated from the head camera (object-relative) are teacher data →
the networks are updated with replay. Samples the estimator rejected are not used.

Metrics use the simulator's truth (this module is an experiment): on a fixed evaluation set of
hand targets, not used for training, the distance between target and reached ``hand_grip``
(median, mm) and the RMS error of the learned joints against θ* (deg).
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch

from bodyimage.control.controller import BodyImageController
from bodyimage.exceptions import BodyImageError, InvalidInputError, UnknownNameError
from bodyimage.experiments.posture_error import JointErrorSplit
from bodyimage.experiments.recording import TraceRecorder
from bodyimage.formats import FORMAT_VERSION
from bodyimage.io import atomic_write_bytes, atomic_write_json
from bodyimage.posture.rhythm import RhythmIK
from bodyimage.posture.target import HandTarget
from bodyimage.robot.model import SIDES, RobotModel
from bodyimage.robot.wheel import WheelGeometry
from bodyimage.selfimage.body_image import BodyImage
from bodyimage.selfimage.learning import Replay, TeacherData, UpdateConfig, update
from bodyimage.selfimage.pretrain import PretrainConfig, pretrain
from bodyimage.selfimage.servo import ServoCalibration
from bodyimage.sim.deform import DEFAULT_SEVERITY, check_severity
from bodyimage.sim.oracle import Oracle
from bodyimage.sim.plant import Plant
from bodyimage.trace import TRACE_FILE, Trace
from bodyimage.transforms import rotation_about
from bodyimage.vision.estimator import ESTIMATION_SOLVERS, JointAngleEstimator, MarkerLayout

STATE_FILE = "learning_state.json"
OPTIMIZER_FILE = "optimizer.pt"
#: Online updates decay their learning rate as lr / (1 + updates / LR_DECAY_UPDATES): early
#: updates move fast, later ones average out the teacher noise instead of chasing it.
LR_DECAY_UPDATES = 20.0

#: The loop's network update, every ``update_every`` postures: 30 Adam steps per group, the four
#: groups stacked into one step (about 40 ms here). Adam's moment estimates carry over from one
#: update to the next (on seeds 0-4: the same final error on average as a fresh Adam per update,
#: a smoother curve and a worst seed of 2.5 mm instead of 3.0 mm). Teacher data weigh 20x the
#: replayed geometric samples: the geometric model is wrong everywhere on the real robot (wire
#: stretch, paths), so replay only keeps far regions from drifting; it must not pull the task
#: region back.
ONLINE_UPDATE = UpdateConfig(
    epochs=30,
    max_steps=30,
    batch_new=8,
    batch_teacher=64,
    batch_geometric=64,
    lr=1e-3,
    geometric_weight=0.05,
)


@dataclass(frozen=True)
class LearningConfig:
    """Settings of a learning run.

    Attributes:
        postures: postures to collect in all.
        postures_per_round: postures between two evaluations (a row of the learning curve).
        update_every: postures between two network updates (online learning).
        eval_postures: evaluation postures (two hand targets each), fixed per seed.
        settle_s: time the robot gets to reach each commanded posture, s.
        refinements: re-commands at the measured tensions after settling (see :func:`move_to`).
        refine_s: time each refinement gets, s.
        servo_calibration: also learn the servo joints' offsets from the estimates
            (:class:`~bodyimage.selfimage.servo.ServoCalibration`).
        wheel_range_deg: training and evaluation targets lie on the rim turned within ±this.
        offset_m: largest position offset of a target from the rim, m (a box, per axis).
        tilt_deg: largest extra rotation of a target's orientation, deg.
        relative_to: ``object`` (the paper's estimate) or ``camera`` (the ablation).
        estimator_ik: the IK that turns a seen hand pose into teacher joint angles: ``rhythm``
            (the paper: the same IK as posture generation), ``scapula-fixed`` or ``plain``
            (ablations; ``vision.estimator.ESTIMATION_SOLVERS``).
        width, height: head-camera image size, px.
        severity: the simulated robot's severity (``sim.deform.DEFAULT_SEVERITY``; 0 = ideal).
    """

    postures: int = 300
    postures_per_round: int = 25
    update_every: int = 3
    eval_postures: int = 30
    settle_s: float = 1.0
    refinements: int = 2
    refine_s: float = 0.5
    servo_calibration: bool = True
    wheel_range_deg: float = 30.0
    offset_m: float = 0.025
    tilt_deg: float = 8.0
    relative_to: str = "object"
    estimator_ik: str = "rhythm"
    width: int = 960
    height: int = 720
    severity: float = DEFAULT_SEVERITY

    def __post_init__(self) -> None:
        object.__setattr__(self, "severity", check_severity(self.severity))
        if min(self.postures, self.postures_per_round, self.update_every, self.eval_postures) < 1:
            raise InvalidInputError(
                "postures, postures_per_round, update_every and eval_postures must be ≥ 1."
            )
        if self.estimator_ik not in ESTIMATION_SOLVERS:
            raise UnknownNameError("estimation IK", self.estimator_ik, ESTIMATION_SOLVERS)
        if self.relative_to not in ("object", "camera"):
            raise InvalidInputError(
                f"relative_to must be 'object' or 'camera'; got {self.relative_to!r}."
            )


def _small_rotation(rng: np.random.Generator, max_angle: float) -> np.ndarray:
    axis = rng.normal(size=3)
    return rotation_about(axis / np.linalg.norm(axis), rng.uniform(-max_angle, max_angle))


def task_targets(
    rng: np.random.Generator, n: int, config: LearningConfig, wheel: WheelGeometry | None = None
) -> list[dict[str, HandTarget]]:
    """``n`` pairs of hand targets around the grip points of the wheel turned to random angles."""
    wheel = wheel or WheelGeometry()
    out = []
    for _ in range(n):
        angle = np.radians(rng.uniform(-config.wheel_range_deg, config.wheel_range_deg))
        pair = {}
        for side in SIDES:
            pos = wheel.grip_point(side, angle) + rng.uniform(-config.offset_m, config.offset_m, 3)
            rot = _small_rotation(rng, np.radians(config.tilt_deg)) @ wheel.grip_rotation(
                side, angle
            )
            pair[side] = HandTarget.from_pose(side, pos, rot)
        out.append(pair)
    return out


def move_to(
    plant: Plant,
    controller: BodyImageController,
    theta: np.ndarray,
    duration: float,
    refinements: int = 0,
    refine_s: float = 0.5,
):
    """Command θ* through the body image, hold it for ``duration`` (s), then refine.

    Each refinement inverts the body image again at the tensions the muscles now carry
    (measured), instead of the planned holding tensions, and holds for ``refine_s``: under
    length control the plant, not the plan, decides the tensions (13 N apart at the median on
    seed 2), and the network's answer depends on them.

    No slack guard while learning: its corrections move the robot away from the posture being
    learned (measured on seed 0: 9.5 mm hand error after 100 postures with it, 4.3 mm without).
    Returns the last muscle command (lengths and the planned tensions).
    """
    cmd = controller.command(theta)
    plant.command_servos(cmd.servo_angles)
    plant.command_lengths(cmd.lengths)
    plant.step(duration)
    for _ in range(refinements):
        cmd = controller.command(theta, measured_tensions=plant.sensors().tensions)
        plant.command_lengths(cmd.lengths)
        plant.step(refine_s)
    return cmd


class PostureSolver:
    """Both arms' θ* for a pair of hand targets by the rhythm IK (None if unreachable)."""

    def __init__(self, robot: RobotModel, rhythm: RhythmIK | None = None):
        self.robot = robot
        self.rhythm = rhythm or RhythmIK()
        self._arm = {s: robot.qpos_index(robot.arm_joints(s)) for s in SIDES}

    def solve(self, targets: dict[str, HandTarget]) -> np.ndarray | None:
        q = self.robot.keyframe("initial")
        for side, target in targets.items():
            result = self.rhythm.solve(target)
            if not result.converged:
                return None
            q[self._arm[side]] = result.qpos[self._arm[side]]
        return q


def _save_optimizer(directory: Path, memory: dict) -> None:
    """Adam's state between updates, saved atomically beside the body image."""
    buf = io.BytesIO()
    torch.save({"|".join(key): value for key, value in memory.items()}, buf)
    atomic_write_bytes(directory / OPTIMIZER_FILE, buf.getvalue())


def _load_optimizer(directory: Path) -> dict:
    """The state saved by :func:`_save_optimizer` ({} if there is none)."""
    path = directory / OPTIMIZER_FILE
    if not path.is_file():
        return {}
    saved = torch.load(io.BytesIO(path.read_bytes()), weights_only=True)
    return {tuple(key.split("|")): value for key, value in saved.items()}


#: What :meth:`LearningRun.evaluate` measures (the geometric and the final rows carry them all).
EVALUATION_KEYS = (
    "hand_error_mm_median",
    "joint_error_deg_rms",
    "arm_joint_error_moving_hand_deg_rms",
    "arm_joint_error_null_space_deg_rms",
)


class LearningRun:
    """One seed's learning run on the simulated robot, resumable from its output folder.

    Args:
        seed: which simulated robot.
        output: folder for the body image, teacher data, metrics and plot.
        config: settings.
        pretrain_config: geometric pretraining settings.
        update_config: settings of each network update.
        cache_dir: pretraining cache (None: pretrain in memory).
        progress: called with (postures done, postures in all, message).
    """

    def __init__(
        self,
        seed: int,
        output: str | Path,
        config: LearningConfig | None = None,
        pretrain_config: PretrainConfig | None = None,
        update_config: UpdateConfig | None = None,
        cache_dir: str | Path | None = None,
        progress: Callable[[int, int, str], None] | None = None,
    ):
        self.seed = int(seed)
        self.output = Path(output)
        self.config = config or LearningConfig()
        self.pretrain_config = pretrain_config or PretrainConfig()
        self.update_config = update_config or ONLINE_UPDATE
        self.cache_dir = cache_dir
        self.progress = progress or (lambda done, total, msg: None)
        self.robot = RobotModel()
        self.posture = PostureSolver(self.robot)
        self._servo = self.robot.qpos_index([j for s in SIDES for j in self.robot.servo_joints(s)])
        self._learned = self.robot.qpos_index(
            [j for g in self.robot.groups.values() for j in g.joints]
        )
        self._arm = {s: self.robot.qpos_index(self.robot.arm_joints(s)) for s in SIDES}
        self._split = JointErrorSplit(self.robot)

    # ------------------------------------------------------------------ robot interaction
    def _new_plant(self) -> Plant:
        plant = Plant(self.seed, severity=self.config.severity, wheel="removed")
        plant.initial_posture()
        return plant

    def _move(self, plant: Plant, controller: BodyImageController, theta: np.ndarray):
        """Move to θ*; returns the last muscle command."""
        cfg = self.config
        return move_to(plant, controller, theta, cfg.settle_s, cfg.refinements, cfg.refine_s)

    def evaluate(self, plant: Plant, image: BodyImage, targets, thetas) -> dict[str, float]:
        """Hand error (median mm) and learned-joint error (RMS deg) on the evaluation set; the
        arms' joint error split into the part that moves the hand and the part in the hand's
        null space (``posture_error``)."""
        controller = BodyImageController(image, self.robot)
        oracle = Oracle(plant)
        hand, joint, moving, null = [], [], [], []
        for pair, theta in zip(targets, thetas, strict=True):
            self._move(plant, controller, theta)
            for side, target in pair.items():
                pos, _ = oracle.hand_pose(side)
                hand.append(1000.0 * float(np.linalg.norm(pos - target.position)))
            q_true = oracle.qpos_nominal_order()
            joint.append(q_true[self._learned] - theta[self._learned])
            for side in SIDES:
                arm = self._arm[side]
                a, b = self._split.split(theta, q_true[arm] - theta[arm], side)
                moving.append(a)
                null.append(b)
        joint = np.concatenate(joint)

        def rms_deg(x: list[np.ndarray]) -> float:
            return float(np.degrees(np.sqrt(np.mean(np.concatenate(x) ** 2))))

        return {
            "hand_error_mm_median": float(np.median(hand)),
            "joint_error_deg_rms": float(np.degrees(np.sqrt(np.mean(joint**2)))),
            "arm_joint_error_moving_hand_deg_rms": rms_deg(moving),
            "arm_joint_error_null_space_deg_rms": rms_deg(null),
        }

    # ------------------------------------------------------------------ the run
    def run(self, resume: bool = False) -> dict:
        """Pretrain, evaluate the geometric body image, learn in rounds; return the metrics."""
        cfg = self.config
        self.output.mkdir(parents=True, exist_ok=True)
        state_path = self.output / STATE_FILE
        geometric, _ = pretrain(self.robot, self.pretrain_config, self.cache_dir)
        rng_eval = np.random.default_rng([self.seed, 61])
        eval_targets, eval_thetas = [], []
        while len(eval_targets) < cfg.eval_postures:
            pair = task_targets(rng_eval, 1, cfg)[0]
            theta = self.posture.solve(pair)
            if theta is not None:
                eval_targets.append(pair)
                eval_thetas.append(theta)

        if resume and state_path.is_file():
            state = json.loads(state_path.read_text())
            if state.get("seed") != self.seed or state.get("config") != asdict(cfg):
                raise BodyImageError(
                    f"{self.output} holds a run with another seed or settings; use a new "
                    "--output or drop --resume."
                )
            image = BodyImage.load(self.output, self.robot)
            teacher = TeacherData.load(self.output / "teacher_data.npz", self.robot)
            adam_state = _load_optimizer(self.output)
            metrics = state["metrics"]
            trace_path = self.output / TRACE_FILE
            trace = Trace.read(trace_path) if trace_path.is_file() else Trace()
            self.progress(state["postures_seen"], cfg.postures, "resumed")
        else:
            image = geometric.copy()
            image.info["learned_on"] = {
                "seed": self.seed,
                "severity": cfg.severity,
                "relative_to": cfg.relative_to,
            }
            teacher = TeacherData.for_robot(self.robot)
            trace = Trace()
            adam_state = {}
            plant = self._new_plant()
            self.progress(0, cfg.postures, "evaluating the geometric body image")
            metrics = {
                "format_version": FORMAT_VERSION,
                "seed": self.seed,
                "severity": cfg.severity,
                "postures": cfg.postures,
                "relative_to": cfg.relative_to,
                "rounds": [],
                "geometric": self.evaluate(plant, geometric, eval_targets, eval_thetas),
                "final": None,
                # Where the initial-posture procedure left the robot against what the software
                # assumes (truth, for the metrics only).
                "calibration_error_deg": {
                    k: float(np.degrees(v)) for k, v in Oracle(plant).calibration_error().items()
                },
            }
            plant.close()
            state = {"seed": self.seed, "config": asdict(cfg), "postures_seen": 0, "updates": 0}

        replay = Replay.from_pretraining(self.robot, self.pretrain_config, seed=self.seed)
        rng = np.random.default_rng([self.seed, 17, state["postures_seen"]])
        plant = self._new_plant()
        estimator = JointAngleEstimator(
            self.robot,
            MarkerLayout.nominal(self.robot),
            cfg.width,
            cfg.height,
            posture=self.posture.rhythm,
            solver=cfg.estimator_ik,
        )
        seen = state["postures_seen"]
        controller = BodyImageController(image, self.robot)
        servo = ServoCalibration(image, counts=state.get("servo_samples"))
        record = TraceRecorder(self.robot, None)
        oracle = Oracle(plant)
        # Trace time runs on across a resume (the new plant's settling not counted).
        time_offset = trace.rows[-1]["time_s"] - plant.time if len(trace) else 0.0
        last_update = len(teacher)
        while seen < cfg.postures:
            round_index = len(metrics["rounds"])
            n_round = min(cfg.postures_per_round, cfg.postures - seen)
            done = 0
            while done < n_round:
                pair = task_targets(rng, 1, cfg)[0]
                theta = self.posture.solve(pair)
                if theta is None:
                    continue
                cmd = self._move(plant, controller, theta)
                sensors = plant.sensors()
                est = estimator.estimate(
                    plant.camera_image(cfg.width, cfg.height), relative_to=cfg.relative_to
                )
                q_est = self.robot.keyframe("initial")
                valid = {}
                for side in SIDES:
                    hand = est.hands[side]
                    ok = hand.joints is not None
                    if ok:
                        q_est = self.robot.as_qpos(hand.joints, q_est)
                        if cfg.servo_calibration:
                            servo.observe(side, q_est, theta)
                    valid[f"{side}_scapula"] = valid[f"{side}_arm"] = ok
                teacher.append(sensors.lengths, sensors.tensions, q_est, valid, round_index)
                estimate = q_est.copy()
                for side in SIDES:
                    if not valid[f"{side}_arm"]:
                        estimate[self.robot.qpos_index(self.robot.arm_joints(side))] = np.nan
                row = {
                    "time_s": time_offset + plant.time,
                    "posture": seen + done,
                    "round": round_index,
                }
                trace.append(
                    record.row(row, cmd.lengths, cmd.servo_angles, sensors, theta, oracle, estimate)
                )
                done += 1
                if (seen + done) % cfg.update_every == 0 or done == n_round:
                    new = np.arange(len(teacher)) >= last_update
                    lr = self.update_config.lr / (1.0 + state["updates"] / LR_DECAY_UPDATES)
                    update(
                        image,
                        teacher,
                        replay,
                        replace(self.update_config, lr=lr),
                        new=new,
                        optimizer_state=adam_state,
                    )
                    state["updates"] += 1
                    last_update = len(teacher)
                self.progress(seen + done, cfg.postures, f"round {round_index + 1}")
            seen += n_round
            teacher.save(self.output / "teacher_data.npz")
            trace.write(self.output / TRACE_FILE)
            metrics["trace"] = TRACE_FILE
            row = {"postures_seen": seen, "accepted": int(teacher.valid.all(axis=1).sum())}
            row.update(self.evaluate(plant, image, eval_targets, eval_thetas))
            metrics["rounds"].append(row)
            metrics["final"] = {k: row[k] for k in EVALUATION_KEYS}
            # Checkpoint: body image, then the state that points at it.
            image.save(self.output)
            _save_optimizer(self.output, adam_state)
            state.update(postures_seen=seen, metrics=metrics, servo_samples=servo.counts)
            atomic_write_json(state_path, state)
            atomic_write_json(self.output / "metrics.json", metrics)
        plant.close()
        from bodyimage.report.plots import plot_learning_curve

        plot_learning_curve(metrics, self.output / "learning_curve.png")
        atomic_write_json(self.output / "metrics.json", metrics)
        return metrics
