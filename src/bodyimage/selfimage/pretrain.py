"""Pretraining the body image on the geometric model (paper §IV-B: "the initial model ... is
generated from the geometric model").

Samples are (l_geo(θ), t) → θ with θ drawn uniformly over the joint ranges and densely (Gaussian)
around the task posture (keyframe ``initial``), and t drawn uniformly over the working tension
range: the geometric model ignores tension, so the networks learn to ignore it until teacher data
says otherwise. Training is Adam (one-cycle) then full-batch L-BFGS, float64, seeded.

Domain: the joint ranges, narrowed where the robot description says so (``body_image.domain_deg``,
docs/robot.md). Kengoro's shoulder roll and yaw axes align at shoulder pitch −90° (a gimbal
singularity of the roll-pitch-yaw glenohumeral chain). There the arm's configuration, and
therefore every muscle length, depends only on roll + yaw, so joint angles are not a function of
muscle lengths and no network can return them; near it the map is ill-conditioned. Kengoro's
domain keeps shoulder pitch in [−60°, 40°], the task side of the singularity (the task posture
is at −20°). The tensions come from the description's working range.

Left and right groups are sampled with the same seed. On a mirror-symmetric geometric model their
data are then identical and the fit is done once and copied (detected by hashing the data, so an
asymmetric model simply gets two fits).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.model import MuscleGroup, RobotModel
from bodyimage.robot.muscles import GeometricMuscleModel
from bodyimage.selfimage import network as network_module
from bodyimage.selfimage.body_image import BodyImage
from bodyimage.selfimage.network import (
    DEFAULT_NETWORK,
    DTYPE,
    LENGTH_SPREAD_FLOOR,
    GroupNetwork,
    Normalisation,
    network_type,
    sized_to_group,
)
from bodyimage.selfimage.samples import GroupSamples

REGIONS = ("range", "task")

#: A group network fit to its own geometric training data worse than this (RMS, deg) is warned
#: about. Kengoro's groups fit to 0.05-0.17°; the teacher's labels are good to about 0.3-1°
#: (docs/experiments.md), so a network that cannot even fit the geometric model to 0.5° starts
#: learning from a body image that is wrong by the teacher's whole resolution: too few hidden
#: units for the group, or too short a fit.
FIT_WARNING_DEG = 0.5


@dataclass(frozen=True)
class PretrainConfig:
    """Pretraining settings. Angles in rad, tensions in N. The defaults are Kengoro's;
    :meth:`for_robot` takes the tension range and the domain from a robot's description.

    Attributes:
        network: the group networks' type (``selfimage.network.NETWORK_TYPES``).
        hidden: hidden units per group network (of each hidden layer), of every group not in
            ``group_hidden``.
        group_hidden: (group, hidden units) of the groups sized otherwise (:meth:`for_robot`:
            the description's ``body_image.hidden``, else the type's size for the group's
            joints, ``GroupNetwork.sized_hidden``); empty for Kengoro.
        range_samples: training postures drawn uniformly over the domain, per group not in
            ``group_samples``.
        task_samples: training postures drawn around keyframe ``initial``, per group not in
            ``group_samples``.
        group_samples: (group, range samples, task samples) of the groups sized otherwise
            (:meth:`for_robot`: a group that draws more than ``SIZED_JOINTS`` joints gets samples
            in proportion, :func:`sized_samples`); empty for Kengoro.
        task_std: standard deviation of the task-region postures about ``initial``, rad.
        tension_range: working tension range the inputs are drawn from, N.
        range_overrides: (joint name or suffix, low, high) replacing the range of that joint, or
            of every joint whose name ends with ``_`` and the suffix, in the domain.
        adam_epochs: Adam epochs before L-BFGS.
        adam_lr: Adam peak learning rate (one-cycle schedule).
        batch_size: Adam mini-batch size.
        lbfgs_iterations: maximum L-BFGS iterations.
        target_rms_deg: L-BFGS stops early at this training RMS error, degrees.
        seed: seed of the samples and the initial weights.
        length_spread_floor: the least spread (m) whitening gives a direction of a group's
            lengths (``network.LENGTH_SPREAD_FLOOR``; 0: none).
    """

    network: str = DEFAULT_NETWORK
    hidden: int = 64
    range_samples: int = 12000
    task_samples: int = 6000
    task_std: float = 0.2
    tension_range: tuple[float, float] = (10.0, 300.0)
    range_overrides: tuple[tuple[str, float, float], ...] = (
        ("shoulder_pitch", float(np.radians(-60.0)), float(np.radians(40.0))),
    )
    adam_epochs: int = 20
    adam_lr: float = 1e-2
    batch_size: int = 1024
    lbfgs_iterations: int = 800
    target_rms_deg: float = 0.05
    seed: int = 0
    group_hidden: tuple[tuple[str, int], ...] = ()
    group_samples: tuple[tuple[str, int, int], ...] = ()
    length_spread_floor: float = LENGTH_SPREAD_FLOOR

    def __post_init__(self) -> None:
        network_type(self.network)  # a known type, or refused by name
        sizes = tuple((str(g), int(h)) for g, h in self.group_hidden)
        object.__setattr__(self, "group_hidden", sizes)
        for group, units in ((None, self.hidden), *sizes):
            if units < 1:
                where = "hidden" if group is None else f"group_hidden of {group!r}"
                raise InvalidInputError(f"{where} must be at least 1 hidden unit; got {units}.")
        floor = float(self.length_spread_floor)
        if not (np.isfinite(floor) and floor >= 0.0):
            raise InvalidInputError(
                f"length_spread_floor must be a finite spread >= 0 m; got {floor}."
            )
        counts = tuple((str(g), int(r), int(t)) for g, r, t in self.group_samples)
        object.__setattr__(self, "group_samples", counts)
        for group, n_range, n_task in ((None, self.range_samples, self.task_samples), *counts):
            if n_range < 0 or n_task < 0 or n_range + n_task < 1:
                where = "samples" if group is None else f"group_samples of {group!r}"
                raise InvalidInputError(
                    f"{where}: range and task samples must be whole numbers ≥ 0, not both 0; "
                    f"got {n_range} and {n_task}."
                )

    def hidden_of(self, group: str) -> int:
        """The hidden units (of each hidden layer) of ``group``'s network."""
        return dict(self.group_hidden).get(group, self.hidden)

    def samples_of(self, group: str) -> tuple[int, int]:
        """(range, task) training postures of ``group``."""
        counts = {g: (r, t) for g, r, t in self.group_samples}
        return counts.get(group, (self.range_samples, self.task_samples))

    def as_dict(self) -> dict[str, Any]:
        """The settings as JSON values; ``group_hidden`` and ``group_samples`` only where they
        name a group, ``length_spread_floor`` only where it is not the default (so the settings,
        the cache key and a learning run's identity stay what they were without them)."""
        out = json.loads(json.dumps(dataclasses.asdict(self)))
        for key in ("group_hidden", "group_samples"):
            if not getattr(self, key):
                del out[key]
        if self.length_spread_floor == LENGTH_SPREAD_FLOOR:  # the default: as before it was one
            del out["length_spread_floor"]
        return out

    @classmethod
    def for_robot(cls, robot: RobotModel, **settings: Any) -> PretrainConfig:
        """The settings for ``robot``: its working tension range and pretraining domain (robot
        description, docs/robot.md), each group's network size (the description's
        ``body_image.hidden``, else the type's size for the group's joints, or ``hidden`` where
        ``settings`` gives it), each group's samples (:func:`sized_samples`, unless
        ``settings`` gives ``range_samples`` or ``task_samples``), the other defaults, and
        ``settings`` on top. Kengoro's are the plain defaults."""
        kind = network_type(settings.get("network", DEFAULT_NETWORK))
        hidden = int(settings.get("hidden", kind.default_hidden))
        sizes = {}
        for name, g in robot.groups.items():
            sizes[name] = hidden if "hidden" in settings else kind.sized_hidden(len(g.joints))
        sizes.update(robot.description.network_hidden)
        counts = {}
        if not {"range_samples", "task_samples"} & set(settings):
            for name, g in robot.groups.items():
                counts[name] = sized_samples(len(_sampled_joints(robot, g)))
        default = (cls.range_samples, cls.task_samples)
        return cls(
            **{
                "tension_range": tuple(robot.working_tensions),
                "range_overrides": tuple(robot.description.pretraining_domain),
                "hidden": hidden,
                "group_hidden": tuple((g, h) for g, h in sizes.items() if h != hidden),
                "group_samples": tuple((g, *c) for g, c in counts.items() if c != default),
                **settings,
            }
        )


