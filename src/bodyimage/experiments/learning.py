"""Online self-body-image learning on the simulated robot (paper §IV-B), measured.

Wheel removed, marker on its stand at the wheel's centre of rotation. Each round: hand targets
around the task (the grip points of the wheel turned to random angles, with offsets) → rhythm IK
→ θ* → commands through the current body image → the robot moves → measured muscle lengths and
tensions plus joint angles estimated from the head camera (object-relative) are teacher data →
the networks are updated with replay. Samples the estimator rejected are not used, nor those
the screening rejects (each arm's estimate against the body image's prediction from the measured
lengths and tensions and against the commanded posture, with robust adaptive thresholds:
``selfimage.screening``); the rejections are counted per reason in metrics.json.

Metrics use the simulator's truth (this module is an experiment): on a fixed evaluation set of
hand targets, not used for training, the distance between target and reached ``hand_grip``
(median, mm) and the RMS error of the learned joints against θ* (deg).
"""

from __future__ import annotations

import io
import json
import warnings
import zipfile
import zlib
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from bodyimage.checkpoint import LINK as CHECKPOINT_LINK
from bodyimage.checkpoint import MANIFEST, read_checkpoint, write_checkpoint
from bodyimage.control.controller import BodyImageController
from bodyimage.exceptions import BodyImageError, InvalidInputError, UnknownNameError
from bodyimage.experiments.frame_faults import FrameLedger
from bodyimage.experiments.posture_error import JointErrorSplit
from bodyimage.experiments.recording import TraceRecorder
from bodyimage.experiments.results import LearningResult
from bodyimage.formats import FORMAT_VERSION, cut, excerpt
from bodyimage.io import atomic_write_json, json_bytes, json_loads, write_new_file
from bodyimage.loop import MuscleSensors, PostureSolver, look, move_to
from bodyimage.loop.learning import OnlineUpdater, TeacherCollector
from bodyimage.loop.targets import TargetSpread, reach_targets, wheel_targets
from bodyimage.posture import HandIK, RhythmIK
from bodyimage.posture.target import HandTarget
from bodyimage.robot.model import RobotModel, robot_or_default
from bodyimage.robot.reach import check_task
from bodyimage.robot.wheel import WheelGeometry
from bodyimage.selfimage.averaging import (
    weights_bytes,
    with_weights,
)
from bodyimage.selfimage.body_image import BodyImage, load_tensors
from bodyimage.selfimage.learning import Replay, TeacherData, UpdateConfig, UpdateReport
from bodyimage.selfimage.network import DEFAULT_NETWORK, network_type
from bodyimage.selfimage.pretrain import PretrainConfig, pretrain
from bodyimage.selfimage.screening import TeacherScreen
from bodyimage.selfimage.servo import ServoCalibration
from bodyimage.sim.camera_faults import FrameCorruptor, check_share
from bodyimage.sim.oracle import Oracle
from bodyimage.sim.plant import Plant
from bodyimage.sim.severity import DEFAULT_SEVERITY, check_severity
from bodyimage.sim.squeeze import FINGER_SQUEEZE, check_squeeze
from bodyimage.trace import TRACE_FILE, Trace, as_written
from bodyimage.vision.consensus import ConsensusConfig, FrameConsensus
from bodyimage.vision.estimator import (
    ANCHORED_SOLVERS,
    ESTIMATION_SOLVERS,
    Estimate,
    JointAngleEstimator,
    MarkerLayout,
)

