"""Online learning of the body image from teacher data (paper §IV-B, after [kawaharazuka2019long]).

Teacher samples are (measured muscle lengths, measured tensions, joint angles estimated from
vision). An update runs a few epochs of Adam per group on the new samples mixed with replayed
earlier teacher samples and with geometric pretraining samples, so that the rest of the
workspace is not forgotten. Geometric samples whose joint angles lie within
``exclusion_radius`` of any teacher sample are not replayed there: near teacher data the teacher
is right and the geometric model is what is being corrected.

The loop that produces teacher data (rhythm IK → command → plant → vision) plugs in as::

    teacher = TeacherData.for_robot(robot)            # or TeacherData.load(path, robot)
    replay = Replay.from_pretraining(robot)
    for round_ in ...:
        for target in targets:
            ...                                       # command, settle, measure, estimate
            teacher.append(lengths, tensions, qpos_hat, valid={group: accepted}, round_=round_)
        teacher.save(path)
        update(body_image, teacher, replay)
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

from bodyimage.exceptions import InvalidInputError
from bodyimage.formats import excerpt
from bodyimage.io import atomic_write_bytes
from bodyimage.robot.model import RobotModel
from bodyimage.selfimage.body_image import BodyImage
from bodyimage.selfimage.network import DTYPE, GroupNetwork, OneHiddenLayer, hidden_and_output
from bodyimage.selfimage.pretrain import PretrainConfig, training_samples
from bodyimage.selfimage.samples import GroupSamples

TEACHER_FORMAT = "bodyimage.teacher_data.v1"

#: Online updates train in float32 (weights and Adam's state) and write the result back to the
#: float64 networks: each update rounds the weights by a relative 6e-8, far below the 1e-3 rad
#: the teacher data resolve; 20 % faster here than float64.
TRAIN_DTYPE = torch.float32

#: Adam's constants (torch's defaults), with the learning rate of :class:`UpdateConfig`.
ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8


class TeacherData:
    """Teacher samples accumulated over learning rounds; appendable, saved atomically as npz.

    Each sample holds every muscle's measured length (m) and tension (N), the estimated full
    qpos (rad), the round it was collected in, and per group whether the estimate was accepted
    (rejected groups of a sample are never used for training).

    Args:
        muscles: muscle names in tendon order.
        joints: joint names in qpos order.
        groups: group names in the order of the ``valid`` columns.
    """

    def __init__(self, muscles: tuple[str, ...], joints: tuple[str, ...], groups: tuple[str, ...]):
        self.muscles, self.joints, self.groups = tuple(muscles), tuple(joints), tuple(groups)
        nm, nj, ng = len(muscles), len(joints), len(groups)
        self.lengths = np.zeros((0, nm))
        self.tensions = np.zeros((0, nm))
        self.qpos = np.zeros((0, nj))
        self.valid = np.zeros((0, ng), dtype=bool)
        self.rounds = np.zeros(0, dtype=np.int64)

    @classmethod
    def for_robot(cls, robot: RobotModel) -> TeacherData:
        """Empty teacher data with the robot's names."""
        return cls(robot.muscle_names, robot.joint_names, tuple(robot.groups))

    def __len__(self) -> int:
        return len(self.rounds)

    def append(
        self,
        lengths: np.ndarray,
        tensions: np.ndarray,
        qpos: np.ndarray,
        valid: dict[str, bool] | np.ndarray | bool = True,
        round_: int = 0,
    ) -> None:
        """Append one sample ((n,) arrays) or a batch ((N, n) arrays).

        Args:
            lengths: measured muscle lengths, tendon order, m.
            tensions: measured tensions, N.
            qpos: estimated joint angles, full qpos, rad.
            valid: per group acceptance: a ``{group: bool}`` dict (missing groups rejected),
                an (N, n_groups) / (n_groups,) bool array, or one bool for all groups.
            round_: learning round the samples belong to.

        A sample with any non-finite value is rejected for every group.
        """
        lengths = np.atleast_2d(np.asarray(lengths, dtype=float))
        tensions = np.atleast_2d(np.asarray(tensions, dtype=float))
        qpos = np.atleast_2d(np.asarray(qpos, dtype=float))
        n = len(lengths)
        if (
            lengths.shape != (n, len(self.muscles))
            or tensions.shape != lengths.shape
            or qpos.shape != (n, len(self.joints))
        ):
            raise InvalidInputError(
                f"Teacher samples need lengths and tensions of shape (N, {len(self.muscles)}) and "
                f"qpos of shape (N, {len(self.joints)}); got {lengths.shape}, {tensions.shape}, "
                f"{qpos.shape}."
            )
        if isinstance(valid, dict):
            unknown = sorted(set(valid) - set(self.groups))
            if unknown:
                raise InvalidInputError(f"Unknown groups {unknown}; known: {list(self.groups)}.")
            v = np.array([[bool(valid.get(g, False)) for g in self.groups]] * n)
        else:
            v = np.broadcast_to(np.asarray(valid, dtype=bool), (n, len(self.groups))).copy()
        finite = (
            np.isfinite(lengths).all(1) & np.isfinite(tensions).all(1) & np.isfinite(qpos).all(1)
        )
        v &= finite[:, None]
        self.lengths = np.concatenate([self.lengths, lengths])
        self.tensions = np.concatenate([self.tensions, tensions])
        self.qpos = np.concatenate([self.qpos, np.where(np.isfinite(qpos), qpos, 0.0)])
        self.valid = np.concatenate([self.valid, v])
        self.rounds = np.concatenate([self.rounds, np.full(n, int(round_), dtype=np.int64)])

    def group_samples(
        self, robot: RobotModel, group: str, mask: np.ndarray | None = None
    ) -> tuple[GroupSamples, np.ndarray]:
        """Accepted samples of one group (optionally only where ``mask``), and their indices."""
        g = robot.group(group)
        keep = self.valid[:, self.groups.index(group)].copy()
        if mask is not None:
            keep &= mask
        idx = np.flatnonzero(keep)
        mi, qi = robot.muscle_index(g.muscles), robot.qpos_index(g.joints)
        return (
            GroupSamples(
                self.lengths[idx][:, mi], self.tensions[idx][:, mi], self.qpos[idx][:, qi]
            ),
            idx,
        )

    def save(self, path: str | Path) -> Path:
        """Write all samples to ``path`` (npz) atomically."""
        import io

        buf = io.BytesIO()
        np.savez(
            buf,
            format=np.array(TEACHER_FORMAT),
            muscles=np.array(self.muscles),
            joints=np.array(self.joints),
            groups=np.array(self.groups),
            lengths=self.lengths,
            tensions=self.tensions,
            qpos=self.qpos,
            valid=self.valid,
            rounds=self.rounds,
        )
        return atomic_write_bytes(Path(path), buf.getvalue())

    def _problems(self) -> list[str]:
        """What no teacher data that :meth:`append` built can hold (empty if nothing): arrays of
        another type or shape than one row a sample, an accepted sample that is not finite."""
        n = len(self.rounds) if self.rounds.ndim == 1 else -1
        shapes = {
            "lengths": ("f", (n, len(self.muscles))),
            "tensions": ("f", (n, len(self.muscles))),
            "qpos": ("f", (n, len(self.joints))),
            "valid": ("b", (n, len(self.groups))),
            "rounds": ("iu", (n,)),
        }
        wrong = [
            f"{key} {a.dtype} {a.shape}"
            for key, (kinds, shape) in shapes.items()
            if (a := getattr(self, key)).dtype.kind not in kinds or a.shape != shape
        ]
        if wrong:
            return [f"arrays of another type or shape than one row a sample: {', '.join(wrong)}"]
        used = self.valid.any(axis=1)
        bad = [
            key
            for key in ("lengths", "tensions", "qpos")
            if not np.isfinite(getattr(self, key)[used]).all()
        ]
        return [f"accepted samples with non-finite {', '.join(bad)}"] if bad else []

    @classmethod
    def load(cls, path: str | Path, robot: RobotModel | None = None) -> TeacherData:
        """Read teacher data saved by :meth:`save`; with ``robot``, check the names match.

        Raises:
            InvalidInputError: naming the file, if it is not teacher data, its arrays are not
                one row a sample of the right type, an accepted sample is not finite (a sample
                with a non-finite value is never accepted), or the names differ from the robot's.
        """
        path = Path(path)
        if not path.is_file():
            raise InvalidInputError(f"Teacher data file {path} not found.")
        with np.load(path, allow_pickle=False) as f:
            if str(f["format"]) != TEACHER_FORMAT:
                raise InvalidInputError(f"{path} is not teacher data ({TEACHER_FORMAT}).")
            data = cls(
                tuple(str(x) for x in f["muscles"]),
                tuple(str(x) for x in f["joints"]),
                tuple(str(x) for x in f["groups"]),
            )
            data.lengths, data.tensions, data.qpos = f["lengths"], f["tensions"], f["qpos"]
            data.valid, data.rounds = f["valid"], f["rounds"]
        problems = data._problems()
        if problems:
            raise InvalidInputError(f"Teacher data {path} is damaged: {'; '.join(problems)}.")
        if robot is not None:
            for kind, have, want in (
                ("muscles", data.muscles, robot.muscle_names),
                ("joints", data.joints, robot.joint_names),
                ("groups", data.groups, tuple(robot.groups)),
            ):
                if have != want:
                    raise InvalidInputError(
                        f"Teacher data {path} was recorded with other {kind}: only in file "
                        f"{excerpt(sorted(set(have) - set(want)))}, only in robot "
                        f"{excerpt(sorted(set(want) - set(have)))} (or a different order)."
                    )
        return data


