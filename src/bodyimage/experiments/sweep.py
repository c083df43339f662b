"""A sweep: the paper's experiment over robots × conditions × severities, with statistics.

Each robot (seed, severity) is steered once with the geometric body image (a *geometric task*,
shared by every condition); each (condition, seed, severity) then learns the self-body image
online from vision and steers with it (a *learned task*). A task writes its own JSON under
``cells/``; a finished task is kept, so an interrupted sweep continues where it stopped, and a
task that fails is recorded with its error without stopping the others. The output folder gets
a tidy table (one row per condition × robot, CSV and Parquet), a summary with statistics
(``statistics.py``), plots and an offline HTML page (``sweep_report.py``).

Conditions are named switches of the learning run (docs/architecture.md, "Sweeps"):
:data:`CONDITIONS`. Tasks run on local worker processes or, with ``backend="ray"``, on a Ray
cluster (``pip install bodyimage[ray]``).
"""

from __future__ import annotations

import importlib.util
import re
import shutil
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field, replace
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.experiments.results import SteeringResult
from bodyimage.io import atomic_write_json, read_json
from bodyimage.selfimage.network import DEFAULT_NETWORK, network_type
from bodyimage.sim.severity import check_severity
from bodyimage.sim.squeeze import FINGER_SQUEEZE, check_squeeze

SCHEMA = "bodyimage.sweep/1"
BACKENDS = ("local", "ray")


@dataclass(frozen=True)
class Condition:
    """A named variant of the learning run.

    Attributes:
        name: what the command line and the table call it.
        description: what it changes, in words.
        learning: overrides of :class:`~bodyimage.experiments.learning.LearningConfig` fields.
    """

    name: str
    description: str
    learning: dict[str, Any] = field(default_factory=dict)


#: The conditions a sweep can compare. ``paper`` is the paper's method and the reference of the
#: paired comparisons.
CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        Condition(
            "paper",
            "the paper's method: teacher data from the hand pose relative to the object, the "
            "same rhythm IK for estimation, body image (l, t) -> θ, servo offsets learned",
        ),
        Condition(
            "camera-relative",
            "teacher data from the hand pose relative to the camera (the head's pose assumed)",
            {"relative_to": "camera"},
        ),
        Condition(
            "plain-ik",
            "teacher joint angles from one IK solve with the scapula free and no rhythm (not "
            "the IK that generates the postures)",
            {"estimator_ik": "plain"},
        ),
        Condition(
            "coupled-rhythm",
            "posture generation and the teacher's IK hold the rhythm on the final posture (the "
            "scapula at A × the final shoulder angle, one coupled solve: posture/coupled.py) "
            "instead of the paper's four steps",
            {"estimator_ik": "coupled-rhythm"},
        ),
        Condition(
            "scapula-fixed",
            "teacher joint angles from the IK with the scapula fixed at the initial posture",
            {"estimator_ik": "scapula-fixed"},
        ),
        Condition(
            "length-only",
            "the body image maps muscle lengths alone to joint angles (l -> θ, no tension input), "
            "from the same geometric pretraining",
            {"tension_input": False},
        ),
        Condition(
            "closed-loop",
            "each posture's refinements (three) close the loop on the body image's own estimate "
            "from the measured lengths and tensions, in learning and in its evaluation",
            {"closed_loop": True, "refinements": 3},
        ),
        Condition(
            "anchored",
            "the teacher's IK takes, of the postures that put the hand where vision sees it, the "
            "one nearest the body image's prediction from the measured lengths and tensions, "
            "instead of the rhythm's scapula",
            {"estimator_ik": "anchored"},
        ),
        Condition(
            "anchored-arm",
            "as anchored, with the forearm and wrist servos held at their commands in the "
            "teacher's IK: the hand's pose is explained by the muscle-driven joints",
            {"estimator_ik": "anchored-arm"},
        ),
        Condition(
            "averaged",
            "the robot uses the networks' weights averaged over the last ~30 updates (90 "
            "postures) instead of the last update's",
            {"average_window": 30},
        ),
        Condition(
            "short-average",
            "the robot uses the networks' weights averaged over the last ~5 updates (15 postures)",
            {"average_window": 5},
        ),
        Condition(
            "fast-lr-decay",
            "the online learning rate decays four times faster (lr / (1 + updates / 5)): the "
            "late updates average the teacher's noise over more samples",
            {"lr_decay_updates": 5.0},
        ),
        Condition(
            "two-hidden-layers",
            "the body image's networks have two hidden layers of 32 tanh units instead of the "
            "paper's one of 64 (pretrained the same way; selfimage.network.TwoHiddenLayers)",
            {"network": "two-hidden-layers"},
        ),
        Condition(
            "no-servo-offsets",
            "the forearm and wrist servos' offsets are not learned",
            {"servo_calibration": False},
        ),
    )
}
REFERENCE = "paper"