#: Files of a learning checkpoint (``bodyimage.checkpoint``; the body image's own two files too).
STATE_FILE = "learning_state.json"
OPTIMIZER_FILE = "optimizer.pt"
#: The trained ("fast") weights of a run that averages its weights (``average_window``).
FAST_WEIGHTS_FILE = "fast_weights.pt"
PLANT_FILE = "plant.npz"
REPLAY_FILE = "replay.npz"
TEACHER_FILE = "teacher_data.npz"
#: Trace column (per arm) of the distance between the hand pose the teacher's estimate was
#: solved for and the true hand, mm: what the teacher's labels are worth at the hand (truth).
TEACHER_HAND_ERROR = "teacher_hand_error_true_mm"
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
    # A teacher sample off by more than 2° (the estimate's noise is about 1°) pulls linearly, not
    # quadratically: one that slipped through the screening cannot dominate an update.
    huber_delta=float(np.radians(2.0)),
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
        closed_loop: each refinement also corrects its aim by the body image's own estimate
            from the measured lengths and tensions (:func:`move_to`); False: the paper's
            open-loop length command.
        servo_calibration: also learn the servo joints' offsets from the estimates
            (:class:`~bodyimage.selfimage.servo.ServoCalibration`).
        wheel_range_deg: training and evaluation targets lie on the rim turned within ±this.
        offset_m: largest position offset of a target from the rim, m (a box, per axis).
        tilt_deg: largest extra rotation of a target's orientation, deg.
        relative_to: ``object`` (the paper's estimate) or ``camera`` (the ablation).
        estimator_ik: the IK that turns a seen hand pose into teacher joint angles: ``rhythm``
            (the paper: the same IK as posture generation), ``coupled-rhythm`` (the coupled
            rhythm procedure, posture/coupled.py, for posture generation and the teacher
            alike: the same IK), ``scapula-fixed`` or ``plain``
            (ablations), or ``anchored`` (the hand pose solved from, and pulled toward, the
            body image's prediction from the measured lengths and tensions; servo joints at
            their commands) and ``anchored-arm`` (the same, the servo joints held there)
            (``vision.estimator.ESTIMATION_SOLVERS``).
        width, height: head-camera image size, px.
        severity: the simulated robot's severity (``sim.deform.DEFAULT_SEVERITY``; 0 = ideal).
        screening: check every estimate against the body image's prediction and the commanded
            posture before using it (:mod:`bodyimage.selfimage.screening`); False: the ablation.
        tension_input: the body image maps (lengths, tensions) to joint angles (the paper);
            False: lengths only (the ablation; ``BodyImage.length_only``).
        warn_unusable: postures in a row without a usable estimate that give a warning.
        max_unusable: postures in a row without a usable estimate that end the run (error).
        min_frames, max_frames: head-camera frames per estimate; an arm's pose is used only
            once two frames agree (:mod:`bodyimage.vision.consensus`; ``min_frames`` 1: one
            frame, unchecked).
        corrupt_frames: share of camera frames corrupted before the software sees them
            (:mod:`bodyimage.sim.camera_faults`; a fault-injection experiment, 0 = off).
        replay_seed: seed of the replay's draws (None: the robot's seed); another value changes
            nothing but which replayed samples each update sees (run-to-run experiments).
        average_window: the robot uses the average of the trained weights over about this many
            updates (:mod:`bodyimage.selfimage.averaging`); 0: the weights of the last update.
        lr_decay_updates: the online updates' learning rate is lr / (1 + updates / this).
        grip_squeeze: the hands' squeeze on the wheel during the initial posture, N
            (``sim.squeeze.GRIP_SQUEEZE_RANGE``; the wheel is removed after it).
        network: the body image's network type (``selfimage.network.NETWORK_TYPES``), at its
            default size; the geometric pretraining is of that type.
    """

    postures: int = 300
    postures_per_round: int = 25
    update_every: int = 3
    eval_postures: int = 30
    settle_s: float = 1.0
    refinements: int = 2
    refine_s: float = 0.5
    closed_loop: bool = False
    servo_calibration: bool = True
    wheel_range_deg: float = TargetSpread.wheel_range_deg
    offset_m: float = TargetSpread.offset_m
    tilt_deg: float = TargetSpread.tilt_deg
    relative_to: str = "object"
    estimator_ik: str = "rhythm"
    width: int = 960
    height: int = 720
    severity: float = DEFAULT_SEVERITY
    screening: bool = True
    tension_input: bool = True
    warn_unusable: int = 5
    max_unusable: int = 30
    min_frames: int = 2
    max_frames: int = 4
    corrupt_frames: float = 0.0
    replay_seed: int | None = None
    average_window: int = 0
    lr_decay_updates: float = LR_DECAY_UPDATES
    grip_squeeze: float = FINGER_SQUEEZE
    network: str = DEFAULT_NETWORK

    def __post_init__(self) -> None:
        network_type(self.network)  # a known type, or refused by name
        object.__setattr__(self, "severity", check_severity(self.severity))
        object.__setattr__(self, "corrupt_frames", check_share(self.corrupt_frames))
        self.consensus()  # checks the frame counts
        if min(self.postures, self.postures_per_round, self.update_every, self.eval_postures) < 1:
            raise InvalidInputError(
                "postures, postures_per_round, update_every and eval_postures must be ≥ 1."
            )
        check_squeeze(self.grip_squeeze)  # in the finger motor's range
        if not self.lr_decay_updates > 0:
            raise InvalidInputError(
                f"lr_decay_updates must be a positive number; got {self.lr_decay_updates}."
            )
        if self.average_window < 0:
            raise InvalidInputError(
                f"average_window must be 0 (off) or a number of updates; got {self.average_window}."
            )
        if self.estimator_ik not in ESTIMATION_SOLVERS:
            raise UnknownNameError("estimation IK", self.estimator_ik, ESTIMATION_SOLVERS)
        if self.relative_to not in ("object", "camera"):
            raise InvalidInputError(
                f"relative_to must be 'object' or 'camera'; got {self.relative_to!r}."
            )

    def consensus(self) -> ConsensusConfig:
        """How the estimate uses its frames."""
        return ConsensusConfig(min_frames=self.min_frames, max_frames=self.max_frames)


def task_targets(
    rng: np.random.Generator,
    n: int,
    config: LearningConfig,
    wheel: WheelGeometry | None = None,
    sides: tuple[str, ...] = ("left", "right"),
) -> list[dict[str, HandTarget]]:
    """``n`` sets of hand targets around the rim as ``config`` spreads them
    (:func:`bodyimage.loop.targets.wheel_targets`)."""
    spread = TargetSpread(config.wheel_range_deg, config.offset_m, config.tilt_deg)
    return wheel_targets(rng, n, spread, wheel, sides)


def _npz_bytes(arrays: dict[str, np.ndarray], compressed: bool = False) -> bytes:
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays)
    return buf.getvalue()


def _npz_arrays(payload: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(payload), allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


#: What decoding a checkpoint file raises when its bytes are not what a run writes there (an
#: archive cut short, JSON of another shape, the state of another random generator). The manifest
#: holds each file's SHA-256, so such a file was written so on purpose, or by something else.
_DECODING_ERRORS = (
    ValueError,
    TypeError,
    AttributeError,
    KeyError,
    IndexError,
    EOFError,
    OSError,
    RecursionError,
    OverflowError,
    RuntimeError,
    zipfile.BadZipFile,
    zlib.error,  # a compressed archive (the plant's) whose data is damaged
)


@contextmanager
def _decoding(path: Path | str, what: str) -> Iterator[None]:
    """Within the block, what decoding the checkpoint file ``path`` (a ``what``) raises on bytes
    it cannot use becomes one line naming the file; bodyimage's own errors pass as they are
    where they name it, and are prefixed by its name where they do not (the plant snapshot's
    and the replay's readers know no file)."""
    try:
        yield
    except BodyImageError as exc:
        if Path(path).name in str(exc):
            raise
        raise InvalidInputError(f"{path} cannot be read as {what}: {exc}") from exc
    except _DECODING_ERRORS as exc:
        raise InvalidInputError(
            f"{path} cannot be read as {what}: it is truncated or damaged."
        ) from exc


#: The parts of ``learning_state.json`` and the JSON type of each (``LearningRun._checkpoint``).
_STATE_PARTS = {
    "counters": dict,
    "servo": dict,
    "screen": dict,
    "rng": dict,
    "faults_rng": dict,
    "ledger": dict,
    "metrics": dict,
}


def _read_state(payload: bytes, path: Path | str) -> dict:
    """The learning state of a checkpoint: a JSON object with every part of :data:`_STATE_PARTS`,
    each of its type, and metrics with a list of rounds; else one line naming the file."""
    with _decoding(path, "a learning state (JSON)"):
        state = json_loads(payload)  # NaN or Infinity: damage (a run writes none)
    if not isinstance(state, dict):
        raise InvalidInputError(f"{path} holds {excerpt(state)}, not a learning state (an object).")
    wrong = [
        f"{key} {'missing' if key not in state else 'is not an object'}"
        for key, kind in _STATE_PARTS.items()
        if not isinstance(state.get(key), kind)
    ]
    if not wrong and not isinstance(state["metrics"].get("rounds"), list):
        wrong = ["metrics.rounds is not a list"]
    if wrong:
        raise InvalidInputError(f"{path} is not a learning state: {', '.join(wrong)}.")
    return state


def _optimizer_bytes(memory: dict) -> bytes:
    """Adam's state between updates (``{group: selfimage.learning.adam_state}``) as bytes,
    canonically: the tensors flat by path, everything else as one JSON text. (Pickling the
    state directly gives bytes that depend on which Python objects happen to be shared: a state
    loaded from a checkpoint would not save to the same bytes as the state it was saved from.)"""
    tensors: dict[str, torch.Tensor] = {}

    def plain(value, path: str):
        if torch.is_tensor(value):
            tensors[path] = value.detach().clone().contiguous()
            return {"tensor": path}
        if isinstance(value, dict):
            return {"dict": [[plain(k, f"{path}/k{i}"), plain(v, f"{path}/{i}")]
                             for i, (k, v) in enumerate(value.items())]}  # fmt: skip
        if isinstance(value, list | tuple):
            kind = "list" if isinstance(value, list) else "tuple"
            return {kind: [plain(v, f"{path}/{i}") for i, v in enumerate(value)]}
        return {"value": value}

    meta = plain(dict(memory), "")
    buf = io.BytesIO()
    torch.save({"meta": json.dumps(meta, sort_keys=True), "tensors": tensors}, buf)
    return buf.getvalue()


def _optimizer_from(payload: bytes, path: Path | str) -> dict:
    saved = load_tensors(payload, path)
    tensors = saved["tensors"]

    def back(node):
        ((kind, value),) = node.items()
        if kind == "tensor":
            return tensors[value]
        if kind == "dict":
            return {back(k): back(v) for k, v in value}
        if kind in ("list", "tuple"):
            items = [back(v) for v in value]
            return items if kind == "list" else tuple(items)
        return value

    return back(json_loads(saved["meta"]))


#: What :meth:`LearningRun.evaluate` measures (the geometric and the final rows carry them all).
EVALUATION_KEYS = (
    "hand_error_mm_median",
    "joint_error_deg_rms",
    "arm_joint_error_moving_hand_deg_rms",
    "arm_joint_error_null_space_deg_rms",
)


def _settings_differences(saved: dict, current: dict, prefix: str = "") -> list[str]:
    """``name = saved there, current here`` for every setting that differs (nested dicts
    flattened), each value quoted by an excerpt (a manifest's value can be anything)."""
    out = []
    for key in sorted(set(saved) | set(current), key=str):
        a, b = saved.get(key, "(none)"), current.get(key, "(none)")
        if isinstance(a, dict) and isinstance(b, dict):
            out += _settings_differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(
                f"{prefix}{cut(str(key), 40)} = {excerpt(a, 40)} there, {excerpt(b, 40)} here"
            )
    return out


def _ledger_problems(saved: dict, fresh: dict, prefix: str = "ledger.") -> list[str]:
    """What keeps the frame ledger of a learning state from being one a run counts (one line
    each; empty if nothing): the keys of a fresh ledger's, each a count (a whole number of at
    least 0) where a fresh one has a count, a number of at least 0 where it has a number, and of
    the same make where it has a table."""
    if sorted(saved, key=str) != sorted(fresh):
        keys = excerpt(sorted(saved, key=str))
        return [f"{prefix[:-1]} has the keys {keys}, not {excerpt(sorted(fresh))}"]
    out = []
    for key, template in fresh.items():
        value = saved[key]
        if isinstance(template, dict):
            out += (
                _ledger_problems(value, template, f"{prefix}{key}.")
                if isinstance(value, dict)
                else [f"{prefix}{key} = {excerpt(value)}, not a table"]
            )
        elif isinstance(value, bool) or not isinstance(value, type(template) | int) or value < 0:
            out.append(f"{prefix}{key} = {excerpt(value)}, not a count")
    return out


@dataclass
class _RunState:
    """Everything a learning run carries from one posture to the next (what a checkpoint holds).

    ``counters``: postures seen, network updates, postures in a row without a usable estimate;
    ``servo``: the servo calibration's counts and history; ``screen``: the screening's state;
    ``trace``: one row per posture (``bodyimage.trace``); ``faults``: the camera-fault stream
    (its draws happen with every frame, corrupted or not) and ``ledger`` its bookkeeping;
    ``fast``: the trained weights when the robot uses their average (``image``), else None.
    """

    image: BodyImage
    teacher: TeacherData
    adam: dict
    metrics: dict
    counters: dict
    servo: dict
    screen: dict
    rng: np.random.Generator
    replay: Replay
    plant: Plant
    trace: Trace
    faults: np.random.Generator
    ledger: FrameLedger
    fast: BodyImage | None = None


@dataclass
class _Tools:
    """The robot's software during a learning run: vision, control, screening, calibration,
    and the recorder and oracle of the metrics."""

    estimator: JointAngleEstimator
    consensus: FrameConsensus
    corruptor: FrameCorruptor
    controller: BodyImageController
    collector: TeacherCollector
    updater: OnlineUpdater
    record: TraceRecorder
    oracle: Oracle

    @property
    def servo(self) -> ServoCalibration:
        return self.collector.servo

    @property
    def screen(self) -> TeacherScreen:
        return self.collector.screen


def _outcomes(est, usable: dict[str, bool]) -> dict[str, str | None]:
    """Per arm, why its sample was not used (``experiments.frame_faults.OUTCOMES``; None: it
    was). An arm without agreeing frames either had a pose in some frame (no agreement) or in
    none (not in view, which the ledger skips)."""
    out: dict[str, str | None] = {}
    for side, hand in est.hands.items():
        if usable[side]:
            out[side] = None
        elif hand.joints is not None:
            out[side] = "screening"
        elif side in est.frames:
            out[side] = "estimate"
        else:
            out[side] = "no_agreement"
    return out


def _teacher_hand_error(trace: Trace, sides: tuple[str, ...]) -> dict[str, float | int | None]:
    """Median and count of the teacher's hand errors (mm, truth) over the used estimates."""
    values = [
        row[f"{TEACHER_HAND_ERROR}.{side}"]
        for row in trace.rows
        for side in sides
        if row.get(f"{TEACHER_HAND_ERROR}.{side}") is not None
    ]
    return {"median": float(np.median(values)) if values else None, "samples": len(values)}


@dataclass(frozen=True)
class ScreenEvent:
    """One arm's estimate at one posture and what the screening made of it (for observers).

    Attributes:
        posture: the posture's index in the run.
        side: the arm.
        estimated: whether vision gave the arm an estimate at all.
        accepted: whether it is used as teacher data.
        q_est: the estimated full qpos (rad; the other arm's joints as estimated or at keyframe
            ``initial``).
        theta: the commanded posture θ* (rad).
        sensors: the reading the estimate is paired with.
        screen: the run's screening, after this check (its thresholds have moved).
        limits_before: each check's threshold before this check, rad.
        oracle: the simulator's truth (for the experiment's metrics only).
    """

    posture: int
    side: str
    estimated: bool
    accepted: bool
    q_est: np.ndarray
    theta: np.ndarray
    sensors: MuscleSensors
    screen: TeacherScreen
    limits_before: dict[str, float]
    oracle: Oracle


class LearningObserver:
    """Public hooks into a :class:`LearningRun`, for studies and instruments (as dm_control's
    composer calls its observers): override what you need; the run calls each observer's hook
    in order. A hook that raises stops the run there (its last checkpoint is kept)."""

    def before_look(self, plant: Plant, posture: int) -> None:
        """The robot holds posture ``posture`` and is about to take its frames."""

    def frame_seen(self, image: np.ndarray, posture: int) -> None:
        """A head-camera frame (RGB, as the software sees it: after any injected fault) taken
        at posture ``posture``; it must not be changed."""

    def after_look(self, estimate: Estimate, posture: int) -> Estimate:
        """What vision estimated; the estimate returned is what the run uses (a fault
        injector returns a changed one)."""
        return estimate

    def screened(self, event: ScreenEvent) -> None:
        """One arm's estimate was screened."""

    def after_update(self, image: BodyImage, report: UpdateReport) -> None:
        """The body image after a network update; it must not be changed."""


class LearningRun:
    """One seed's learning run on the simulated robot, resumable from its output folder.

    Args:
        seed: which simulated robot.
        output: folder for the body image, teacher data, metrics and plot.
        config: settings.
        pretrain_config: geometric pretraining settings (default:
            ``PretrainConfig.for_robot(robot)``).
        update_config: settings of each network update.
        cache_dir: pretraining cache (None: pretrain in memory).
        progress: called with (postures done, postures in all, message).
        warn: called with a warning for the user (default: ``warnings.warn``).
        robot: the nominal robot (default: Kengoro, the plant's robot).
        after_update: called with the body image and the update's report after every network
            update (e.g. to record the weights as they evolve); it must not change the image.
        observers: :class:`LearningObserver` hooks, called in order.
        task: ``wheel`` (Kengoro's: the initial posture on the wheel, which is then removed, its
            marker on a stand; targets around the rim) or ``reach`` (any robot: the marker board
            of ``robot.reach`` as the object; targets from postures around ``initial``,
            ``loop.targets.reach_targets``).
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
        warn: Callable[[str], None] | None = None,
        robot: RobotModel | None = None,
        after_update: Callable[[BodyImage, UpdateReport], None] | None = None,
        observers: Sequence[LearningObserver] = (),
        task: str = "wheel",
    ):
        self.task = check_task(task)
        self.robot = robot_or_default(robot)
        if self.task == "wheel":
            self.robot.require_kengoro("Learning on the wheel task")
        self.after_update = after_update
        self.observers = tuple(observers)
        self.seed = int(seed)
        self.warn = warn or (lambda message: warnings.warn(message, stacklevel=2))
        self.output = Path(output)
        self.config = config or LearningConfig()
        self.pretrain_config = pretrain_config or PretrainConfig.for_robot(
            self.robot, network=self.config.network
        )
        if self.pretrain_config.network != self.config.network:
            raise InvalidInputError(
                f"The learning run's network is {self.config.network!r}, its pretraining's "
                f"{self.pretrain_config.network!r}."
            )
        self.update_config = update_config or ONLINE_UPDATE
        self.cache_dir = cache_dir
        self.progress = progress or (lambda done, total, msg: None)
        procedure = "coupled" if self.config.estimator_ik == "coupled-rhythm" else "paper"
        self.posture = PostureSolver(self.robot, RhythmIK(HandIK(self.robot), procedure=procedure))
        self._servo = self.robot.qpos_index(self.robot.servo_joint_names)
        self._learned = self.robot.qpos_index(self.robot.learned_joint_names)
        self._arm = {s: self.robot.qpos_index(self.robot.arm_joints(s)) for s in self.robot.arms}
        self._split = JointErrorSplit(self.robot)
        replay_seed = self.config.replay_seed
        self._replay_seed = self.seed if replay_seed is None else int(replay_seed)

    # ------------------------------------------------------------------ robot interaction
    def new_plant(self) -> Plant:
        """The run's robot, freshly built and placed by the initial-posture procedure."""
        plant = Plant(
            self.seed,
            severity=self.config.severity,
            wheel="removed" if self.task == "wheel" else "none",
            robot=self.robot,
            grip_squeeze=self.config.grip_squeeze,
            task=self.task,
        )
        plant.initial_posture()
        return plant

    def move(self, plant: Plant, controller: BodyImageController, theta: np.ndarray):
        """Move to θ* as the run does (its settling and refinements); returns the last muscle
        command."""
        cfg = self.config
        return move_to(
            plant, controller, theta, cfg.settle_s, cfg.refinements, cfg.refine_s, cfg.closed_loop
        )

    def evaluate(self, plant: Plant, image: BodyImage, targets, thetas) -> dict[str, float]:
        """Hand error (median mm) and learned-joint error (RMS deg) on the evaluation set; the
        arms' joint error split into the part that moves the hand and the part in the hand's
        null space (``posture_error``)."""
        controller = BodyImageController(image, self.robot)
        oracle = Oracle(plant)
        hand, joint, moving, null = [], [], [], []
        for pair, theta in zip(targets, thetas, strict=True):
            self.move(plant, controller, theta)
            for side, target in pair.items():
                pos, _ = oracle.hand_pose(side)
                hand.append(1000.0 * float(np.linalg.norm(pos - target.position)))
            q_true = oracle.qpos_nominal_order()
            joint.append(q_true[self._learned] - theta[self._learned])
            for side in self.robot.arms:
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
    def identity(self) -> dict:
        """What a checkpoint must have been made with to be resumed by this run (the task only
        where it is not the wheel, so that the wheel's checkpoints stay as they were)."""
        identity = {
            "seed": self.seed,
            "config": asdict(self.config),
            "update": asdict(self.update_config),
            "pretrain": self.pretrain_config.as_dict(),
        }
        if self.task != "wheel":
            identity["task"] = self.task
        return identity

    def targets(self, rng: np.random.Generator) -> dict[str, HandTarget]:
        """One set of hand targets of the run's task (one per arm, body frame)."""
        if self.task == "reach":
            return reach_targets(self.robot, rng, 1)[0]
        return task_targets(rng, 1, self.config, sides=self.robot.arms)[0]

    def new_replay(self) -> Replay:
        """The replay of the pretraining samples, as a run starts it."""
        return Replay.from_pretraining(self.robot, self.pretrain_config, seed=self._replay_seed)

    def evaluation_set(self) -> tuple[list, list]:
        """The evaluation postures of this seed: (hand-target pairs, their θ* by the rhythm IK),
        the same in every run of the seed."""
        cfg = self.config
        rng_eval = np.random.default_rng([self.seed, 61])
        targets, thetas = [], []
        while len(targets) < cfg.eval_postures:
            pair = self.targets(rng_eval)
            theta = self.posture.solve(pair)
            if theta is not None:
                targets.append(pair)
                thetas.append(theta)
        return targets, thetas

    def _start(self, geometric: BodyImage, eval_targets, eval_thetas) -> _RunState:
        """A new run: the geometric body image evaluated on a freshly placed robot."""
        cfg = self.config
        image = geometric.copy() if cfg.tension_input else geometric.length_only()
        image.info["learned_on"] = {
            "seed": self.seed,
            "severity": cfg.severity,
            "relative_to": cfg.relative_to,
        }
        plant = self.new_plant()
        self.progress(0, cfg.postures, "evaluating the geometric body image")
        metrics = {
            "format_version": FORMAT_VERSION,
            "seed": self.seed,
            "severity": cfg.severity,
            "postures": cfg.postures,
            "relative_to": cfg.relative_to,
            "rounds": [],
            "warnings": [],
            "geometric": self.evaluate(plant, image, eval_targets, eval_thetas),
            "final": None,
            # Where the initial-posture procedure left the robot against what the software
            # assumes (truth, for the metrics only).
            "calibration_error_deg": {
                k: float(np.degrees(v)) for k, v in Oracle(plant).calibration_error().items()
            },
        }
        plant.close()
        return _RunState(
            image=image,
            teacher=TeacherData.for_robot(self.robot),
            adam={},
            metrics=metrics,
            counters={"postures_seen": 0, "updates": 0, "unusable_in_a_row": 0},
            servo={"counts": {}, "history": {}},
            screen={},
            rng=np.random.default_rng([self.seed, 17]),
            replay=self.new_replay(),
            plant=self.new_plant(),
            trace=Trace(),
            faults=np.random.default_rng([self.seed, 29]),
            ledger=FrameLedger(),
            fast=image.copy() if cfg.average_window else None,
        )

    def _checkpoint(self, run: _RunState) -> None:
        """Commit everything a resume needs as one unit (``bodyimage.checkpoint``)."""
        state = {
            "counters": run.counters,
            "servo": run.servo,
            "screen": run.screen,
            "rng": run.rng.bit_generator.state,
            "faults_rng": run.faults.bit_generator.state,
            "ledger": run.ledger.counts,
            "metrics": run.metrics,
        }
        files = {
            STATE_FILE: json_bytes(state),
            OPTIMIZER_FILE: _optimizer_bytes(run.adam),
            PLANT_FILE: _npz_bytes(run.plant.snapshot(), compressed=True),
            REPLAY_FILE: _npz_bytes(run.replay.state()),
        }
        if run.fast is not None:
            files[FAST_WEIGHTS_FILE] = weights_bytes(run.fast)

        def write(folder: Path) -> None:
            for name, payload in files.items():
                write_new_file(folder / name, payload)
            run.image.save(folder)
            run.teacher.save(folder / TEACHER_FILE)
            run.trace.write(folder / TRACE_FILE)

        meta = {**self.identity(), "postures_seen": run.counters["postures_seen"]}
        write_checkpoint(self.output, write, meta)

    def _resume(self, eval_targets, eval_thetas) -> _RunState | None:
        """The run as its last checkpoint left it (None: there is none)."""
        found = read_checkpoint(self.output)
        if found is None:
            return None
        meta, files = found
        where = self.output / CHECKPOINT_LINK
        self._refuse_other_settings(meta, files, where)
        try:
            # The files are named without the folder, which the message names first.
            state = _read_state(files[STATE_FILE], STATE_FILE)
            image = self._checkpoint_image(where)
            with _decoding(TEACHER_FILE, "teacher data"):
                teacher = TeacherData.load(where / TEACHER_FILE, self.robot)
            with _decoding(TRACE_FILE, "a trace"):
                trace = Trace.read(where / TRACE_FILE) if TRACE_FILE in files else None
            if trace is not None and not files[TRACE_FILE].endswith(b"\n"):
                raise InvalidInputError(f"{TRACE_FILE} is truncated: its last row has no end.")
            problems = self._counter_problems(state, meta, teacher, trace)
            problems += _ledger_problems(state["ledger"], FrameLedger().counts)
            if problems:
                more = f"; and {len(problems) - 3} more" if len(problems) > 3 else ""
                raise InvalidInputError(
                    f"the counters of {STATE_FILE} are impossible for this run: "
                    f"{'; '.join(problems[:3])}{more}."
                )
            with _decoding(OPTIMIZER_FILE, "an optimizer state"):
                adam = _optimizer_from(files[OPTIMIZER_FILE], OPTIMIZER_FILE)
            unknown = sorted(set(adam) - set(self.robot.groups))
            if unknown:
                raise InvalidInputError(
                    f"{OPTIMIZER_FILE} holds the optimizer state of {unknown}, no group of this "
                    "robot (a checkpoint of another version or robot)"
                )
            replay = self.new_replay()
            with _decoding(REPLAY_FILE, "a replay state"):
                replay.set_state(_npz_arrays(files[REPLAY_FILE]))
            plant = self.new_plant()
            with _decoding(PLANT_FILE, "a plant snapshot"):
                plant.restore(_npz_arrays(files[PLANT_FILE]))
            fast = self._fast_weights(files, image, where) if self.config.average_window else None
            rng, faults = np.random.default_rng(), np.random.default_rng()
            with _decoding(STATE_FILE, "a learning state (its random generators' states)"):
                rng.bit_generator.state = state["rng"]
                faults.bit_generator.state = state["faults_rng"]
        except BodyImageError as exc:
            raise InvalidInputError(f"checkpoint {where} cannot be resumed: {exc}") from exc
        self.progress(state["counters"]["postures_seen"], self.config.postures, "resumed")
        return _RunState(
            image=image,
            teacher=teacher,
            adam=adam,
            metrics=state["metrics"],
            counters=state["counters"],
            servo=state["servo"],
            screen=state["screen"],
            rng=rng,
            replay=replay,
            plant=plant,
            trace=Trace() if trace is None else trace,
            faults=faults,
            ledger=FrameLedger(state["ledger"]),
            fast=fast,
        )

    def _refuse_other_settings(self, meta: dict, files: dict, where: Path) -> None:
        """Refuse a checkpoint of a run with other settings, or one that lacks a file."""
        differences = _settings_differences(
            {k: meta.get(k) for k in self.identity()}, self.identity()
        )
        if differences:
            shown = [differences[0]]  # as many as fit in 200 characters, and how many more
            for item in differences[1:]:
                if len("; ".join([*shown, item])) > 200:
                    break
                shown.append(item)
            more = len(differences) - len(shown)
            raise InvalidInputError(
                f"{where / MANIFEST} records a run with other settings ({'; '.join(shown)}"
                f"{f'; and {more} more' if more else ''}); use the same settings, a new --output, "
                "or drop --resume."
            )
        for name in (STATE_FILE, OPTIMIZER_FILE, PLANT_FILE, REPLAY_FILE, TEACHER_FILE):
            if name not in files:
                raise InvalidInputError(f"checkpoint {where} lacks {name}.")

    def _checkpoint_image(self, where: Path) -> BodyImage:
        """The checkpoint's body image, of this run's network type."""
        image = BodyImage.load(where, self.robot)
        kinds = sorted({net.kind for net in image.networks.values()})
        if kinds != [self.config.network]:
            raise InvalidInputError(
                f"checkpoint {where} holds a body image of network type {', '.join(kinds)}; "
                f"this run asks for {self.config.network} (--network)"
            )
        return image

    @staticmethod
    def _fast_weights(files: dict, image: BodyImage, where: Path) -> BodyImage:
        """The trained (fast) weights of an averaging run's checkpoint, on ``image``'s networks."""
        if FAST_WEIGHTS_FILE not in files:
            raise InvalidInputError(f"checkpoint {where} lacks {FAST_WEIGHTS_FILE}.")
        # Read once here for its refusals, which name the file; with_weights reads it again.
        load_tensors(files[FAST_WEIGHTS_FILE], FAST_WEIGHTS_FILE)
        with _decoding(FAST_WEIGHTS_FILE, "network weights"):
            return with_weights(image, files[FAST_WEIGHTS_FILE])

    def _counter_problems(
        self, state: dict, meta: dict, teacher: TeacherData, trace: Trace | None
    ) -> list[str]:
        """What makes the counters of a checkpoint's learning state impossible for this run (one
        line each; empty if nothing): a checkpoint is committed at the end of each round, with
        one teacher sample and one trace row per posture seen, at most one network update per
        posture, and fewer postures in a row without a usable estimate than stop the run."""
        cfg, counters = self.config, state["counters"]
        names = ("postures_seen", "updates", "unusable_in_a_row")
        if sorted(counters) != sorted(names):
            return [f"the counters are {excerpt(sorted(counters))}, not {list(names)}"]
        bad = [
            f"{k} = {excerpt(counters[k])}"
            for k in names
            if isinstance(counters[k], bool) or not isinstance(counters[k], int) or counters[k] < 0
        ]
        if bad:
            return [f"{', '.join(bad)}: a counter is a whole number of at least 0"]
        seen, updates, unusable = (counters[k] for k in names)
        # Quoted cut short: a tampered counter may be an integer of any length.
        said_seen, said_updates, said_unusable = (excerpt(counters[k], 24) for k in names)
        per_round = cfg.postures_per_round
        problems = []
        if seen > cfg.postures:
            problems.append(f"postures_seen = {said_seen}, more than the run's {cfg.postures}")
        elif seen % per_round and seen != cfg.postures:
            problems.append(
                f"postures_seen = {said_seen} ends no round ({per_round} postures each)"
            )
        if seen != meta.get("postures_seen"):
            problems.append(
                f"postures_seen = {said_seen}, the manifest says "
                f"{excerpt(meta.get('postures_seen'))}"
            )
        rounds = len(state["metrics"]["rounds"])
        if rounds != -(-seen // per_round):
            problems.append(f"{rounds} rounds in the metrics after {said_seen} postures")
        if updates > seen:
            problems.append(f"updates = {said_updates}, more than the postures seen")
        if unusable > seen or unusable >= cfg.max_unusable:
            problems.append(
                f"unusable_in_a_row = {said_unusable}, more than the postures seen or the "
                f"{cfg.max_unusable} that stop the run"
            )
        muscles, joints, groups = len(teacher.muscles), len(teacher.joints), len(teacher.groups)
        shapes = {
            "lengths": (seen, muscles),
            "tensions": (seen, muscles),
            "qpos": (seen, joints),
            "valid": (seen, groups),
            "rounds": (seen,),
        }
        found = {k: getattr(teacher, k).shape for k in shapes}
        off = [f"{k} {found[k]}" for k in shapes if found[k] != shapes[k]]
        if off:
            problems.append(f"{TEACHER_FILE} holds {', '.join(off)}, not one sample a posture seen")
        if trace is not None and len(trace.rows) != seen:
            problems.append(f"{TRACE_FILE} has {len(trace.rows)} rows, one a posture")
        return problems

    def _look(
        self,
        plant: Plant,
        consensus: FrameConsensus,
        corruptor: FrameCorruptor,
        anchor: np.ndarray | None = None,
        posture: int = 0,
    ):
        """The estimate of the posture the robot holds, from frames ``FRAME_INTERVAL`` apart
        (the robot holds its commands meanwhile): the estimate, each frame's hand poses, and
        per frame its fault (None: clean) and, for a corrupted one, the clean image (for the
        metrics only). ``anchor``: the robot's belief, for the ``anchored`` estimation IK;
        ``posture``: the posture's index, for the observers' ``frame_seen``."""
        cfg = self.config
        faults: list = []

        def corrupt(clean: np.ndarray) -> np.ndarray:
            image, fault = corruptor(clean)
            faults.append((fault, None if fault is None else clean))
            for observer in self.observers:
                observer.frame_seen(image, posture)
            return image

        est, frames = look(
            plant, consensus, cfg.width, cfg.height, cfg.relative_to, anchor, on_frame=corrupt
        )
        return est, frames, faults

    def _count_unusable(self, run: _RunState, usable: bool, screen: TeacherScreen) -> None:
        """Warn after ``warn_unusable`` postures in a row without a usable estimate; stop the run
        with an error after ``max_unusable``."""
        cfg, counters = self.config, run.counters
        counters["unusable_in_a_row"] = 0 if usable else counters["unusable_in_a_row"] + 1
        n = counters["unusable_in_a_row"]
        if n and n % cfg.warn_unusable == 0 and n < cfg.max_unusable:
            message = (
                f"{n} postures in a row without a usable estimate (rejections so far: "
                f"{screen.rejected}); learning is not getting teacher data."
            )
            run.metrics.setdefault("warnings", []).append(
                {"postures_seen": counters["postures_seen"], "message": message}
            )
            self.warn(message)
        if n >= cfg.max_unusable:
            raise BodyImageError(
                f"Stopped: {n} postures in a row without a usable estimate from vision "
                f"(rejected arm estimates so far: {screen.rejected}). Check that the head camera "
                "sees the hand and object markers; the last checkpoint is kept."
            )

    def _write_outputs(self, run: _RunState) -> None:
        """The run's results in the output folder (each file atomically), from its state."""
        run.image.save(self.output)
        run.teacher.save(self.output / TEACHER_FILE)
        run.trace.write(self.output / TRACE_FILE)
        atomic_write_json(self.output / "metrics.json", run.metrics)

    def run(self, resume: bool = False) -> LearningResult:
        """Pretrain, evaluate the geometric body image, learn in rounds; return the result (its
        ``to_json`` is metrics.json).

        A checkpoint is committed after every round; with ``resume`` the run continues from the
        last one exactly as it would have gone on without the interruption.
        """
        cfg = self.config
        self.output.mkdir(parents=True, exist_ok=True)
        geometric, _ = pretrain(self.robot, self.pretrain_config, self.cache_dir)
        eval_targets, eval_thetas = self.evaluation_set()
        run = self._resume(eval_targets, eval_thetas) if resume else None
        if run is None:
            run = self._start(geometric, eval_targets, eval_thetas)
        tools = self._tools(run)
        counters = run.counters
        last_update = len(run.teacher)
        while counters["postures_seen"] < cfg.postures:
            seen = counters["postures_seen"]
            round_index = len(run.metrics["rounds"])
            n_round = min(cfg.postures_per_round, cfg.postures - seen)
            done = 0
            while done < n_round:
                theta = self.posture.solve(self.targets(run.rng))
                if theta is None:
                    continue
                self._learn_posture(run, tools, theta, seen + done, round_index)
                done += 1
                if (seen + done) % cfg.update_every == 0 or done == n_round:
                    self._update(run, tools, np.arange(len(run.teacher)) >= last_update)
                    last_update = len(run.teacher)
                self.progress(seen + done, cfg.postures, f"round {round_index + 1}")
            counters["postures_seen"] = seen + n_round
            self._close_round(run, tools, eval_targets, eval_thetas)
        run.plant.close()
        from bodyimage.report.plots import plot_learning_curve

        self._write_outputs(run)
        plot_learning_curve(run.metrics, self.output / "learning_curve.png")
        return LearningResult.from_json(run.metrics)

    def _tools(self, run: _RunState) -> _Tools:
        """What the robot's software uses during the run, on the run's body image and state."""
        cfg = self.config
        estimator = JointAngleEstimator(
            self.robot,
            MarkerLayout.nominal(self.robot, self.task),
            cfg.width,
            cfg.height,
            posture=self.posture.rhythm,
            solver=cfg.estimator_ik,
        )
        screen = TeacherScreen(run.image, self.robot, state=run.screen)
        counts, history = run.servo["counts"], run.servo["history"]
        servo = ServoCalibration(run.image, counts=counts, history=history)
        return _Tools(
            estimator=estimator,
            consensus=FrameConsensus(estimator, cfg.consensus()),
            corruptor=FrameCorruptor(cfg.corrupt_frames, run.faults),
            controller=BodyImageController(run.image, self.robot),
            collector=TeacherCollector(
                self.robot, run.teacher, screen, servo, cfg.screening, cfg.servo_calibration
            ),
            updater=OnlineUpdater(
                run.image,
                run.replay,
                self.update_config,
                cfg.lr_decay_updates,
                adam=run.adam,
                updates=run.counters["updates"],
                fast=run.fast,
                average_window=cfg.average_window,
            ),
            record=TraceRecorder(self.robot, None),
            oracle=Oracle(run.plant),
        )

    def _learn_posture(
        self, run: _RunState, tools: _Tools, theta: np.ndarray, posture: int, round_index: int
    ) -> None:
        """Move to θ*, estimate the posture from the head camera, screen each arm's estimate
        and keep it as teacher data; one row of the trace and of the frame ledger."""
        cfg, plant = self.config, run.plant
        cmd = self.move(plant, tools.controller, theta)
        sensors = plant.sensors()
        anchor = None
        if cfg.estimator_ik in ANCHORED_SOLVERS:  # what the robot believes it holds (no truth)
            anchor = run.image.joint_angles_qpos(sensors.lengths, sensors.tensions, base=theta)
        for observer in self.observers:
            observer.before_look(plant, posture)
        est, frames, faults = self._look(plant, tools.consensus, tools.corruptor, anchor, posture)
        for observer in self.observers:
            est = observer.after_look(est, posture)
        on_screened = None
        if self.observers:

            def on_screened(side, estimated, usable, q_est, theta, sensors, before):
                event = ScreenEvent(
                    posture, side, estimated, usable, q_est.copy(), theta, sensors,
                    tools.screen, before, tools.oracle,
                )  # fmt: skip
                for observer in self.observers:
                    observer.screened(event)

        q_est, usable = tools.collector.keep(est, theta, sensors, round_index, on_screened)
        truth = [
            (f, None if f is None else tools.estimator.observe(c, relative_to=cfg.relative_to))
            for f, c in faults
        ]
        run.ledger.record(truth, frames, est.frames, _outcomes(est, usable))
        estimate = q_est.copy()
        for side in self.robot.arms:
            if not usable[side]:
                estimate[self._arm[side]] = np.nan
        row = {
            "time_s": plant.time,  # a resumed plant goes on with its own clock
            "posture": posture,
            "round": round_index,
        }
        for side in self.robot.arms:  # how far the teacher saw the hand from where it is (truth)
            error = None
            if usable[side]:
                seen = self.robot.site_pose(q_est, self.robot.hand_site(side))[0]
                distance = 1000.0 * float(np.linalg.norm(seen - tools.oracle.hand_pose(side)[0]))
                # As the trace file keeps it: metrics.json's median is the same after a resume.
                error = as_written(distance)
            row[f"{TEACHER_HAND_ERROR}.{side}"] = error
        run.trace.append(
            tools.record.row(
                row, cmd.lengths, cmd.servo_angles, sensors, theta, tools.oracle, estimate
            )
        )
        self._count_unusable(run, any(usable.values()), tools.screen)

    def _update(self, run: _RunState, tools: _Tools, new: np.ndarray) -> None:
        """One online update of the body image on the teacher samples ``new`` (a mask)."""
        report = tools.updater.update(run.teacher, new)
        run.counters["updates"] = tools.updater.updates
        if self.after_update is not None:
            self.after_update(run.image, report)
        for observer in self.observers:
            observer.after_update(run.image, report)

    def _close_round(self, run: _RunState, tools: _Tools, eval_targets, eval_thetas) -> None:
        """Evaluate (a row of the learning curve), then commit a checkpoint and the outputs."""
        screen, metrics = tools.screen, run.metrics
        row = {
            "postures_seen": run.counters["postures_seen"],
            "accepted": int(run.teacher.valid.all(axis=1).sum()),
            "rejected_arms": dict(screen.rejected),
        }
        row.update(self.evaluate(run.plant, run.image, eval_targets, eval_thetas))
        metrics["rounds"].append(row)
        metrics["final"] = {k: row[k] for k in EVALUATION_KEYS}
        metrics["trace"] = TRACE_FILE
        metrics["teacher_screening"] = screen.summary()
        metrics["teacher_hand_error_mm"] = _teacher_hand_error(run.trace, self.robot.arms)
        metrics["frames"] = run.ledger.summary()
        run.servo = {"counts": dict(tools.servo.counts), "history": tools.servo.history}
        run.screen = screen.state()
        self._checkpoint(run)
        self._write_outputs(run)