def sized_samples(n_drawn: int) -> tuple[int, int]:
    """(range, task) training postures of a group that draws ``n_drawn`` joints (its joints, or
    on a model with joint equalities its independent ones): the defaults up to
    ``SIZED_JOINTS`` joints, as Kengoro's groups have, and in proportion beyond, as the
    hidden units are (``GroupNetwork.sized_hidden``): a domain of more dimensions needs more
    postures to cover (examples/robots/myoarm/README.md)."""
    return (
        sized_to_group(PretrainConfig.range_samples, n_drawn),
        sized_to_group(PretrainConfig.task_samples, n_drawn),
    )


def _resolve(robot: RobotModel, config: PretrainConfig | None) -> PretrainConfig:
    return PretrainConfig.for_robot(robot) if config is None else config


@dataclass
class PretrainReport:
    """What pretraining did, per group: the fit's RMS error (deg) on its own training samples
    and on held-out geometric samples (:func:`heldout_fit`: the fit a user relies on; empty in
    a pretraining of an earlier version), seconds, and shared fits."""

    train_rms_deg: dict[str, float] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    copied_from: dict[str, str] = field(default_factory=dict)
    cached: bool = False
    heldout_rms_deg: dict[str, float] = field(default_factory=dict)

    @property
    def fit_rms_deg(self) -> dict[str, float]:
        """Each group's fit, deg RMS: held-out where recorded, else on the training samples."""
        return self.heldout_rms_deg or self.train_rms_deg

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# ---------------------------------------------------------------------------------- sampling
def pretraining_domain(robot: RobotModel, config: PretrainConfig | None = None) -> np.ndarray:
    """Joint limits of the pretraining domain, (nq, 2) rad: the ranges with the overrides
    (``config`` default: :meth:`PretrainConfig.for_robot`)."""
    config = _resolve(robot, config)
    lim = robot.joint_limits().copy()
    for suffix, lo, hi in config.range_overrides:
        hits = [
            i for i, n in enumerate(robot.joint_names) if n == suffix or n.endswith(f"_{suffix}")
        ]
        if not hits:
            raise InvalidInputError(f"Range override {suffix!r} names no joint of the robot.")
        for i in hits:
            lim[i] = (max(lo, lim[i, 0]), min(hi, lim[i, 1]))
    return lim


