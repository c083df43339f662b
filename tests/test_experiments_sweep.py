"""`bodyimage sweep`: statistics, resumable parallel tasks, failures recorded, the table."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy import stats
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.experiments.statistics import (
    bootstrap_median_interval,
    paired_difference,
    wilson_interval,
)
from bodyimage.experiments.sweep import (
    SweepSettings,
    Task,
    parse_seeds,
    run_sweep,
    tasks_of,
    write_outputs,
)
from bodyimage.io import atomic_write_json
from selfimage_helpers import cache_dir

# ---------------------------------------------------------------------- statistics


def test_wilson_interval_matches_published_values():
    # Newcombe (1998), Table I: 0/10 -> 0-0.2775, 10/10 -> 0.7225-1, 5/10 -> 0.2366-0.7634.
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    with pytest.raises(InvalidInputError, match="successes"):
        wilson_interval(3, 2)


def test_bootstrap_interval_brackets_the_median_and_is_reproducible():
    x = np.random.default_rng(0).normal(10.0, 2.0, 40)
    m, lo, hi = bootstrap_median_interval(x)
    assert m == pytest.approx(np.median(x))
    assert lo < m < hi and hi - lo < 3.0
    assert bootstrap_median_interval(x) == (m, lo, hi)
    assert bootstrap_median_interval([4.0]) == (4.0, 4.0, 4.0)


def test_paired_difference_is_scipys_wilcoxon_on_the_pairs():
    rng = np.random.default_rng(1)
    a = rng.normal(10, 1, 12)
    b = a - 0.8 + rng.normal(0, 0.3, 12)
    out = paired_difference(list(a), list(b) + [])
    assert out["pairs"] == 12
    assert out["median_difference"] == pytest.approx(np.median(b - a))
    assert out["p_value"] == pytest.approx(stats.wilcoxon(b - a).pvalue)
    assert out["p_value"] < 0.01
    none = paired_difference([1.0, None], [1.0, 2.0])
    assert none["pairs"] == 1 and none["p_value"] is None


# ---------------------------------------------------------------------- settings


def test_seeds_parse_and_bad_settings_are_refused():
    assert parse_seeds("0-3,7") == (0, 1, 2, 3, 7)
    for bad in ("", "a", "5-2", "-1", "1,,x"):
        with pytest.raises(InvalidInputError, match="Seeds must be non-negative"):
            parse_seeds(bad)
    with pytest.raises(UnknownNameError, match="condition"):
        SweepSettings(seeds=(0,), conditions=("papr",))
    with pytest.raises(InvalidInputError, match="Severity"):
        SweepSettings(seeds=(0,), severities=(7.0,))
    with pytest.raises(InvalidInputError, match="repeat"):
        SweepSettings(seeds=(1, 1))


def test_the_coupled_rhythm_condition_learns_with_the_coupled_procedure():
    """``coupled-rhythm`` runs the learning with the estimator's coupled-rhythm IK (posture
    generation and the teacher: the coupled procedure); the paper's run keeps the four steps."""
    from bodyimage.experiments.sweep import _configs

    settings = SweepSettings(seeds=(0,), conditions=("paper", "coupled-rhythm"), quick=True)
    coupled, _ = _configs(settings, Task(0, 1.0, "coupled-rhythm"))
    paper, _ = _configs(settings, Task(0, 1.0, "paper"))
    assert coupled.estimator_ik == "coupled-rhythm" and paper.estimator_ik == "rhythm"
    assert settings.key() == SweepSettings(seeds=(0,), quick=True).key()  # cells keep


def test_geometric_tasks_are_shared_by_the_conditions():
    s = SweepSettings(seeds=(0, 1), conditions=("paper", "camera-relative"), severities=(0.0, 1.0))
    tasks = tasks_of(s)
    assert len(tasks) == 4 + 8
    assert sum(t.condition is None for t in tasks) == 4


# ---------------------------------------------------------------------- running