@dataclass(frozen=True)
class UpdateConfig:
    """Settings of one online-learning update.

    Attributes:
        epochs: passes over the new samples.
        batch_new: new teacher samples per mini-batch.
        batch_teacher: replayed earlier teacher samples per mini-batch.
        batch_geometric: replayed geometric samples per mini-batch.
        geometric_weight: loss weight of geometric samples (teacher samples weigh 1).
        lr: Adam learning rate.
        max_steps: cap on Adam steps per group and update (bounds the update time).
        huber_delta: with a value (rad), the loss of each joint error ``e`` is Huber's: ``e²``
            up to ``delta``, growing linearly beyond (``2 delta |e| − delta²``), so that a wrong
            teacher sample pulls with a bounded force; None: squared error.
    """

    epochs: int = 4
    batch_new: int = 64
    batch_teacher: int = 64
    batch_geometric: int = 64
    geometric_weight: float = 0.5
    lr: float = 3e-4
    max_steps: int = 30
    huber_delta: float | None = None


class Replay:
    """Replay memory: the geometric pretraining samples per group, minus those near teacher data.

    Args:
        geometric: ``{group: samples}`` of the geometric model (the pretraining set).
        exclusion_radius: geometric samples within this joint-space distance (rad, Euclidean
            over the group's joints) of a teacher sample are no longer replayed.
        seed: seed of the replay draws.
    """

    def __init__(
        self, geometric: dict[str, GroupSamples], exclusion_radius: float = 0.1, seed: int = 0
    ):
        # Row-contiguous copies: every update gathers mini-batches of rows from them.
        self.geometric = {
            g: GroupSamples(*(np.ascontiguousarray(a) for a in (s.lengths, s.tensions, s.angles)))
            for g, s in geometric.items()
        }
        self.exclusion_radius = exclusion_radius
        self.rng = np.random.default_rng(seed)
        self._trees = {g: cKDTree(s.angles) for g, s in self.geometric.items()}
        self._allowed = {g: np.ones(len(s), dtype=bool) for g, s in geometric.items()}
        self._seen: dict[str, set[int]] = {g: set() for g in geometric}

    @classmethod
    def from_pretraining(
        cls, robot: RobotModel, config: PretrainConfig | None = None, **kwargs
    ) -> Replay:
        """Replay of the pretraining samples (regenerated deterministically from ``config``)."""
        return cls(training_samples(robot, config), **kwargs)

    def exclude_near(self, group: str, angles: np.ndarray, ids: np.ndarray) -> None:
        """Stop replaying geometric samples near the teacher samples ``ids`` (angles (N, n))."""
        new = [k for k, i in enumerate(ids) if int(i) not in self._seen[group]]
        if not new or self.exclusion_radius <= 0:
            return
        hits = self._trees[group].query_ball_point(angles[new], self.exclusion_radius)
        for h in hits:
            self._allowed[group][h] = False
        self._seen[group].update(int(ids[k]) for k in new)

    def fresh_copy(self, seed: int = 0) -> Replay:
        """A replay of the same samples as this one was built with, none of them excluded yet,
        drawing with ``seed``: a new replay without rebuilding the samples' trees (they are
        shared, never changed)."""
        out = copy.copy(self)
        out.rng = np.random.default_rng(seed)
        out._allowed = {g: np.ones(len(s), dtype=bool) for g, s in self.geometric.items()}
        out._seen = {g: set() for g in self.geometric}
        return out

    def state(self) -> dict[str, np.ndarray]:
        """What changes as the replay is used (random generator, exclusions), to checkpoint."""
        out = {"rng": np.array(json.dumps(self.rng.bit_generator.state))}
        for g in self.geometric:
            out[f"allowed.{g}"] = self._allowed[g].copy()
            out[f"seen.{g}"] = np.array(sorted(self._seen[g]), dtype=np.int64)
        return out

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`state` (of a replay built from the same pretraining samples)."""
        for g in self.geometric:
            allowed, seen = state[f"allowed.{g}"], state[f"seen.{g}"]
            if allowed.shape != self._allowed[g].shape:
                raise InvalidInputError(f"Replay state of group {g} is for other samples.")
            if allowed.dtype != bool or seen.ndim != 1 or seen.dtype.kind not in "iu":
                raise InvalidInputError(
                    f"Replay state of group {g} holds {allowed.dtype} and {seen.dtype} "
                    f"{seen.shape}, not the flags and sample numbers a replay saves."
                )
            self._allowed[g][:] = state[f"allowed.{g}"]
            self._seen[g] = {int(i) for i in state[f"seen.{g}"]}
        self.rng.bit_generator.state = json.loads(str(state["rng"]))

    def draw(self, group: str, n: int, batches: int | None = None) -> np.ndarray:
        """Indices of ``n`` random allowed geometric samples of ``group`` (with replacement).

        With ``batches``, an array (batches, n) of indices for that many mini-batches; empty
        (n = 0) if no sample is allowed any more.
        """
        pool = np.flatnonzero(self._allowed[group])
        shape = (n,) if batches is None else (batches, n)
        if len(pool) == 0 or n <= 0:
            return np.zeros(shape[:-1] + (0,), dtype=np.int64)
        return pool[self.rng.integers(0, len(pool), shape)]


@dataclass
class UpdateReport:
    """Per group: samples used, steps, training loss before/after (RMS deg), seconds."""

    new_samples: dict[str, int] = field(default_factory=dict)
    steps: dict[str, int] = field(default_factory=dict)
    rms_before_deg: dict[str, float] = field(default_factory=dict)
    rms_after_deg: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0


def update(
    body_image: BodyImage,
    teacher: TeacherData,
    replay: Replay | None,
    config: UpdateConfig = UpdateConfig(),
    new: np.ndarray | None = None,
    optimizer_state: dict | None = None,
    stacked_trainer: Callable | None = None,
) -> UpdateReport:
    """One online-learning update of every group that has new accepted teacher samples.

    Args:
        body_image: updated in place.
        teacher: all teacher data so far.
        replay: geometric replay (None: teacher data only, which forgets the rest).
        config: update settings.
        new: boolean mask (len(teacher),) of the new samples; default: the latest round.
        optimizer_state: a dict the caller keeps from one update to the next, one entry per
            group (:func:`adam_state`): each group's Adam moments and step count carry over
            (updated in place), whichever groups the next update trains; None: a fresh Adam.
        stacked_trainer: what trains the paper's networks stacked, with ``_train_stacked``'s
            signature (default: it, the backward pass written out); a reference implementation
            given here is compared with it (``benchmarks/bench_selfimage.py``).

    Returns:
        What was done, per group.
    """
    start = time.perf_counter()
    robot = body_image.robot
    report = UpdateReport()
    if len(teacher) == 0:
        return report
    if new is None:
        new = teacher.rounds == teacher.rounds.max()
    new = np.asarray(new, dtype=bool)
    if new.shape != (len(teacher),):
        raise InvalidInputError(f"`new` must be a bool mask of shape ({len(teacher)},).")
    rng = replay.rng if replay is not None else np.random.default_rng(0)
    plans = []
    for name in robot.groups:
        fresh, fresh_ids = teacher.group_samples(robot, name, new)
        if len(fresh) == 0:
            continue
        old, _ = teacher.group_samples(robot, name, ~new)
        if replay is not None:
            everything, all_ids = teacher.group_samples(robot, name)
            replay.exclude_near(name, everything.angles, all_ids)
        plans.append(_draw_batches(name, fresh, old, replay, rng, config))
    # Groups of the paper's network with the same number of steps and the same Adam step count
    # train together: one loss (the sum of the groups' losses), one backward and one Adam step
    # on zero-padded stacked weights. Adam is element-wise and the padding gets no gradient, so
    # this is the per-group update, exactly, at a quarter of the framework overhead. Other
    # network types train group by group through autograd.
    memory = optimizer_state
    done = {} if memory is None else {g: memory[g]["step"] for g in memory}
    paper = [type(body_image.networks[p.group]) is OneHiddenLayer for p in plans]
    stackable = [p for p, fast in zip(plans, paper, strict=True) if fast]
    keys = sorted({(p.n_steps, done.get(p.group, 0)) for p in stackable})
    stacked = stacked_trainer or _train_stacked
    batches = [
        (stacked, [p for p in stackable if (p.n_steps, done.get(p.group, 0)) == key])
        for key in keys
    ] + [(_train_autograd, [p]) for p, fast in zip(plans, paper, strict=True) if not fast]
    for train, stack in batches:
        first, last = train(body_image, stack, config.lr, optimizer_state, config.huber_delta)
        for k, plan in enumerate(stack):
            report.new_samples[plan.group] = plan.n_fresh
            report.steps[plan.group] = plan.n_steps
            report.rms_before_deg[plan.group] = float(np.degrees(np.sqrt(first[k])))
            report.rms_after_deg[plan.group] = float(np.degrees(np.sqrt(last[k])))
    body_image.mark_changed()
    report.seconds = time.perf_counter() - start
    return report


@dataclass(frozen=True)
class _GroupBatches:
    """One group's mini-batches: (steps, batch, ·) lengths, tensions, angles and weights."""

    group: str
    n_fresh: int
    n_steps: int
    lengths: np.ndarray
    tensions: np.ndarray
    angles: np.ndarray
    weights: np.ndarray