@dataclass(frozen=True)
class SweepSettings:
    """What a sweep runs (everything that decides a task's result).

    Attributes:
        seeds: robots.
        conditions: names from :data:`CONDITIONS`.
        severities: severities of the simulated robots.
        postures: learning postures per learned task.
        amplitude_deg: steering amplitude, deg.
        quick: the demo's reduced settings (``demo.demo_configs``) for tests and trials; with
            it ``postures`` is the quick run's.
        grip_squeeze: the hands' squeeze on the rim, N (``sim.squeeze.GRIP_SQUEEZE_RANGE``), in
            the initial posture of every task and while steering.
        network: the body image's network type in every task, the geometric ones included
            (``selfimage.network.NETWORK_TYPES``); a condition that names one overrides it.
    """

    seeds: tuple[int, ...]
    conditions: tuple[str, ...] = (REFERENCE,)
    severities: tuple[float, ...] = (1.0,)
    postures: int = 300
    amplitude_deg: float = 10.0
    quick: bool = False
    grip_squeeze: float = FINGER_SQUEEZE
    network: str = DEFAULT_NETWORK

    def __post_init__(self) -> None:
        check_squeeze(self.grip_squeeze)  # in the finger motor's range
        network_type(self.network)  # a known type, or refused by name
        if not self.seeds:
            raise InvalidInputError("A sweep needs at least one seed.")
        if any(int(s) < 0 for s in self.seeds):
            raise InvalidInputError(f"Seeds must be >= 0; got {list(self.seeds)}.")
        if len(set(self.seeds)) != len(self.seeds):
            raise InvalidInputError(f"Seeds repeat: {list(self.seeds)}.")
        for name in self.conditions:
            if name not in CONDITIONS:
                raise UnknownNameError("condition", name, CONDITIONS)
        if not self.conditions or len(set(self.conditions)) != len(self.conditions):
            raise InvalidInputError(
                f"Conditions must be distinct and not empty: {self.conditions}."
            )
        object.__setattr__(self, "severities", tuple(check_severity(s) for s in self.severities))
        if not self.severities:
            raise InvalidInputError("A sweep needs at least one severity.")
        if self.postures < 1:
            raise InvalidInputError(f"postures must be >= 1; got {self.postures}.")
        if not 0 < self.amplitude_deg <= 90:
            raise InvalidInputError(f"amplitude must be in (0, 90] deg; got {self.amplitude_deg}.")

    def key(self) -> dict[str, Any]:
        """The settings that decide a task's result (a kept task must match them). The network
        is named only when it is not the paper's: cells from before the option are the paper's."""
        key = {
            "postures": self.postures,
            "amplitude_deg": self.amplitude_deg,
            "quick": self.quick,
            "grip_squeeze_N": self.grip_squeeze,
        }
        return key if self.network == DEFAULT_NETWORK else {**key, "network": self.network}


@dataclass(frozen=True)
class Task:
    """One unit of work: a robot steered with the geometric body image (``condition`` None) or
    one condition's learning run on a robot and its steering."""

    seed: int
    severity: float
    condition: str | None = None

    @property
    def name(self) -> str:
        what = "geometric" if self.condition is None else self.condition
        return f"{what}_severity{self.severity:g}_seed{self.seed}"