def fake_task(task: Task, settings: SweepSettings, folder: Path, cache) -> dict:
    """A task that takes no time: numbers from the seed; ``camera-relative`` on seed 2 fails."""
    calls = folder / "calls"
    calls.mkdir(exist_ok=True)
    (calls / f"{task.name}.{len(list(calls.iterdir()))}").write_text("")
    rec = {"seed": task.seed, "severity": task.severity, "condition": task.condition}
    rec |= {"task": task.name, "settings": settings.key(), "elapsed_s": 0.01}
    if task.condition == "camera-relative" and task.seed == 2:
        rec |= {"status": "failed", "error": "RuntimeError: injected"}
    else:
        steer = {
            "lost": task.condition is None and task.seed % 2 == 0,
            "lost_in_setup": False,
            "lost_at_s": 0.1 if task.condition is None and task.seed % 2 == 0 else None,
            "lost_side": None,
            "wheel_min_deg": -10.0,
            "wheel_max_deg": 10.0,
            "tracking_rms_deg": 0.5 + 0.1 * task.seed,
            "peak_grip_force_N": 20.0,
            "peak_opening_pull_N": 10.0,
            "tension_min_N": 10.0,
            "tension_max_N": 200.0,
        }
        rec |= {"status": "ok", "error": None, "steering": steer}
        if task.condition is None:
            rec["calibration_error_deg_rms"] = 3.0
        else:
            extra = 1.0 if task.condition == "camera-relative" else 0.0
            rec["geometric"] = {"hand_error_mm": 15.0 + task.seed, "joint_error_deg": 2.0}
            rec["learned"] = {"hand_error_mm": 5.0 + task.seed + extra, "joint_error_deg": 2.1}
            # The learning run's metrics, where the table reads the joint error's split.
            split = {
                "geometric": {"arm_joint_error_moving_hand_deg_rms": 1.6 + 0.1 * task.seed},
                "final": {"arm_joint_error_moving_hand_deg_rms": 0.7 + 0.1 * task.seed},
            }
            for part in split.values():
                part["arm_joint_error_null_space_deg_rms"] = 3.0
            atomic_write_json(folder / "learning" / task.name / "metrics.json", split)
    atomic_write_json(folder / "cells" / f"{task.name}.json", rec)
    return rec


def _calls(folder: Path) -> list[str]:
    return sorted(p.name.rsplit(".", 1)[0] for p in (folder / "calls").iterdir())


SETTINGS = SweepSettings(seeds=(0, 1, 2, 3), conditions=("paper", "camera-relative"))


def test_sweep_runs_in_parallel_records_failures_and_resumes(tmp_path):
    states = []
    records = run_sweep(
        SETTINGS, tmp_path, workers=2, progress=lambda s: states.append(s.remaining),
        task_runner=fake_task,
    )  # fmt: skip
    assert len(records) == 12 and len(_calls(tmp_path)) == 12
    failed = [r["task"] for r in records if r["status"] != "ok"]
    assert failed == ["camera-relative_severity1_seed2"]
    assert states[-1] == 0
    summary = write_outputs(tmp_path, SETTINGS, records)
    paper = summary["conditions"]["paper"]["1"]
    assert paper["robots"] == 4 and paper["lost_before"]["lost"] == 2
    assert paper["lost_after"]["lost"] == 0 and paper["lost_after"]["high"] < 0.6
    assert paper["learned_hand_error_mm"]["median"] == pytest.approx(6.5)
    camera = summary["conditions"]["camera-relative"]["1"]
    assert camera["robots"] == 3 and camera["failed"] == 1
    # What learning did, robot by robot: the hand error fell by 10 mm on each.
    effect = paper["learning_effect"]
    assert effect["hand_error_mm"]["pairs"] == 4
    assert effect["hand_error_mm"]["median_difference"] == pytest.approx(-10.0)
    assert effect["joint_error_moving_hand_deg"]["median_difference"] == pytest.approx(-0.9)
    assert effect["joint_error_null_space_deg"]["median_difference"] == pytest.approx(0.0)
    assert paper["learned_joint_error_moving_hand_deg"]["median"] == pytest.approx(0.85)
    pair = summary["paired"]["camera-relative - paper"]["1"]["learned_hand_error_mm"]
    assert pair["pairs"] == 3 and pair["median_difference"] == pytest.approx(1.0)
    table = pq.read_table(tmp_path / "table.parquet").to_pylist()
    assert len(table) == 8 and {r["condition"] for r in table} == {"paper", "camera-relative"}
    assert (tmp_path / "table.csv").read_text().splitlines()[0].startswith('"condition"')
    page = (tmp_path / "report.html").read_text()
    assert "Wilcoxon" in page and "lost_share.png" in page and "What learning changed" in page
    assert (tmp_path / "lost_share.png").stat().st_size > 1000
    # Resume: only the failed task runs again; the kept ones are not touched.
    before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "cells").iterdir()}
    run_sweep(SETTINGS, tmp_path, workers=2, task_runner=fake_task)
    assert _calls(tmp_path).count("camera-relative_severity1_seed2") == 2
    assert len(_calls(tmp_path)) == 13
    after = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "cells").iterdir()}
    changed = [k for k in before if before[k] != after[k]]
    assert changed == ["camera-relative_severity1_seed2.json"]
    # Other settings: nothing is kept.
    run_sweep(SweepSettings(seeds=(0,), postures=10), tmp_path, workers=1, task_runner=fake_task)
    assert len(_calls(tmp_path)) == 15