def _group_seed(
    config_seed: int, group: MuscleGroup, region: str, salt: int
) -> np.random.Generator:
    kind = group.name.removeprefix(f"{group.side}_")  # same stream for left and right
    kind_id = int.from_bytes(hashlib.sha256(kind.encode()).digest()[:4], "little")
    return np.random.default_rng([config_seed, kind_id, REGIONS.index(region), salt])


def sample_group_postures(
    robot: RobotModel,
    group: MuscleGroup,
    n: int,
    region: str,
    config: PretrainConfig | None = None,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Postures for one group: its joints sampled, the others at keyframe ``initial``.

    Args:
        region: ``range`` (uniform over the domain) or ``task`` (Gaussian about ``initial`` with
            ``config.task_std``, clipped to the domain).

    On a model with joint equalities only the independent joints are drawn (with the partners
    of the group's coupled joints) and the coupled joints computed from them, so that every
    posture keeps the equalities.

    Returns:
        Full qpos, shape (n, nq), rad.
    """
    if region not in REGIONS:
        raise InvalidInputError(f"Region must be one of {REGIONS}; got {region!r}.")
    config = _resolve(robot, config)
    rng = rng or np.random.default_rng(config.seed)
    joints = _sampled_joints(robot, group)
    idx = robot.qpos_index(joints)
    domain = pretraining_domain(robot, config)
    if robot.has_couplings:  # each partner narrowed to keep its coupled joints in range
        domain = _coupled_domain(robot, domain)
    lim = domain[idx]
    q0 = robot.keyframe("initial")
    if region == "range":
        angles = rng.uniform(lim[:, 0], lim[:, 1], (n, len(idx)))
    else:
        angles = np.clip(q0[idx] + rng.normal(0.0, config.task_std, (n, len(idx))), *lim.T)
    q = np.tile(q0, (n, 1))
    q[:, idx] = angles
    return robot.satisfy_couplings(q) if robot.has_couplings else q


def _sampled_joints(robot: RobotModel, group: MuscleGroup) -> tuple[str, ...]:
    """The joints a group's postures draw: its joints, or on a model with joint equalities its
    independent joints and the partners of its coupled ones (docs/robot.md, "Coupled
    joints"): the coupled joints are then computed, so every posture keeps the equalities."""
    if not robot.has_couplings:
        return group.joints
    coupled = {c.joint: c.partner for c in robot.couplings(group.side)}
    out: list[str] = []
    for j in group.joints:
        drawn = coupled.get(j, j) if j in coupled else j
        if drawn is not None and drawn not in out:
            out.append(drawn)
    return tuple(out)


def _coupled_domain(robot: RobotModel, domain: np.ndarray) -> np.ndarray:
    """``domain`` (nq, 2), rad, with each arm's partners narrowed to the angles that keep
    their coupled joints within range (:meth:`RobotModel.coupled_limits`)."""
    out = domain.copy()
    for side in robot.arms:
        idx = robot.qpos_index(robot.arm_joints(side))
        lim = robot.coupled_limits(side)
        out[idx, 0] = np.maximum(out[idx, 0], lim[:, 0])
        out[idx, 1] = np.minimum(out[idx, 1], lim[:, 1])
    return out


def geometric_samples(
    robot: RobotModel,
    group: MuscleGroup,
    n: int,
    region: str,
    config: PretrainConfig | None = None,
    salt: int = 0,
    geo: GeometricMuscleModel | None = None,
) -> GroupSamples:
    """(l_geo(θ), t, θ) samples of one group; deterministic in (config.seed, group kind, salt).

    ``salt`` 0 is the training set; use other salts for held-out sets.
    """
    config = _resolve(robot, config)
    rng = _group_seed(config.seed, group, region, salt)
    q = sample_group_postures(robot, group, n, region, config, rng)
    geo = geo or GeometricMuscleModel(robot)
    lengths = geo.lengths(q, group.muscles)
    tensions = rng.uniform(*config.tension_range, lengths.shape)
    return GroupSamples(lengths, tensions, q[:, robot.qpos_index(group.joints)])


def training_samples(
    robot: RobotModel, config: PretrainConfig | None = None, salt: int = 0
) -> dict[str, GroupSamples]:
    """Range and task samples of every group (the pretraining set for ``salt`` 0)."""
    config = _resolve(robot, config)
    geo = GeometricMuscleModel(robot)
    out = {}
    for name, g in robot.groups.items():
        n_range, n_task = config.samples_of(name)
        parts = [
            geometric_samples(robot, g, n_range, "range", config, salt, geo),
            geometric_samples(robot, g, n_task, "task", config, salt, geo),
        ]
        out[name] = GroupSamples.concatenate(parts)
    return out


# ---------------------------------------------------------------------------------- fitting
def fit_network(
    net: GroupNetwork, samples: GroupSamples, config: PretrainConfig = PretrainConfig()
) -> float:
    """Fit ``net`` to ``samples`` (Adam, then L-BFGS); returns the training RMS error in degrees."""
    torch.manual_seed(config.seed)
    z = net.normalise(
        torch.as_tensor(samples.lengths, dtype=DTYPE),
        torch.as_tensor(samples.tensions, dtype=DTYPE),
    ).detach()
    scale = net.output_scale.detach()
    y = (torch.as_tensor(samples.angles, dtype=DTYPE) - net.output_centre.detach()) / scale

    def loss_on(zb: torch.Tensor, yb: torch.Tensor) -> torch.Tensor:
        return (((net.forward_normalised(zb) - yb) * scale) ** 2).mean()  # rad²

    n, bs = len(z), config.batch_size
    steps = config.adam_epochs * ((n + bs - 1) // bs)
    if steps:
        opt = torch.optim.Adam(net.parameters(), lr=config.adam_lr)
        sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=config.adam_lr, total_steps=steps)
        gen = torch.Generator().manual_seed(config.seed)
        for _ in range(config.adam_epochs):
            perm = torch.randperm(n, generator=gen)
            for b in range(0, n, bs):
                idx = perm[b : b + bs]
                loss = loss_on(z[idx], y[idx])
                opt.zero_grad()
                loss.backward()
                opt.step()
                sched.step()
    target = np.radians(config.target_rms_deg) ** 2
    if config.lbfgs_iterations:
        chunk = min(50, config.lbfgs_iterations)
        opt = torch.optim.LBFGS(
            net.parameters(),
            lr=1.0,
            max_iter=chunk,
            history_size=100,
            line_search_fn="strong_wolfe",
            tolerance_grad=1e-14,
            tolerance_change=1e-16,
        )

        def closure() -> torch.Tensor:
            opt.zero_grad()
            loss = loss_on(z, y)
            loss.backward()
            return loss

        for _ in range(0, config.lbfgs_iterations, chunk):
            opt.step(closure)
            with torch.no_grad():
                if loss_on(z, y).item() <= target:
                    break
    with torch.no_grad():
        return float(np.degrees(np.sqrt(loss_on(z, y).item())))


def _data_key(samples: GroupSamples, norm: Normalisation, config: PretrainConfig) -> str:
    h = hashlib.sha256()
    for a in (samples.lengths, samples.tensions, samples.angles, norm.output_centre):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(json.dumps(config.as_dict(), sort_keys=True).encode())
    return h.hexdigest()


def cache_key(robot: RobotModel, config: PretrainConfig) -> str:
    """Key of a cached pretraining: robot fingerprint, its muscle groups (two descriptions of
    one model may split it differently), config, this code and library versions."""
    image = BodyImage.untrained(robot, hidden=2)
    code = hashlib.sha256()
    for module in (__file__, network_module.__file__):
        code.update(Path(module).read_bytes())
    content = {
        "robot": image.fingerprint()["hash"],
        "groups": [[g.name, list(g.joints), list(g.muscles)] for g in robot.groups.values()],
        "code": code.hexdigest(),
        "config": config.as_dict(),
        "torch": torch.__version__.split("+")[0],
        "numpy": np.__version__,
    }
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()[:16]


def poor_fits(report: PretrainReport) -> dict[str, float]:
    """The groups whose fit (:attr:`PretrainReport.fit_rms_deg`, deg) is worse than
    :data:`FIT_WARNING_DEG`."""
    return {g: rms for g, rms in report.fit_rms_deg.items() if rms > FIT_WARNING_DEG}


def warn_poor_fits(report: PretrainReport) -> None:
    """Warn about every group fit worse than :data:`FIT_WARNING_DEG` (one warning, all of
    them named)."""
    poor = poor_fits(report)
    if poor:
        listed = ", ".join(f"{g} {rms:.2f}°" for g, rms in poor.items())
        samples = "held-out geometric" if report.heldout_rms_deg else "its own training"
        warnings.warn(
            f"pretraining fit {listed} RMS on {samples} samples, worse than {FIT_WARNING_DEG}°: "
            "give the group more hidden units (body_image.hidden in the robot description, "
            "docs/robot.md; PretrainConfig.group_hidden) or a longer fit (lbfgs_iterations)",
            stacklevel=3,
        )


#: Held-out postures per region (range and task) of :func:`heldout_fit`, per group.
HELDOUT_SAMPLES = 2000


def heldout_fit(
    image: BodyImage, config: PretrainConfig, n: int = HELDOUT_SAMPLES
) -> dict[str, float]:
    """Each group's RMS error (deg) on held-out geometric samples: ``n`` postures of each
    region (``range``, ``task``) and tensions drawn as for training, with a salt (2) that no
    training set uses (:func:`evaluate_geometric`'s default held-out set is salt 1)."""
    robot = image.robot
    geo = GeometricMuscleModel(robot)
    out = {}
    for name, g in robot.groups.items():
        errors = []
        for region in REGIONS:
            s = geometric_samples(robot, g, n, region, config, HELDOUT_SALT, geo)
            errors.append(image.group_angles(name, s.lengths, s.tensions) - s.angles)
        out[name] = float(np.degrees(np.sqrt(np.mean(np.concatenate(errors) ** 2))))
    return out


#: The salt of :func:`heldout_fit`'s samples (0 is the training set).
HELDOUT_SALT = 2


def cached_report(
    robot: RobotModel, config: PretrainConfig, cache_dir: str | Path
) -> PretrainReport | None:
    """The report of ``robot``'s pretraining with ``config`` in ``cache_dir``, None where there
    is none (nothing is trained)."""
    cache = Path(cache_dir) / f"pretrain-{cache_key(robot, config)}"
    if not (cache / "body_image.json").is_file():
        return None
    image = BodyImage.load(cache, robot)
    return PretrainReport(**{**image.info.get("pretrain_report", {}), "cached": True})


def pretrain(
    robot: RobotModel,
    config: PretrainConfig | None = None,
    cache_dir: str | Path | None = None,
) -> tuple[BodyImage, PretrainReport]:
    """Pretrain every group network on the geometric model.

    Args:
        robot: the nominal robot.
        config: settings (deterministic in ``config.seed``); default
            :meth:`PretrainConfig.for_robot`.
        cache_dir: if given, a finished pretraining is stored in ``cache_dir/pretrain-<key>``
            and reused when robot and config match.

    Returns:
        (body image, report).
    """
    config = _resolve(robot, config)
    cache = Path(cache_dir) / f"pretrain-{cache_key(robot, config)}" if cache_dir else None
    if cache is not None and (cache / "body_image.json").is_file():
        image = BodyImage.load(cache, robot)
        report = PretrainReport(**image.info.get("pretrain_report", {}))
        report.cached = True
        warn_poor_fits(report)
        return image, report
    samples = training_samples(robot, config)
    domain = pretraining_domain(robot, config)
    norms = {
        name: Normalisation.fit(
            samples[name],
            domain[robot.qpos_index(g.joints)],
            spread_floor=config.length_spread_floor,
        )
        for name, g in robot.groups.items()
    }
    hidden = {name: config.hidden_of(name) for name in robot.groups}
    image = BodyImage.untrained(robot, hidden, norms, config.seed, config.network)
    report = PretrainReport()
    done: dict[str, str] = {}
    for name in robot.groups:
        start = time.perf_counter()
        key = _data_key(samples[name], norms[name], config)
        net = image.networks[name]
        if key in done:
            net.load_state_dict(image.networks[done[key]].state_dict())
            report.copied_from[name] = done[key]
            report.train_rms_deg[name] = report.train_rms_deg[done[key]]
        else:
            report.train_rms_deg[name] = fit_network(net, samples[name], config)
            done[key] = name
        report.seconds[name] = time.perf_counter() - start
    image.mark_changed()
    report.heldout_rms_deg = heldout_fit(image, config)
    warn_poor_fits(report)
    image.info = {"pretrain_config": config.as_dict(), "pretrain_report": report.as_dict()}
    if cache is not None:
        image.save(cache)
        # The image as a later call loads it: a run that pretrained and a run that loaded the
        # cache must continue identically (a checkpoint resumed in another process).
        image = BodyImage.load(cache, robot)
    return image, report


# ---------------------------------------------------------------------------------- evaluation
def evaluate_geometric(
    image: BodyImage,
    config: PretrainConfig | None = None,
    n: int = 2000,
    salt: int = 1,
) -> dict[str, dict[str, float]]:
    """Held-out RMS error (degrees) on the geometric model, per region and group.

    Held-out postures and tensions are drawn with ``salt`` ≠ 0 (not the training set).

    Returns:
        ``{"task": {group: rms, ..., "all": rms}, "range": {...}}``.
    """
    robot = image.robot
    config = _resolve(robot, config)
    geo = GeometricMuscleModel(robot)
    out: dict[str, dict[str, float]] = {}
    for region in REGIONS:
        per, sq, count = {}, 0.0, 0
        for name, g in robot.groups.items():
            s = geometric_samples(robot, g, n, region, config, salt, geo)
            err = image.group_angles(name, s.lengths, s.tensions) - s.angles
            per[name] = float(np.degrees(np.sqrt(np.mean(err**2))))
            sq, count = sq + float(np.sum(err**2)), count + err.size
        per["all"] = float(np.degrees(np.sqrt(sq / count)))
        out[region] = per
    return out