def tasks_of(settings: SweepSettings) -> list[Task]:
    """Every task of a sweep: the geometric ones first (they are shared), then the learned."""
    robots = [(s, sev) for sev in settings.severities for s in settings.seeds]
    out = [Task(seed, sev) for seed, sev in robots]
    out += [Task(seed, sev, c) for c in settings.conditions for seed, sev in robots]
    return out


# ---------------------------------------------------------------------- one task


def _steer_row(r: SteeringResult) -> dict[str, Any]:
    """What a sweep keeps of a steering run."""
    lost = r.grip_lost
    return {
        # A hand lost before the protocol's start (during the initial posture, which no body
        # image takes part in) is counted apart.
        "lost": r.lost_during_protocol,
        "lost_in_setup": lost is not None and lost.in_setup,
        "lost_at_s": None if lost is None else lost.at_s,
        "lost_side": None if lost is None else lost.side,
        "wheel_min_deg": r.wheel_angle_min_deg,
        "wheel_max_deg": r.wheel_angle_max_deg,
        "tracking_rms_deg": r.tracking_rms_deg,
        "peak_grip_force_N": r.peak_grip_force,
        "peak_opening_pull_N": r.peak_opening_pull,
        "tension_min_N": r.tension_min_N,
        "tension_max_N": r.tension_max_N,
    }


def _configs(settings: SweepSettings, task: Task):
    from bodyimage.experiments.demo import demo_configs

    learning, steering = demo_configs(settings.quick, task.severity, settings.grip_squeeze)
    if not settings.quick:
        learning = replace(learning, postures=settings.postures)
    steering = replace(steering, amplitude_deg=settings.amplitude_deg)
    learning = replace(learning, network=settings.network)
    if task.condition is not None:
        learning = replace(learning, **CONDITIONS[task.condition].learning)
    return learning, steering


def run_task(task: Task, settings: SweepSettings, folder: Path, cache_dir: Path | None) -> dict:
    """Run ``task`` and return its record (``status`` ``ok`` or ``failed`` with the error).

    A task runs in a process of its own (a local worker or Ray's), so it is an edge: it builds
    its robot, Kengoro, the only one the simulated robot is built for (docs/robot.md, "What
    needs Kengoro"), and hands that one instance to everything it runs."""
    import torch

    torch.set_num_threads(1)
    from bodyimage.experiments.learning import LearningRun
    from bodyimage.experiments.steering import run_steering
    from bodyimage.robot.model import default_robot
    from bodyimage.selfimage.body_image import BodyImage
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    record: dict[str, Any] = {**asdict(task), "task": task.name, "settings": settings.key()}
    start = time.perf_counter()
    try:
        learning_cfg, steering_cfg = _configs(settings, task)
        robot = default_robot()
        if task.condition is None:
            config = PretrainConfig.for_robot(robot, network=settings.network)
            image = pretrain(robot, config, cache_dir)[0]
            result, _ = run_steering(task.seed, image, steering_cfg)
            record["calibration_error_deg_rms"] = result.calibration_error_rms_deg(robot)[0]
            record["steering"] = _steer_row(result)
        else:
            out = folder / "learning" / task.name
            if out.exists():  # an interrupted task: start it again from nothing
                shutil.rmtree(out)
            learned = LearningRun(
                task.seed, out, learning_cfg, cache_dir=cache_dir, robot=robot
            ).run()
            image = BodyImage.load(out, robot)
            result, _ = run_steering(task.seed, image, steering_cfg, str(out.relative_to(folder)))
            for name, evaluation in (("geometric", learned.geometric), ("learned", learned.final)):
                record[name] = {
                    "hand_error_mm": evaluation.hand_error_mm_median,
                    "joint_error_deg": evaluation.joint_error_deg_rms,
                }
            record["steering"] = _steer_row(result)
        record["status"] = "ok"
        record["error"] = None
    except Exception as exc:  # noqa: BLE001 - a failed task is recorded; the sweep goes on
        record["status"] = "failed"
        record["error"] = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=6)}"
    record["elapsed_s"] = time.perf_counter() - start
    atomic_write_json(folder / "cells" / f"{task.name}.json", record)
    return record


# ---------------------------------------------------------------------- running many