def _draw_batches(
    name: str,
    fresh: GroupSamples,
    old: GroupSamples,
    replay: Replay | None,
    rng: np.random.Generator,
    config: UpdateConfig,
) -> _GroupBatches:
    """Every mini-batch of one group's update: new samples cycled, replayed teacher and geometry."""
    steps_per_epoch = max(1, int(np.ceil(len(fresh) / config.batch_new)))
    n_steps = min(config.max_steps, config.epochs * steps_per_epoch)
    order = np.concatenate(
        [rng.permutation(len(fresh)) for _ in range(int(np.ceil(n_steps / steps_per_epoch)))]
    )
    sources = [(fresh, _cyclic(order, 0, n_steps * config.batch_new).reshape(n_steps, -1), 1.0)]
    if len(old) and config.batch_teacher:
        sources.append((old, rng.integers(0, len(old), (n_steps, config.batch_teacher)), 1.0))
    if replay is not None and config.batch_geometric:
        geo_idx = replay.draw(name, config.batch_geometric, batches=n_steps)
        sources.append((replay.geometric[name], geo_idx, config.geometric_weight))
    return _GroupBatches(
        name,
        len(fresh),
        n_steps,
        *(
            np.concatenate([np.take(getattr(src, key), idx, axis=0) for src, idx, _ in sources], 1)
            for key in ("lengths", "tensions", "angles")
        ),
        np.concatenate([np.full(idx.shape, w) for _, idx, w in sources], axis=1),
    )


