"""The studies' shared helpers are the benchmarks' (``benchmarks/common.py``): machine facts,
JSON output under ``benchmarks/results``, offscreen rendering, the plant's integrator. Loaded
from that file, not copied."""

from __future__ import annotations

import importlib.util
from pathlib import Path

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "common.py"
_SPEC = importlib.util.spec_from_file_location("benchmarks_common", _PATH)
_COMMON = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(_COMMON)

RESULTS = _COMMON.RESULTS
baseline = _COMMON.baseline
machine = _COMMON.machine
pin_one_core = _COMMON.pin_one_core
use_integrator = _COMMON.use_integrator
write_result = _COMMON.write_result

__all__ = ["RESULTS", "baseline", "machine", "pin_one_core", "use_integrator", "write_result"]