@dataclass
class SweepProgress:
    """What a sweep has done so far (given to the progress callback after every change)."""

    total: int
    kept: int = 0
    done: int = 0
    failed: int = 0
    running: int = 0
    elapsed_s: float = 0.0
    task_seconds: list[float] = field(default_factory=list)

    @property
    def remaining(self) -> int:
        return self.total - self.kept - self.done - self.failed

    def eta_s(self, workers: int) -> float | None:
        """Seconds left at the mean time of the tasks finished in this run (None: none yet)."""
        if not self.task_seconds:
            return None
        mean = sum(self.task_seconds) / len(self.task_seconds)
        return mean * self.remaining / max(1, workers)


def load_kept(folder: Path, settings: SweepSettings, task: Task) -> dict | None:
    """The record of a finished ``task`` in ``folder`` if it ran with these settings."""
    path = folder / "cells" / f"{task.name}.json"
    if not path.is_file():
        return None
    try:
        record = read_json(path, "sweep record")
    except InvalidInputError:
        return None  # a damaged record (unreadable, not JSON, oversized) is run again
    if not isinstance(record, dict):
        return None
    if record.get("status") != "ok" or record.get("settings") != settings.key():
        return None
    return record


def check_backend(backend: str) -> None:
    """Refuse a backend that is not one of :data:`BACKENDS`, or ``ray`` where Ray is not
    installed: checked before anything is written (:func:`run_sweep`, the ``sweep`` command)."""
    if backend not in BACKENDS:
        raise UnknownNameError("backend", backend, BACKENDS)
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise InvalidInputError("The Ray backend needs Ray: pip install 'bodyimage[ray]'.")


def run_sweep(
    settings: SweepSettings,
    folder: str | Path,
    workers: int = 2,
    backend: str = "local",
    address: str | None = None,
    cache_dir: str | Path | None = None,
    progress: Callable[[SweepProgress], None] | None = None,
    task_runner: Callable[[Task, SweepSettings, Path, Path | None], dict] = run_task,
) -> list[dict]:
    """Run every task of ``settings`` not already finished in ``folder``; return all records.

    Args:
        settings: the sweep.
        folder: output folder (``sweep.json``, ``cells/``, ``learning/``).
        workers: parallel tasks (local backend; with Ray, the cluster decides).
        backend: ``local`` (worker processes) or ``ray``.
        address: a Ray cluster's address (None: start a local Ray).
        cache_dir: pretraining cache shared by the tasks.
        progress: called after every change of state.
        task_runner: runs one task (a picklable function; tests give a fast one).
    """
    check_backend(backend)
    if workers < 1:
        raise InvalidInputError(f"workers must be >= 1; got {workers}.")
    folder = Path(folder)
    (folder / "cells").mkdir(parents=True, exist_ok=True)
    atomic_write_json(
        folder / "sweep.json", {"schema": SCHEMA, **asdict(settings), "key": settings.key()}
    )
    cache = None if cache_dir is None else Path(cache_dir)
    tasks = tasks_of(settings)
    state = SweepProgress(total=len(tasks))
    records: dict[str, dict] = {}
    todo = []
    for task in tasks:
        kept = load_kept(folder, settings, task)
        if kept is None:
            todo.append(task)
        else:
            records[task.name] = kept
            state.kept += 1
    report = progress or (lambda s: None)
    report(state)
    t0 = time.perf_counter()

    def finished(record: dict) -> None:
        records[record["task"]] = record
        state.running -= 1
        if record["status"] == "ok":
            state.done += 1
        else:
            state.failed += 1
        state.task_seconds.append(float(record.get("elapsed_s", 0.0)))
        state.elapsed_s = time.perf_counter() - t0
        report(state)

    if todo:
        if backend == "local":
            _run_local(todo, settings, folder, cache, workers, task_runner, state, finished, report)
        else:
            _run_ray(todo, settings, folder, cache, address, task_runner, state, finished, report)
    return [records[t.name] for t in tasks]


