"""Shared helpers of the benchmark scripts and the studies (``studies/common.py`` loads this file):
machine facts, JSON output under ``benchmarks/results``, the plant's integrator."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"

# Benchmarks are programs: offscreen rendering on a machine without a display (before any
# benchmark imports mujoco; the library itself never sets it).
from bodyimage.report.render import select_offscreen_gl  # noqa: E402

select_offscreen_gl()


def baseline(module: str):
    """A hot path's code as it was before it was made fast, kept under tests/ as the reference
    its bit-for-bit test compares against: the baseline a benchmark times in the same run."""
    import importlib

    tests = str(Path(__file__).resolve().parents[1] / "tests")
    if tests not in sys.path:
        sys.path.insert(0, tests)
    return importlib.import_module(module)


def pin_one_core() -> None:
    """Run on one core: single-threaded BLAS/torch and, where possible, CPU affinity."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
        except OSError:
            pass


def machine() -> dict:
    import mujoco
    import numpy

    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "mujoco": mujoco.__version__,
        "numpy": numpy.__version__,
    }


def write_result(name: str, result: dict) -> Path:
    """Write ``benchmarks/results/{name}.json`` atomically and return its path."""
    from bodyimage.io import atomic_write_json

    result = {"benchmark": name, "machine": machine(), **result}
    return atomic_write_json(RESULTS / f"{name}.json", result)


def use_integrator(name: str) -> None:
    """Build every plant of this process with MuJoCo's integrator ``name``."""
    import mujoco

    import bodyimage.sim.plant as plant_module

    integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{name.upper()}")
    build = plant_module.build_plant_spec

    def build_with(*args, **kwargs):
        spec, report = build(*args, **kwargs)
        spec.option.integrator = integrator
        return spec, report

    plant_module.build_plant_spec = build_with
