"""The ``ik`` command's files: hand targets in, one result per target out, in constant memory.

Two formats each way (docs/formats.md, "ik"):

- JSON, one document: ``{"targets": [...]}`` in (schema ``ik_targets``), ``{"format_version",
  "rhythm_ratio", "scapula", "strict_rhythm", "procedure", "results": [...]}`` out (schema
  ``ik_result``);
- JSON Lines (a name ending ``.jsonl``, or ``-`` for standard input or output): one target a line
  in (schema ``ik_target``); out, a header line with the five settings, then one result a line.

Targets are read one at a time from JSON Lines (a JSON document is parsed whole) and each result is
written as soon as it is solved, so memory does not grow with the number of targets. A JSON
document is read in chunks up to :data:`MAX_DOCUMENT_BYTES`, a line up to
:data:`MAX_LINE_CHARS`: an endless input (/dev/zero, a FIFO or a pipe that never ends) is refused
in bounded memory. A file result goes through a temporary file beside it, renamed over it at the
end: a run that fails leaves an existing output as it was. With ``workers`` > 1, chunks of
targets are solved on worker processes, a bounded number at a time, and written in the input's
order; every result is the one a single process gives (each solve starts from the solver's
initial posture).
"""

from __future__ import annotations

import io
import json
import os
import signal
import stat
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import IO, Any

from bodyimage.exceptions import InvalidInputError
from bodyimage.formats import FORMAT_VERSION, excerpt, validate
from bodyimage.io import json_default, open_text, output_stream, reading_error
from bodyimage.posture.target import HandTarget

#: The name that means standard input (``--input``) or standard output (``--output``).
STDIO = "-"
#: File name endings read and written as JSON Lines.
LINE_SUFFIXES = (".jsonl", ".ndjson")
#: Targets a worker solves per chunk, and chunks in flight per worker (bounds the memory).
CHUNK = 64
IN_FLIGHT_PER_WORKER = 4

# The bounds on what is read. One target is about 200 bytes as JSON (``{"arm": "right",
# "position": [3 numbers], "quaternion": [4 numbers]}`` at full precision), 300 indented as
# ``json.dump(..., indent=2)`` writes it; parsed, it takes about 1 kB of Python objects, and one
# solve takes about 20 ms.
#: The largest JSON targets document read, bytes: 16 MiB is about 55 000 targets indented, 85 000
#: compact, a quarter of an hour of solving on one process or more, and 50-90 MB once parsed. No
#: hand-written file or generated batch of one experiment comes near it; more targets belong in
#: JSON Lines, which is read a line at a time in constant memory. Reading stops, and the file is
#: refused, at the first byte beyond it (before reading when the file's size says so). Bounded
#: so that an endless stream (/dev/zero, a FIFO) is refused with the command's whole footprint
#: under 300 MB: its imports take some 270 MB, so 64 MiB took it to 334 MB.
MAX_DOCUMENT_BYTES = 16 << 20
#: The longest JSON Lines line read, characters, its newline included: a target's line takes
#: about 200, 65 536 is 300 times that (room for any spacing or digits a writer gives it). A
#: longer line, or an input with no newline (a binary file, /dev/zero), is refused there.
MAX_LINE_CHARS = 65536
#: Bytes read at a time from a JSON document.
READ_BYTES = 1 << 20


def is_lines(path: str | Path) -> bool:
    """Whether ``path`` is read or written as JSON Lines (``-`` or a ``.jsonl`` name)."""
    return str(path) == STDIO or Path(path).suffix.lower() in LINE_SUFFIXES


# ---------------------------------------------------------------------- reading targets


def read_targets(path: str | Path, arms: tuple[str, ...]) -> Iterator[HandTarget]:
    """The targets of ``path`` in order: a JSON document is read and checked whole, here; JSON
    Lines are opened here and read one line at a time as the iterator is used.

    Errors name the file and the target (its index, and for JSON Lines its line)."""
    if not is_lines(path):
        return iter(_document_targets(Path(path), arms))
    return _line_targets(path, _open_input(path), arms)