def _run_local(todo, settings, folder, cache, workers, runner, state, finished, report) -> None:
    from bodyimage.report.render import select_offscreen_gl

    # Spawned workers: no fork of a process that may hold torch or GL state. Each picks its GL
    # backend before it first imports mujoco (the caller's environment is left alone).
    with ProcessPoolExecutor(
        workers, mp_context=get_context("spawn"), initializer=select_offscreen_gl
    ) as pool:
        pending = set()
        queue = list(todo)
        while queue or pending:
            while queue and len(pending) < workers:
                pending.add(pool.submit(runner, queue.pop(0), settings, folder, cache))
                state.running += 1
                report(state)
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                finished(future.result())


def _run_ray(todo, settings, folder, cache, address, runner, state, finished, report) -> None:
    try:
        import ray
    except ImportError:
        raise InvalidInputError(
            "The Ray backend needs Ray: pip install 'bodyimage[ray]'."
        ) from None
    from bodyimage.report.render import offscreen_backend

    started = not ray.is_initialized()
    if started:
        backend = offscreen_backend()
        env = {} if backend is None else {"env_vars": {"MUJOCO_GL": backend}}
        ray.init(
            address=address, include_dashboard=False, log_to_driver=False, runtime_env=env or None
        )
    try:
        remote = ray.remote(num_cpus=1)(runner)
        pending = [remote.remote(t, settings, folder, cache) for t in todo]
        state.running = len(pending)
        report(state)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                finished(ray.get(ref))
    finally:
        if started:
            ray.shutdown()


# ---------------------------------------------------------------------- the table


#: The learning run's split of the arm joint error (its metrics.json, ``geometric`` and
#: ``final``): what moves the hand and what lies in the shoulder complex's null space.
_SPLIT = {
    "joint_error_moving_hand_deg": "arm_joint_error_moving_hand_deg_rms",
    "joint_error_null_space_deg": "arm_joint_error_null_space_deg_rms",
}


def _joint_error_split(folder: Path | None, task: Task) -> dict[str, float | None]:
    """``{geometric,learned}_joint_error_{moving_hand,null_space}_deg`` and the teacher's hand
    error (``teacher_hand_error_mm``, median over its used estimates) of a learned task, from the
    metrics.json its learning run wrote in the sweep folder (None where it is absent)."""
    out: dict[str, float | None] = {
        f"{prefix}_{key}": None for prefix in ("geometric", "learned") for key in _SPLIT
    }
    out["teacher_hand_error_mm"] = None
    path = None if folder is None else folder / "learning" / task.name / "metrics.json"
    if path is None or not path.is_file():
        return out
    try:
        metrics = read_json(path, "learning metrics")
    except InvalidInputError:
        return out
    if not isinstance(metrics, dict):
        return out

    def part(key: str) -> dict:
        value = metrics.get(key)
        return value if isinstance(value, dict) else {}

    for prefix, source_part in (("geometric", "geometric"), ("learned", "final")):
        for key, source in _SPLIT.items():
            out[f"{prefix}_{key}"] = part(source_part).get(source)
    out["teacher_hand_error_mm"] = part("teacher_hand_error_mm").get("median")
    return out


def table_rows(
    records: Sequence[dict], settings: SweepSettings, folder: str | Path | None = None
) -> list[dict[str, Any]]:
    """One row per condition × robot: the geometric steering beside the learned one (flat);
    with the sweep's ``folder``, also the joint error split of each learning run."""
    folder = None if folder is None else Path(folder)
    by_name = {r["task"]: r for r in records}
    rows = []
    for task in tasks_of(settings):
        if task.condition is None:
            continue
        geo = by_name.get(Task(task.seed, task.severity).name, {})
        rec = by_name.get(task.name, {})
        row: dict[str, Any] = {
            "condition": task.condition,
            "severity": task.severity,
            "seed": task.seed,
            "status": rec.get("status", "missing"),
            "geometric_status": geo.get("status", "missing"),
            "calibration_error_deg_rms": geo.get("calibration_error_deg_rms"),
        }
        for prefix, part in (("geometric", rec.get("geometric")), ("learned", rec.get("learned"))):
            for key in ("hand_error_mm", "joint_error_deg"):
                row[f"{prefix}_{key}"] = None if part is None else part[key]
        row.update(_joint_error_split(folder, task))
        for prefix, run in (("before", geo.get("steering")), ("after", rec.get("steering"))):
            for key in _STEER_KEYS:
                row[f"{prefix}_{key}"] = None if run is None else run[key]
        row["error"] = rec.get("error") or geo.get("error")
        rows.append(row)
    return rows


