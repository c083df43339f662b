"""Time series of a run (a trace) as CSV: one row a sample, one column a quantity.

Column names say the quantity and its unit, and for a vector quantity which element:
``length_measured_m.left_rhomboid``, ``joint_true_rad.left_elbow_pitch``. An empty cell is a
sample that does not exist (no camera frame at that tick, an estimate the estimator rejected).
docs/formats.md ("Traces") lists the columns of each run.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.io import atomic_write_bytes

TRACE_FILE = "trace.csv"


def columns(quantity: str, names: Iterable[str], values: Iterable[float]) -> dict[str, float]:
    """``{quantity.name: value}`` for a vector quantity (``quantity`` carries the unit)."""
    return {f"{quantity}.{n}": float(v) for n, v in zip(names, values, strict=True)}


class Trace:
    """Rows of named values, written as CSV; every row has the first row's columns.

    Args:
        rows: rows to start from (a resumed run's trace).
    """

    def __init__(self, rows: Iterable[Mapping[str, float | None]] = ()):
        self.rows: list[dict[str, float | None]] = []
        self.names: list[str] = []
        for row in rows:
            self.append(row)

    def __len__(self) -> int:
        return len(self.rows)

    def append(self, row: Mapping[str, float | None]) -> None:
        """Add one sample; None (or NaN) is an empty cell."""
        if not self.names:
            self.names = list(row)
        elif list(row) != self.names:
            missing = sorted(set(self.names) ^ set(row))
            raise InvalidInputError(f"Trace row has other columns than the first: {missing[:5]}")
        self.rows.append(dict(row))

    def to_csv(self) -> bytes:
        """The trace as CSV text (UTF-8), a header line and one line per row."""
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(self.names)
        for row in self.rows:
            writer.writerow([_cell(row[n]) for n in self.names])
        return buf.getvalue().encode()

    def write(self, path: str | Path) -> Path:
        """Write the CSV atomically."""
        return atomic_write_bytes(Path(path), self.to_csv())

    @classmethod
    def read(cls, path: str | Path) -> Trace:
        """A trace written by :meth:`write` (empty cells become None)."""
        rows = []
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                rows.append({k: (None if v == "" else float(v)) for k, v in row.items()})
        return cls(rows)


def as_written(value: float) -> float:
    """``value`` as a trace file keeps it (9 significant digits): a number computed from a trace
    in memory then equals the one computed from the file a resumed run reads back."""
    return float(_cell(float(value)))


def _cell(value: float | None) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    return f"{value:.9g}"


def read_trace(path: str | Path) -> dict[str, np.ndarray]:
    """A trace CSV as ``{column: array}`` (float; empty cells are NaN)."""
    path = Path(path)
    try:
        with open(path, newline="") as f:
            reader = csv.reader(f)
            header = next(reader)
            data = [[float(v) if v != "" else np.nan for v in row] for row in reader]
    except (OSError, StopIteration, ValueError) as exc:
        raise InvalidInputError(f"Cannot read trace {path}: {exc}") from exc
    table = np.array(data, dtype=float).reshape(len(data), len(header))
    return {name: table[:, i] for i, name in enumerate(header)}


def vector(trace: Mapping[str, np.ndarray], quantity: str) -> tuple[list[str], np.ndarray]:
    """The element names and the (samples, elements) array of one vector quantity of a trace
    read by :func:`read_trace` (``vector(t, "tension_N")``)."""
    prefix = quantity + "."
    names = [k[len(prefix) :] for k in trace if k.startswith(prefix)]
    if not names:
        raise InvalidInputError(f"The trace has no quantity {quantity!r}.")
    return names, np.stack([trace[prefix + n] for n in names], axis=1)