def test_sweep_runs_on_ray(tmp_path):
    ray = pytest.importorskip("ray")
    # The workers import this test module to run its fake task: give them its folder. A sweep
    # uses a Ray that is already running and leaves it running.
    tests = str(Path(__file__).resolve().parent)
    ray.init(
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": {"PYTHONPATH": tests, "MUJOCO_GL": "egl"}},
    )
    try:
        settings = SweepSettings(seeds=(0, 1), conditions=("paper",))
        records = run_sweep(settings, tmp_path, backend="ray", task_runner=fake_task)
        assert ray.is_initialized()
    finally:
        ray.shutdown()
    assert [r["status"] for r in records] == ["ok"] * 4
    assert len(_calls(tmp_path)) == 4


def test_sweep_command_refuses_bad_input_and_lists_conditions(tmp_path):
    runner = CliRunner()
    listed = runner.invoke(app, ["sweep", "--list-conditions"])
    assert listed.exit_code == 0 and "camera-relative" in listed.output
    for args, message in (
        (["--seeds", "3-1"], "Seeds"),
        (["--condition", "nope"], "condition"),
        (["--backend", "slurm"], "backend"),
    ):
        result = runner.invoke(app, ["sweep", "-o", str(tmp_path / "s"), *args])
        assert result.exit_code == 2, result.output
        assert message in result.output


def _cells(folder: Path) -> dict[str, dict]:
    """Every cell's record without its time."""
    cells = {p.stem: json.loads(p.read_text()) for p in (folder / "cells").iterdir()}
    for cell in cells.values():
        cell.pop("elapsed_s")
    return cells


def test_a_real_tiny_sweep_gives_the_same_cells_on_both_backends(tmp_path, request):
    args = ["sweep", "--seeds", "1-2", "-c", "paper", "-c", "length-only", "--quick"]
    args += ["--amplitude-deg", "5", "--cache", str(cache_dir(request))]
    local = CliRunner().invoke(app, [*args, "--workers", "2", "-o", str(tmp_path / "local")])
    assert local.exit_code == 0, local.output
    assert "paper, severity 1: " in local.output
    # No address: the command starts a local Ray and stops it again.
    ray_run = CliRunner().invoke(app, [*args, "--backend", "ray", "-o", str(tmp_path / "ray")])
    assert ray_run.exit_code == 0, ray_run.output
    cells = _cells(tmp_path / "local")
    assert set(cells) == {
        f"{what}_severity1_seed{seed}"
        for what in ("geometric", "paper", "length-only")
        for seed in (1, 2)
    }
    assert all(c["status"] == "ok" for c in cells.values()), cells
    assert _cells(tmp_path / "ray") == cells
    learned = cells["paper_severity1_seed1"]
    assert learned["learned"]["hand_error_mm"] > 0 and learned["geometric"]["hand_error_mm"] > 0
    assert learned["steering"]["peak_grip_force_N"] > 0
    assert cells["length-only_severity1_seed1"]["learned"] != learned["learned"]
    rows = pq.read_table(tmp_path / "local" / "table.parquet").to_pylist()
    assert len(rows) == 4
    assert all(r["calibration_error_deg_rms"] > 0 for r in rows)
    assert all(r["before_wheel_max_deg"] is not None for r in rows)