_STEER_KEYS = (
    "lost",
    "lost_in_setup",
    "lost_at_s",
    "lost_side",
    "wheel_min_deg",
    "wheel_max_deg",
    "tracking_rms_deg",
    "peak_grip_force_N",
    "peak_opening_pull_N",
    "tension_min_N",
    "tension_max_N",
)


def write_table(rows: list[dict[str, Any]], folder: Path) -> tuple[Path, Path]:
    """``table.csv`` and ``table.parquet`` in ``folder`` (atomically), via Arrow."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    from bodyimage.io import atomic_write_bytes

    table = pa.Table.from_pylist(rows)
    csv_sink, pq_sink = pa.BufferOutputStream(), pa.BufferOutputStream()
    pacsv.write_csv(table, csv_sink)
    pq.write_table(table, pq_sink)
    csv_path = atomic_write_bytes(folder / "table.csv", csv_sink.getvalue().to_pybytes())
    pq_path = atomic_write_bytes(folder / "table.parquet", pq_sink.getvalue().to_pybytes())
    return csv_path, pq_path


# ---------------------------------------------------------------------- statistics


def summarise(rows: list[dict[str, Any]], settings: SweepSettings) -> dict[str, Any]:
    """Per condition and severity: shares of robots that lose the wheel (Wilson 95 %), medians
    of hand and joint error (bootstrap 95 %), what learning changed on each robot (paired,
    learned − geometric), and paired differences against ``paper``."""
    from bodyimage.experiments.statistics import (
        bootstrap_median_interval,
        paired_difference,
        wilson_interval,
    )

    def share(values: list[bool]) -> dict[str, Any]:
        k, n = sum(values), len(values)
        low, high = wilson_interval(k, n)
        return {"robots": n, "lost": k, "share": k / n, "low": low, "high": high}

    def median(values: list[float | None]) -> dict[str, Any] | None:
        vals = [v for v in values if v is not None]
        if not vals:
            return None
        m, low, high = bootstrap_median_interval(vals)
        return {"median": m, "low": low, "high": high, "n": len(vals)}

    out: dict[str, Any] = {"schema": SCHEMA, "reference": REFERENCE, "conditions": {}}
    for cond in settings.conditions:
        per_sev = {}
        for sev in settings.severities:
            ok = [
                r
                for r in rows
                if r["condition"] == cond
                and r["severity"] == sev
                and r["status"] == "ok"
                and r["geometric_status"] == "ok"
            ]
            if not ok:
                per_sev[f"{sev:g}"] = {"robots": 0}
                continue
            per_sev[f"{sev:g}"] = {
                "robots": len(ok),
                "failed": sum(1 for r in rows if r["condition"] == cond and r["severity"] == sev)
                - len(ok),
                "lost_before": share([bool(r["before_lost"]) for r in ok]),
                "lost_after": share([bool(r["after_lost"]) for r in ok]),
                "lost_in_setup": sum(bool(r["before_lost_in_setup"]) for r in ok),
                "geometric_hand_error_mm": median([r["geometric_hand_error_mm"] for r in ok]),
                "learned_hand_error_mm": median([r["learned_hand_error_mm"] for r in ok]),
                "geometric_joint_error_deg": median([r["geometric_joint_error_deg"] for r in ok]),
                "learned_joint_error_deg": median([r["learned_joint_error_deg"] for r in ok]),
                "after_tracking_rms_deg": median([r["after_tracking_rms_deg"] for r in ok]),
                "calibration_error_deg_rms": median([r["calibration_error_deg_rms"] for r in ok]),
                # The teacher's own hand error in the same runs (truth), and the learned hand
                # error over it per robot: how close learning came to what its teacher allows.
                "teacher_hand_error_mm": median([r.get("teacher_hand_error_mm") for r in ok]),
                "learned_over_teacher_hand_error": median(
                    [
                        r["learned_hand_error_mm"] / r["teacher_hand_error_mm"]
                        if r.get("teacher_hand_error_mm") and r["learned_hand_error_mm"] is not None
                        else None
                        for r in ok
                    ]
                ),
                **{
                    f"{prefix}_{key}": median([r.get(f"{prefix}_{key}") for r in ok])
                    for prefix in ("geometric", "learned")
                    for key in _SPLIT
                },
                # What learning did on each robot: learned − geometric (negative: it helped).
                "learning_effect": {
                    key: paired_difference(
                        [r[f"geometric_{key}"] for r in ok], [r[f"learned_{key}"] for r in ok]
                    )
                    for key in ("hand_error_mm", "joint_error_deg", *_SPLIT)
                },
            }
        out["conditions"][cond] = per_sev
    out["paired"] = _paired(rows, settings, paired_difference)
    return out


def _paired(rows, settings: SweepSettings, paired_difference) -> dict[str, Any]:
    """Each condition against the reference on the same robots: learned hand and joint error."""
    if REFERENCE not in settings.conditions:
        return {}
    out: dict[str, Any] = {}
    index = {(r["condition"], r["severity"], r["seed"]): r for r in rows if r["status"] == "ok"}
    for cond in settings.conditions:
        if cond == REFERENCE:
            continue
        per_sev = {}
        for sev in settings.severities:
            seeds = [
                s
                for s in settings.seeds
                if (REFERENCE, sev, s) in index and (cond, sev, s) in index
            ]
            per_sev[f"{sev:g}"] = {
                key: paired_difference(
                    [index[(REFERENCE, sev, s)][key] for s in seeds],
                    [index[(cond, sev, s)][key] for s in seeds],
                )
                for key in ("learned_hand_error_mm", "learned_joint_error_deg")
            }
        out[f"{cond} - {REFERENCE}"] = per_sev
    return out


#: The most seeds (robots) one sweep runs. A learned task takes about a minute, so 10 000 robots
#: in one condition are about a week on a 2-core machine; a larger study is split into sweeps
#: (``--seeds 0-9999``, then ``--seeds 10000-19999``, ...). The bound is checked by counting, before
#: any seed list or task list is built.
MAX_SEEDS = 10_000


def parse_seeds(text: str) -> tuple[int, ...]:
    """Seeds from ``"0-9"``, ``"0,3,5"`` or ``"0-4,10"`` (non-negative integers); at most
    :data:`MAX_SEEDS` of them, counted before the ranges are expanded."""
    bounds: list[tuple[int, int]] = []
    for part in text.replace(" ", "").split(","):
        match = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if match is None or (match[2] is not None and int(match[2]) < int(match[1])):
            raise InvalidInputError(
                f"Seeds must be non-negative integers or ranges like 0-9, comma-separated; got "
                f"{text[:80]!r}."
            )
        lo = int(match[1])
        bounds.append((lo, int(match[2] or lo)))
    count = sum(hi - lo + 1 for lo, hi in bounds)
    if count > MAX_SEEDS:
        shown = text if len(text) <= 80 else text[:77] + "..."
        raise InvalidInputError(
            f"Seeds {shown} gives {count:,} seeds; a sweep runs at most {MAX_SEEDS:,} seeds "
            "(about a week on a 2-core machine): split a larger study into several sweeps."
        )
    return tuple(seed for lo, hi in bounds for seed in range(lo, hi + 1))


def write_outputs(folder: str | Path, settings: SweepSettings, records: Sequence[dict]) -> dict:
    """Table (CSV, Parquet), ``summary.json``, figures and ``report.html``; returns the summary."""
    from bodyimage.report.sweep import plot_hand_errors, plot_lost_shares, write_sweep_page

    folder = Path(folder)
    rows = table_rows(records, settings, folder)
    write_table(rows, folder)
    summary = summarise(rows, settings)
    atomic_write_json(folder / "summary.json", summary)
    figures = []
    if any(r["status"] == "ok" for r in rows):
        plot_lost_shares(summary, folder / "lost_share.png")
        plot_hand_errors(rows, folder / "hand_error.png")
        figures = ["lost_share.png", "hand_error.png"]
    write_sweep_page(folder, asdict(settings), summary, figures)
    return summary
