"""Atomic file output: a file is either the old one or the complete new one, never half written.

Files and folders are created with the process's umask (as ``open`` and ``mkdir`` would), not
``tempfile``'s private 0600. Paths a user gives for output are checked before any work starts
(:func:`check_output_file`, :func:`check_output_dir`), so a run does not fail at its end.
"""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path
from typing import IO, Any

import numpy as np

from bodyimage.exceptions import InvalidInputError


def fsync_dir(path: Path) -> None:
    """Flush a folder's entries (a rename in it) to disk; a no-op where folders cannot be opened."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_new_file(path: Path, payload: bytes) -> None:
    """Create ``path`` (it must not exist), write ``payload`` and fsync it; mode 0666 & ~umask."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    with os.fdopen(fd, "wb") as f:
        f.write(payload)
        f.flush()
        os.fsync(f.fileno())


def atomic_write_bytes(path: Path, payload: bytes) -> Path:
    """Write ``payload`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
    try:
        write_new_file(tmp, payload)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)
    return path


def json_default(obj: Any) -> Any:
    """``json.dumps``' ``default``: NumPy arrays and scalars as lists and numbers, paths as text."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"Object of type {type(obj).__name__} is not JSON serialisable")


def json_bytes(obj: Any) -> bytes:
    """``obj`` as indented JSON (NumPy values converted), UTF-8, with a final newline."""
    return (json.dumps(obj, indent=2, default=json_default, allow_nan=False) + "\n").encode()


def atomic_write_json(path: Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON (NumPy values converted), atomically."""
    return atomic_write_bytes(Path(path), json_bytes(obj))


def _no_nul(path: Path) -> Path:
    if "\x00" in str(path):
        raise InvalidInputError(f"path {str(path)!r} contains a NUL character.")
    return Path(path)


def reading_error(exc: OSError, what: str, path: Path) -> InvalidInputError:
    """The error to raise when ``path`` (a ``what``, e.g. "targets file") cannot be read."""
    if isinstance(exc, FileNotFoundError):
        return InvalidInputError(f"{what} {path} not found.")
    if isinstance(exc, IsADirectoryError):
        return InvalidInputError(f"{what} {path} is a folder, not a file.")
    return InvalidInputError(f"cannot read {what} {path}: {exc.strerror}.")


def open_text(path: Path, what: str) -> IO[str]:
    """``path`` opened for reading as UTF-8 text; errors name it as a ``what``."""
    path = _no_nul(Path(path))
    try:
        return open(path, encoding="utf-8")  # noqa: SIM115 - the caller closes it
    except OSError as exc:
        raise reading_error(exc, what, path) from exc


def read_json(path: Path, what: str) -> Any:
    """Parse the JSON file ``path``; an unreadable or malformed file raises an error naming it.

    Args:
        path: the file.
        what: what the file is, for the message (e.g. ``"targets file"``).
    """
    path = _no_nul(path)
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise reading_error(exc, what, path) from exc
    except UnicodeDecodeError as exc:
        raise InvalidInputError(f"{what} {path} is not UTF-8 text ({exc.reason}).") from exc
    except (json.JSONDecodeError, RecursionError) as exc:
        raise InvalidInputError(f"{what} {path} is not valid JSON: {exc}.") from exc


def _writable_folder(folder: Path, what: str) -> None:
    """Create ``folder`` (and its parents) if needed and check that files can be created in it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError as exc:
        raise InvalidInputError(f"{what} {folder} is a file, not a folder.") from exc
    except NotADirectoryError as exc:
        raise InvalidInputError(
            f"cannot create {what} {folder}: a part of the path is a file, not a folder."
        ) from exc
    except OSError as exc:
        raise InvalidInputError(f"cannot create {what} {folder}: {exc.strerror}.") from exc
    probe = folder / f".bodyimage-probe.{secrets.token_hex(6)}.tmp"
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    except OSError as exc:
        raise InvalidInputError(f"cannot write into {what} {folder}: {exc.strerror}.") from exc
    probe.unlink(missing_ok=True)


def check_output_dir(path: Path) -> Path:
    """An output folder that exists or can be created and is writable (created here)."""
    path = _no_nul(path)
    if path.exists() and not path.is_dir():
        raise InvalidInputError(f"output folder {path} is a file, not a folder.")
    _writable_folder(path, "output folder")
    return path


def check_output_file(path: Path, *inputs: Path) -> Path:
    """An output file that can be written: not a folder, not one of ``inputs``, its folder
    writable (created here). Nothing is written to ``path`` itself."""
    path = _no_nul(path)
    if path.is_dir():
        raise InvalidInputError(f"output {path} is a folder; give a file name.")
    for source in inputs:
        if Path(source).exists() and path.exists() and os.path.samefile(source, path):
            raise InvalidInputError(
                f"output {path} is the input file {source}; writing it would replace the input."
            )
        if Path(os.path.abspath(source)) == Path(os.path.abspath(path)):
            raise InvalidInputError(f"output {path} is the input file; give another output.")
    _writable_folder(path.parent if str(path.parent) else Path("."), "folder of the output")
    return path


def relative_path(path: Path, start: Path) -> str:
    """``path`` relative to the folder ``start`` (POSIX separators), for files that must not
    carry absolute paths; the bare name where no relative path exists (another drive)."""
    try:
        return Path(os.path.relpath(Path(path).resolve(), Path(start).resolve())).as_posix()
    except ValueError:
        return Path(path).name