def _train_stacked(
    body_image: BodyImage,
    plans: list[_GroupBatches],
    lr: float,
    memory: dict | None = None,
    huber_delta: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Adam on the groups of ``plans`` together; returns each group's first and last loss."""
    nets = [body_image.networks[p.group] for p in plans]
    n_groups, n_steps = len(plans), plans[0].n_steps
    n_in = max(2 * n.n_muscles for n in nets)
    n_hidden = max(n.hidden_size for n in nets)
    n_out = max(n.n_joints for n in nets)
    n_batch = max(p.weights.shape[1] for p in plans)
    z = torch.zeros(n_steps, n_groups, n_batch, n_in, dtype=TRAIN_DTYPE)
    y = torch.zeros(n_steps, n_groups, n_batch, n_out, dtype=TRAIN_DTYPE)
    w = torch.zeros(n_steps, n_groups, n_batch, 1, dtype=TRAIN_DTYPE)
    mask = torch.zeros(n_groups, 1, n_out, dtype=TRAIN_DTYPE)
    scale = torch.ones(n_groups, 1, n_out, dtype=TRAIN_DTYPE)
    centre = torch.zeros(n_groups, 1, n_out, dtype=TRAIN_DTYPE)
    w1 = torch.zeros(n_groups, n_in, n_hidden, dtype=TRAIN_DTYPE)
    b1 = torch.zeros(n_groups, 1, n_hidden, dtype=TRAIN_DTYPE)
    w2 = torch.zeros(n_groups, n_hidden, n_out, dtype=TRAIN_DTYPE)
    b2 = torch.zeros(n_groups, 1, n_out, dtype=TRAIN_DTYPE)
    shapes = []
    with torch.no_grad():
        for k, (plan, net) in enumerate(zip(plans, nets, strict=True)):
            ni, nh, no, nb = 2 * net.n_muscles, net.hidden_size, net.n_joints, plan.weights.shape[1]
            shapes.append((ni, nh, no))
            z[:, k, :nb, :ni] = net.normalise(
                torch.as_tensor(plan.lengths, dtype=DTYPE),
                torch.as_tensor(plan.tensions, dtype=DTYPE),
            )
            y[:, k, :nb, :no] = torch.as_tensor(plan.angles, dtype=TRAIN_DTYPE)
            wk = torch.as_tensor(plan.weights, dtype=TRAIN_DTYPE)
            w[:, k, :nb, 0] = wk / (wk.sum(dim=1, keepdim=True) * no)
            mask[k, 0, :no] = 1.0
            scale[k, 0, :no] = net.output_scale
            centre[k, 0, :no] = net.output_centre
            w1[k, :ni, :nh] = net.hidden.weight.T
            b1[k, 0, :nh] = net.hidden.bias
            w2[k, :nh, :no] = net.output.weight.T
            b2[k, 0, :no] = net.output.bias
    params = [w1, b1, w2, b2]
    saved = [memory.get(p.group) for p in plans] if memory is not None else []
    moments = {m: [torch.zeros_like(p) for p in params] for m in ("exp_avg", "exp_avg_sq")}
    if any(saved):
        for m, stacked in moments.items():
            for i, param in enumerate(stacked):
                for k, ((ni, nh, no), group) in enumerate(zip(shapes, saved, strict=True)):
                    param[k][_block(i, ni, nh, no)] = group[m][i]
    step_count = float(saved[0]["step"]) if any(saved) else 0.0
    steps = [torch.tensor(step_count, dtype=torch.float32) for _ in params]
    losses = []
    with torch.no_grad():
        for step in range(n_steps):
            grads, per_group = _loss_gradients(
                z[step], y[step], w[step], params, scale, centre, mask, huber_delta,
                loss=step == 0 or step == n_steps - 1,
            )  # fmt: skip
            if per_group is not None:
                losses.append(per_group.numpy().copy())
            _adam_step(params, grads, moments, steps, lr)
    if memory is not None:
        for k, (plan, (ni, nh, no)) in enumerate(zip(plans, shapes, strict=True)):
            memory[plan.group] = adam_state(
                float(steps[0]),
                *(
                    [st[k][_block(i, ni, nh, no)].clone() for i, st in enumerate(moments[m])]
                    for m in ("exp_avg", "exp_avg_sq")
                ),
            )
    with torch.no_grad():
        for k, (net, (ni, nh, no)) in enumerate(zip(nets, shapes, strict=True)):
            net.hidden.weight.copy_(w1[k, :ni, :nh].T)
            net.hidden.bias.copy_(b1[k, 0, :nh])
            net.output.weight.copy_(w2[k, :nh, :no].T)
            net.output.bias.copy_(b2[k, 0, :no])
    return losses[0], losses[-1]


def _adam_step(
    params: list[torch.Tensor],
    grads: list[torch.Tensor],
    moments: dict[str, list[torch.Tensor]],
    steps: list[torch.Tensor],
    lr: float,
) -> None:
    """What torch.optim.Adam(fused=True).step() runs, without its bookkeeping."""
    torch._foreach_add_(steps, 1)
    torch._fused_adam_(
        params, grads, moments["exp_avg"], moments["exp_avg_sq"], [], steps,
        amsgrad=False, lr=lr, beta1=ADAM_BETAS[0], beta2=ADAM_BETAS[1],
        weight_decay=0.0, eps=ADAM_EPS, maximize=False, grad_scale=None, found_inf=None,
    )  # fmt: skip


def _train_autograd(
    body_image: BodyImage,
    plans: list[_GroupBatches],
    lr: float,
    memory: dict | None = None,
    huber_delta: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Adam on one group of any network type through autograd: the loss of
    :func:`_train_stacked` on a float32 copy of the network, written back.

    Its Adam state (:func:`adam_state`) holds the moments of the network's parameters in the
    order of ``net.parameters()``."""
    (plan,) = plans
    net: GroupNetwork = body_image.networks[plan.group]
    work = copy.deepcopy(net).to(TRAIN_DTYPE)
    params = list(work.parameters())
    no = net.n_joints
    with torch.no_grad():
        z = net.normalise(
            torch.as_tensor(plan.lengths, dtype=DTYPE), torch.as_tensor(plan.tensions, dtype=DTYPE)
        ).to(TRAIN_DTYPE)
        y = torch.as_tensor(plan.angles, dtype=TRAIN_DTYPE)
        wk = torch.as_tensor(plan.weights, dtype=TRAIN_DTYPE)
        w = (wk / (wk.sum(dim=1, keepdim=True) * no))[..., None]
        scale, centre = work.output_scale, work.output_centre
    saved = memory.get(plan.group) if memory is not None else None
    if saved:
        moments = {m: [t.clone() for t in saved[m]] for m in ("exp_avg", "exp_avg_sq")}
    else:
        moments = {m: [torch.zeros_like(p) for p in params] for m in ("exp_avg", "exp_avg_sq")}
    steps = [torch.tensor(float(saved["step"]) if saved else 0.0) for _ in params]
    losses = []
    for step in range(plan.n_steps):
        diff = work.forward_normalised(z[step]) * scale + centre - y[step]
        loss = (w[step] * _joint_loss(diff, huber_delta)).sum()
        grads = torch.autograd.grad(loss, params)
        if step == 0 or step == plan.n_steps - 1:
            losses.append(np.array([loss.item()]))
        with torch.no_grad():
            _adam_step(params, list(grads), moments, steps, lr)
    if memory is not None:
        memory[plan.group] = adam_state(float(steps[0]), moments["exp_avg"], moments["exp_avg_sq"])
    with torch.no_grad():
        for target, trained in zip(net.parameters(), params, strict=True):
            target.copy_(trained)
    return losses[0], losses[-1]


def _loss_gradients(
    z: torch.Tensor,
    y: torch.Tensor,
    w: torch.Tensor,
    params: list[torch.Tensor],
    scale: torch.Tensor,
    centre: torch.Tensor,
    mask: torch.Tensor,
    huber_delta: float | None,
    loss: bool,
) -> tuple[list[torch.Tensor], torch.Tensor | None]:
    """Gradients of the stacked loss Σ_groups Σ w · err(θ̂ − θ) for the parameters (w1, b1, w2,
    b2), and with ``loss`` the loss of each group (G,).

    The backward pass written out: the kernels, in the order, that autograd runs for
    ``loss.backward()`` on this loss (``tests/selfimage_learning_reference.py`` is that
    version), so the gradients are the same bit for bit, without a graph built and walked.
    One sample's loss weight ``w`` (G, B, 1) and the error ``diff`` give ∂loss/∂diff =
    ``w · 2 diff`` (squared error) or Huber's derivative of ``2 · huber``.
    """
    w1, b1, w2, b2 = params
    h, out = hidden_and_output(z, w1, b1, w2, b2)
    diff = (out * scale + centre - y) * mask
    if huber_delta is None:
        d_diff = w * (2.0 * diff)
    else:
        none = 0  # torch's reduction enum: no reduction
        # The weights broadcast to the error's shape first, as autograd hands them over: the
        # kernel rounds differently for a broadcast operand.
        d_diff = torch.ops.aten.huber_loss_backward(
            w.expand_as(diff) * 2.0, diff, torch.zeros_like(diff), none, huber_delta
        )
    d_out = d_diff * mask * scale
    d_h = d_out.bmm(w2.transpose(1, 2))
    d_pre = torch.ops.aten.tanh_backward(d_h, h)
    grads = [
        z.transpose(1, 2).bmm(d_pre),
        d_pre.sum_to_size(b1.shape),
        h.transpose(1, 2).bmm(d_out),
        d_out.sum_to_size(b2.shape),
    ]
    per_group = None
    if loss:
        per_group = (w * _joint_loss(diff, huber_delta)).sum(dim=(1, 2))
    return grads, per_group


def _joint_loss(diff: torch.Tensor, huber_delta: float | None) -> torch.Tensor:
    """Each joint error's loss: its square, or with ``huber_delta`` 2 × torch's Huber (e²
    inside ±delta, as the squared error, linear beyond)."""
    if huber_delta is None:
        return diff**2
    return 2.0 * torch.nn.functional.huber_loss(
        diff, torch.zeros_like(diff), reduction="none", delta=huber_delta
    )


def adam_state(step: float, exp_avg: list, exp_avg_sq: list) -> dict:
    """One group's Adam state: its step count and the first and second moments of its four
    parameters (hidden weight (inputs, hidden) and bias (1, hidden), output weight (hidden,
    joints) and bias (1, joints), in that order, as stacked training sees them)."""
    return {"step": float(step), "exp_avg": list(exp_avg), "exp_avg_sq": list(exp_avg_sq)}


def _block(i: int, ni: int, nh: int, no: int) -> tuple[slice, slice]:
    """One group's block of stacked parameter ``i`` (w1, b1, w2, b2)."""
    return ((slice(0, ni), slice(0, nh)), (slice(0, 1), slice(0, nh)),
            (slice(0, nh), slice(0, no)), (slice(0, 1), slice(0, no)))[i]  # fmt: skip


def _cyclic(order: np.ndarray, start: int, n: int) -> np.ndarray:
    return order[np.arange(start, start + n) % len(order)]