def _document_targets(path: Path, arms: tuple[str, ...]) -> list[HandTarget]:
    payload = _parse(_read_document(path), f"targets file {path}")
    if not isinstance(payload, dict) or not isinstance(payload.get("targets"), list):
        raise InvalidInputError(f"{path}: expected an object with a 'targets' list.")
    targets = [
        HandTarget.from_dict(t, i, arms, where=f"{path}: target {i}")
        for i, t in enumerate(payload["targets"])
    ]
    validate(payload, "ik_targets", str(path))
    return targets


def _read_document(path: Path) -> str:
    """The text of the JSON targets file ``path``, read in chunks of :data:`READ_BYTES` and
    refused as soon as it has more than :data:`MAX_DOCUMENT_BYTES`."""
    what = "targets file"
    bound = MAX_DOCUMENT_BYTES
    too_big = InvalidInputError(
        f"{what} {path} is larger than {_size(bound)}, the most a JSON targets file may hold "
        f"(about {_rounded(bound // 300):,} targets); give more targets as JSON Lines (a "
        ".jsonl file, one target a line, read a line at a time)."
    )
    chunks: list[bytes] = []  # joined at the end: no over-allocation while reading
    size = 0
    with open_text(path, what) as text:  # names the file in its errors; read as bytes here
        stream = text.buffer
        try:
            info = os.fstat(stream.fileno())
            if stat.S_ISREG(info.st_mode) and info.st_size > bound:
                raise too_big
            while chunk := stream.read(READ_BYTES):
                size += len(chunk)
                if size > bound:
                    raise too_big
                chunks.append(chunk)
        except OSError as exc:
            raise reading_error(exc, what, path) from exc
    data = b"".join(chunks)
    del chunks
    try:
        return data.decode("utf-8-sig")  # a leading BOM (common from Windows editors) is dropped
    except UnicodeDecodeError as exc:
        raise InvalidInputError(f"{what} {path} is not UTF-8 text ({exc.reason}).") from exc


def _rounded(n: int) -> int:
    """``n`` to two significant digits."""
    return round(n, 2 - len(str(n))) if n >= 100 else n


def _size(n: int) -> str:
    for unit, shift in (("MiB", 20), ("KiB", 10)):
        if n >= 1 << shift and n % (1 << shift) == 0:
            return f"{n >> shift} {unit}"
    return f"{n} bytes"


class _DuplicateKey(Exception):
    """A key found twice in one JSON object (raised by :func:`_object`, ``args[0]`` the key)."""


def _object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object from its (key, value) pairs; a key given twice raises :class:`_DuplicateKey`
    (JSON leaves undefined which one counts, Python's json keeps the last one silently)."""
    obj = dict(pairs)
    if len(obj) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise _DuplicateKey(key)
            seen.add(key)
    return obj


def _parse(text: str, where: str) -> Any:
    """``text`` parsed as JSON; ``where`` (the file, and the line) names it in errors. An object
    with a key given twice is refused."""
    try:
        return json.loads(text, object_pairs_hook=_object)
    except _DuplicateKey as exc:
        raise InvalidInputError(
            f"{where} gives the key {excerpt(exc.args[0])} twice in one object; give each key "
            "once (which one would count is not defined)."
        ) from None
    except (json.JSONDecodeError, RecursionError) as exc:
        raise InvalidInputError(f"{where} is not valid JSON: {exc}.") from exc
    except ValueError as exc:  # an integer literal longer than Python converts
        raise InvalidInputError(
            f"{where} holds an integer of more than {sys.get_int_max_str_digits()} digits."
        ) from exc


def _line_targets(path: str | Path, stream: IO[str], arms: tuple[str, ...]) -> Iterator[HandTarget]:
    name = _name(path)
    index = 0
    try:
        for line_no, obj in _json_lines(name, stream):
            where = f"{name} line {line_no}"
            validate(obj, "ik_target", where)
            yield HandTarget.from_dict(obj, index, arms, where=where)
            index += 1
    finally:
        if str(path) != STDIO:
            stream.close()
    if index == 0:
        raise InvalidInputError(f"{name} has no targets (one JSON object a line).")


def _name(path: str | Path) -> str:
    return "standard input" if str(path) == STDIO else str(path)


def _json_lines(name: str, stream: IO[str]) -> Iterator[tuple[int, Any]]:
    """(line number from 1, parsed object) of every line of ``stream`` that is not blank (blank
    lines count in the numbers); a line longer than :data:`MAX_LINE_CHARS` is refused."""
    line_no = 0
    while True:
        try:
            line = stream.readline(MAX_LINE_CHARS + 1)
        except UnicodeDecodeError as exc:
            raise InvalidInputError(
                f"{name} line {line_no + 1} is not UTF-8 text ({exc.reason})."
            ) from exc
        except OSError as exc:
            raise InvalidInputError(f"cannot read {name}: {exc.strerror}.") from exc
        if not line:
            return
        line_no += 1
        if line_no == 1 and line.startswith("\ufeff"):  # a BOM (Windows editors): first line only
            line = line[1:]
        if len(line) > MAX_LINE_CHARS:
            raise InvalidInputError(
                f"{name} line {line_no} is longer than {MAX_LINE_CHARS} characters, the most "
                "one line may hold (a target takes about 200): JSON Lines hold one target a line."
            )
        if not line.strip():
            continue
        yield line_no, _parse(line, f"{name} line {line_no}")


def _open_input(path: str | Path) -> IO[str]:
    """Standard input for ``-``, else the file opened for reading (errors name it)."""
    if str(path) == STDIO:  # UTF-8 whatever the locale says
        buffer = getattr(sys.stdin, "buffer", None)
        return sys.stdin if buffer is None else io.TextIOWrapper(buffer, encoding="utf-8")
    return open_text(Path(path), "targets file")


# ---------------------------------------------------------------------- solving


@dataclass(frozen=True)
class SolverSpec:
    """What builds the same rhythm IK in another process.

    Attributes:
        robot_file: the robot description (TOML), None for Kengoro.
        ratio: rhythm ratio A, None for the description's.
        reach_limited: apply only the share of the rhythm that keeps the target in reach.
        scapula: run the rhythm's steps 3 and 4 (False: the fixed-scapula IK only).
        procedure: ``paper`` (the four steps) or ``coupled`` (the rhythm held on the final
            posture, ``posture.coupled``).
    """

    robot_file: str | None
    ratio: float | None
    reach_limited: bool
    scapula: bool
    procedure: str = "paper"

    def build(self, hand_ik=None):
        """The solver (``hand_ik``: an already built ``HandIK`` of this spec's robot, else one
        is built here from ``robot_file``)."""
        from bodyimage.posture.ik import HandIK
        from bodyimage.posture.rhythm import RhythmIK
        from bodyimage.robot.model import RobotModel, default_robot

        if hand_ik is None:
            file = self.robot_file
            robot = default_robot() if file is None else RobotModel.from_file(file)
            hand_ik = HandIK(robot)
        return RhythmIK(
            hand_ik, ratio=self.ratio, reach_limited=self.reach_limited, procedure=self.procedure
        )


def solve_record(rhythm, spec: SolverSpec, index: int, target: HandTarget) -> dict[str, Any]:
    """Solve one target; its record of the ``ik`` output (schema ``ik_result``)."""
    from bodyimage.posture.results import result_record

    t0 = time.perf_counter()
    result = rhythm.solve(target, scapula=spec.scapula)
    return result_record(rhythm, index, target, result, time.perf_counter() - t0)


def solve_all(
    targets: Iterable[HandTarget], spec: SolverSpec, rhythm=None, workers: int = 1
) -> Iterator[dict[str, Any]]:
    """The record of every target, in order, as each is solved.

    Args:
        targets: hand targets (read lazily: at most a few chunks are held at a time).
        spec: the solver.
        rhythm: the solver of this process (``spec.build()``), used when ``workers`` is 1.
        workers: processes; more than 1 solves chunks of :data:`CHUNK` targets in parallel.
    """
    if workers < 1:
        raise InvalidInputError(f"workers must be >= 1; got {workers}.")
    if workers == 1:
        rhythm = rhythm if rhythm is not None else spec.build()
        for index, target in enumerate(targets):
            yield solve_record(rhythm, spec, index, target)
        return
    yield from _solve_parallel(targets, spec, workers)


def _solve_parallel(
    targets: Iterable[HandTarget], spec: SolverSpec, workers: int
) -> Iterator[dict[str, Any]]:
    # Spawned workers (no fork of a process that may hold GL or torch state); each builds its
    # solver once. Chunks are submitted while fewer than workers × IN_FLIGHT_PER_WORKER are out,
    # and their results are given back in submission order.
    pool = ProcessPoolExecutor(
        workers, mp_context=get_context("spawn"), initializer=_init_worker, initargs=(spec,)
    )
    try:
        pending: list[Future] = []
        chunk: list[tuple[int, HandTarget]] = []
        limit = workers * IN_FLIGHT_PER_WORKER
        for index, target in enumerate(targets):
            chunk.append((index, target))
            if len(chunk) == CHUNK:
                pending.append(pool.submit(_solve_chunk, chunk))
                chunk = []
                while len(pending) >= limit:
                    yield from pending.pop(0).result()
        if chunk:
            pending.append(pool.submit(_solve_chunk, chunk))
        while pending:
            yield from pending.pop(0).result()
    finally:  # also when the reader or the writer failed: nothing more is solved
        pool.shutdown(wait=True, cancel_futures=True)


_WORKER: tuple[Any, SolverSpec] | None = None


def _init_worker(spec: SolverSpec) -> None:
    global _WORKER
    # Ctrl-C reaches the whole process group: the main process ends the run (exit 130, one
    # line); a worker that also raised KeyboardInterrupt would print its own traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER = (spec.build(), spec)


def _solve_chunk(chunk: list[tuple[int, HandTarget]]) -> list[dict[str, Any]]:
    assert _WORKER is not None, "the worker's solver is built by its initializer"
    rhythm, spec = _WORKER
    return [solve_record(rhythm, spec, index, target) for index, target in chunk]


# ---------------------------------------------------------------------- writing results


@contextmanager
def open_output(path: str | Path) -> Iterator[IO[str]]:
    """A text stream for ``path``: standard output for ``-``; else
    :func:`bodyimage.io.output_stream`'s (a regular file, also behind a link, is written to a
    temporary file in its folder, fsynced and renamed onto it when the block ends without an
    error, removed when it raises, so an existing file stays as it was; a FIFO or a character
    device is written in place). Mode 0666 & ~umask, as ``open`` gives."""
    if str(path) == STDIO:
        yield sys.stdout
        sys.stdout.flush()
        return
    with output_stream(Path(path), text=True) as stream:
        yield stream


def write_results(
    stream: IO[str],
    header: dict[str, Any],
    records: Iterable[dict[str, Any]],
    lines: bool,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> int:
    """Write ``header`` and every record to ``stream`` as they come; return how many.

    Args:
        stream: where to write.
        header: the output's settings (``format_version``, ``rhythm_ratio``, ...).
        records: result records, in order.
        lines: JSON Lines (a header line, then one record a line) instead of one JSON document.
        on_record: called with each record once it is written (progress, counts).
    """
    count = 0
    if lines:
        stream.write(_dumps(header) + "\n")
        for record in records:
            stream.write(_dumps(record) + "\n")
            count += 1
            if on_record is not None:
                on_record(record)
        return count
    stream.write("{\n")
    for key, value in header.items():
        stream.write(f"  {json.dumps(key)}: {_dumps(value)},\n")
    stream.write('  "results": [')
    for record in records:
        text = json.dumps(record, indent=2, default=json_default, allow_nan=False)
        stream.write(("\n" if count == 0 else ",\n") + _indent(text, "    "))
        count += 1
        if on_record is not None:
            on_record(record)
    stream.write("\n  ]\n}\n" if count else "]\n}\n")
    return count


def result_header(
    rhythm_ratio: float, spec: SolverSpec, model_rhythm: tuple[str, ...] = ()
) -> dict[str, Any]:
    """The settings every ``ik`` output starts with; ``model_rhythm``: the arms whose rhythm is
    the model's coupling (``rhythm = "model"``, not ``rhythm_ratio``), written only if any."""
    header = {
        "format_version": FORMAT_VERSION,
        "rhythm_ratio": rhythm_ratio,
        "scapula": spec.scapula,
        "strict_rhythm": not spec.reach_limited,
        "procedure": spec.procedure,
    }
    if model_rhythm:
        header["model_rhythm_arms"] = list(model_rhythm)
    return header


def _dumps(obj: Any) -> str:
    return json.dumps(obj, separators=(", ", ": "), default=json_default, allow_nan=False)


def _indent(text: str, prefix: str) -> str:
    return "\n".join(prefix + line for line in text.splitlines())
