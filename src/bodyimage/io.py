"""Atomic file output: a file is either the old one or the complete new one, never half written.

Outputs are written with :func:`output_stream` (:func:`atomic_write_bytes`,
:func:`atomic_write_json`), which never replaces anything but a regular file: a symbolic link is
written through (the file it points to is replaced atomically, the link stays a link), a FIFO or
a character device (/dev/null, a terminal) is opened and written in place, as a shell's ``>``
would, and a folder, a block device or a socket is refused.

Files and folders are created with the process's umask (as ``open`` and ``mkdir`` would), not
``tempfile``'s private 0600. Paths a user gives for output are checked before any work starts
(:func:`check_output_file`, :func:`check_output_dir`), so a run does not fail at its end, and
nothing is created by the check: a folder is made when the first file is written into it, and
removed again if that fails (:func:`output_stream`, :func:`output_folder`), so a command that
fails leaves no empty folder behind. What an output would replace is told by
:func:`existing_output` (a file) and :func:`folder_in_use` (a folder), for the commands to refuse
it unless they are told to replace it.

A write that fails for want of room or of rights (a full disk or quota, a read-only file system,
a permission denied: :data:`WRITE_FAILURES`) raises :class:`~bodyimage.exceptions.OutputError`,
one line naming the output and what was removed; every other error of a write names the output
too (:func:`writing_error`).

Inputs that are read whole (a robot description, a body image, a checkpoint's files, a JSON
document) are read with :func:`read_limited`, up to a bound far above any real file of the kind
(:data:`MAX_ROBOT_FILE_BYTES`, :data:`MAX_JSON_BYTES`, :data:`MAX_WEIGHTS_BYTES`,
:data:`MAX_CHECKPOINT_FILE_BYTES`): a larger regular file is refused before a byte of it is read,
an endless FIFO or device (/dev/zero) at the first byte beyond the bound, in one line naming it,
so that no input, however large, fills the memory.
"""

from __future__ import annotations

import errno
import io
import json
import math
import os
import secrets
import stat
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from bodyimage.exceptions import InvalidInputError, OutputError

#: Why a write fails for want of room or of rights, and what to do: these errors are told as
#: :class:`OutputError` (:func:`writing_error`). (Not every platform has EDQUOT.)
WRITE_FAILURES = {
    getattr(errno, name): hint
    for name, hint in (
        ("ENOSPC", "free some space or write elsewhere"),
        ("EDQUOT", "free some space or write elsewhere"),
        ("EFBIG", "write elsewhere"),
        ("EROFS", "write elsewhere"),
        ("EACCES", "check its permissions or write elsewhere"),
        ("EPERM", "check its permissions or write elsewhere"),
    )
    if hasattr(errno, name)
}
# The bounds on the inputs read whole (:func:`read_limited`). Each is far above the largest file
# of its kind a run writes, and far below what would strain a machine's memory once read (and, for
# JSON, parsed: Python's objects take up to about ten times the text's size).
#: A robot description (TOML): Kengoro's is 11 KB with its simulator's wraps, compliance and open
#: joints and their reasoning (a published arm's 63 wrapping muscles might take 50 KB); 4 MiB would
#: describe thousands of joints and muscles, and tomllib holds it in ~40 MB.
MAX_ROBOT_FILE_BYTES = 4 << 20
#: A JSON document read whole: a body image's ``body_image.json`` (Kengoro's: 40 KB), a
#: checkpoint's ``learning_state.json`` (6 KB, and about 1 KB more a round of 50 postures) and
#: ``manifest.json`` (3 KB), a sweep task's record. 16 MiB, parsed, is at most ~200 MB.
MAX_JSON_BYTES = 16 << 20
#: Network weights (``body_image.pt``, a checkpoint's ``optimizer.pt`` and fast weights): 64 KB
#: for the paper's networks of 64 hidden units; 64 MiB holds networks of some 60 000 units.
MAX_WEIGHTS_BYTES = 64 << 20
#: Any file of a learning checkpoint (its manifest names each and its size): the teacher data and
#: the trace grow by about 2 KB a posture (0.6 MB for the paper's 300); 256 MiB is over 100 000
#: postures.
MAX_CHECKPOINT_FILE_BYTES = 256 << 20
#: Bytes read at a time by :func:`read_limited`.
_READ_CHUNK = 1 << 20

#: What :func:`output_stream` says it removed when writing a regular file fails.
PARTIAL_FILE = "the partial file was removed"


def writing_error(exc: OSError, path: Path, removed: str | None = None) -> OSError:
    """The error to raise for ``exc``, met writing the output ``path``.

    For a full disk or quota, a read-only file system or a permission denied
    (:data:`WRITE_FAILURES`): an :class:`OutputError`, one line naming ``path``, what went wrong,
    what was removed (``removed``, e.g. :data:`PARTIAL_FILE`) and what to do; it keeps ``exc``'s
    ``errno``. Any other error: ``exc`` as it is where it names a file, else the same error
    naming ``path``. An :class:`OutputError` is returned as it is.
    """
    if isinstance(exc, OutputError):
        return exc
    hint = WRITE_FAILURES.get(exc.errno)
    if hint is None:
        return exc if exc.filename is not None else OSError(exc.errno, exc.strerror, str(path))
    what = exc.strerror or os.strerror(exc.errno)
    gone = f"; {removed}" if removed else ""
    return OutputError(f"cannot write {path}: {what}{gone} ({hint}).", exc)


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
    """Create ``path`` (it must not exist), write ``payload`` and fsync it; mode 0666 & ~umask.
    If that fails, the file is removed and the error names it (:func:`writing_error`)."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    except OSError as exc:
        raise writing_error(exc, path) from exc
    try:
        stream, raw = _stream(fd, False, path, PARTIAL_FILE)
        with stream:
            stream.write(payload)
            stream.flush()
            raw.sync()
    except BaseException:
        path.unlink(missing_ok=True)
        raise


def make_folders(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; returns the folders created, innermost first
    (for :func:`remove_empty_folders`). If a part cannot be created, the parts made before it
    are removed again."""
    folder = Path(folder)
    missing = []
    for part in (folder, *folder.parents):
        if os.path.isdir(part):
            break
        missing.append(part)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except BaseException:
        remove_empty_folders(missing)
        raise
    return missing


def remove_empty_folders(folders: list[Path]) -> None:
    """Remove each of ``folders`` (innermost first) that holds nothing but empty folders; a
    folder that holds a file, or cannot be removed, stays, and so do its parents."""
    for folder in folders:
        for root, subfolders, _ in os.walk(folder, topdown=False):
            for name in subfolders:
                try:
                    os.rmdir(os.path.join(root, name))
                except OSError:
                    pass
        try:
            os.rmdir(folder)
        except OSError:
            return


def output_target(path: Path) -> tuple[Path, bool]:
    """Where the bytes of the output ``path`` go, and whether they are written there in place.

    A regular file or a new name: ``(path, False)``, to be written through a temporary file
    renamed onto it. A symbolic link (or a chain of them) to a regular file or to nothing yet:
    ``(the file at its end, False)``, so that the file is replaced and the link stays a link. A
    FIFO or a character device, also behind links: ``(path, True)``, opened and written in place
    (never renamed over); so is a link to a file without a name of its own (a /proc/self/fd
    entry of a deleted file). A folder, a block device, a socket or a link that loops:
    :class:`InvalidInputError`. A path that cannot be looked at (a part of it missing or a file)
    is returned as it is, for the writer to meet the error.
    """
    path = _no_nul(Path(path))
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InvalidInputError(f"cannot write output {path}: {exc.strerror}.") from exc
        if os.path.islink(path):  # a link to a file that does not exist yet: create that
            return Path(os.path.realpath(path)), False
        return path, False
    if stat.S_ISDIR(mode):
        raise InvalidInputError(f"output {path} is a folder; give a file name.")
    if stat.S_ISFIFO(mode) or stat.S_ISCHR(mode):
        return path, True
    if not stat.S_ISREG(mode):
        what = "a socket" if stat.S_ISSOCK(mode) else "not a regular file"
        what = "a block device" if stat.S_ISBLK(mode) else what
        raise InvalidInputError(f"output {path} is {what}; give a file name.")
    if not os.path.islink(path):
        return path, False
    real = Path(os.path.realpath(path))
    try:
        named = os.path.samefile(real, path)
    except OSError:
        named = False
    return (real, False) if named else (path, True)


def replace_file(tmp: Path, target: Path) -> None:
    """``os.replace(tmp, target)`` where ``target`` is a regular file or absent; anything else
    (a FIFO, a device, a link or a folder put there since the output was checked) is left as it
    is and the rename refused."""
    try:
        mode: int | None = os.lstat(target).st_mode
    except FileNotFoundError:
        mode = None
    if mode is not None and not stat.S_ISREG(mode):
        raise InvalidInputError(
            f"output {target} is no longer a regular file (it changed while it was written); "
            "left as it is."
        )
    os.replace(tmp, target)


class _OutputFile(io.FileIO):
    """A file descriptor opened for writing whose errors (a full disk, a FIFO's reader gone)
    name the output, as the errors of ``open`` do (:func:`writing_error`; ``removed``: what the
    writer removes when the write fails)."""

    def __init__(self, fd: int, shown: Path, removed: str | None = None):
        super().__init__(fd, "wb", closefd=True)
        self.shown = Path(shown)
        self.removed = removed

    def write(self, b: Any) -> int:
        try:
            return os.write(self.fileno(), b)
        except OSError as exc:
            raise writing_error(exc, self.shown, self.removed) from exc

    def sync(self) -> None:
        """fsync a regular file (a FIFO or a device has nothing to flush to disk)."""
        try:
            if stat.S_ISREG(os.fstat(self.fileno()).st_mode):
                os.fsync(self.fileno())
        except OSError as exc:
            raise writing_error(exc, self.shown, self.removed) from exc


def _stream(
    fd: int, text: bool, shown: Path, removed: str | None = None
) -> tuple[IO[Any], _OutputFile]:
    raw = _OutputFile(fd, shown, removed)
    buffered = io.BufferedWriter(raw)
    return (io.TextIOWrapper(buffered, encoding="utf-8") if text else buffered), raw


@contextmanager
def output_stream(path: Path, text: bool = False) -> Iterator[IO[Any]]:
    """A binary (or UTF-8 text) stream whose content ends up in ``path`` (see
    :func:`output_target`); errors writing it name ``path``.

    A regular file is written atomically: to a temporary file in its folder (the folder of a
    link's target, created if need be), fsynced and renamed onto it when the block ends without
    an error; when it raises, the temporary file is removed (the old file stays), and so are
    the folders made for it. A FIFO or a character device is opened (a FIFO waits for its
    reader, as a shell's ``>`` does) and written as the block goes; nothing is renamed. A full
    disk and the other :data:`WRITE_FAILURES` raise :class:`OutputError` naming ``path``.
    """
    path = Path(path)
    target, direct = output_target(path)
    binary = getattr(os, "O_BINARY", 0)
    if direct:
        try:
            fd = os.open(target, os.O_WRONLY | os.O_TRUNC | binary)
        except OSError as exc:
            raise writing_error(exc, path) from exc
        stream, raw = _stream(fd, text, path)
        with stream:
            yield stream
            stream.flush()
            raw.sync()
        return
    try:
        made = make_folders(target.parent)
    except OSError as exc:
        raise writing_error(exc, path) from exc
    tmp = target.parent / f".{target.name}.{secrets.token_hex(6)}.tmp"
    try:
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | binary, 0o666)
        except OSError as exc:
            raise writing_error(exc, path) from exc
        try:
            stream, raw = _stream(fd, text, path, PARTIAL_FILE)
            with stream:
                yield stream
                stream.flush()
                raw.sync()
            try:
                replace_file(tmp, target)
            except OSError as exc:
                raise writing_error(exc, path, PARTIAL_FILE) from exc
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
    except BaseException:
        remove_empty_folders(made)
        raise
    fsync_dir(target.parent)


def atomic_write_bytes(path: Path, payload: bytes) -> Path:
    """Write ``payload`` to ``path`` with :func:`output_stream`: a regular file (also behind a
    link) through a temporary file in the same folder and a rename; a FIFO or a character
    device in place. Returns ``path``."""
    path = Path(path)
    with output_stream(path) as f:
        f.write(payload)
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


def size_text(n: int) -> str:
    """A size in bytes as a message says it: ``16 MiB``, ``64 KiB``, else ``1,000 bytes``."""
    for unit, shift in (("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if n >= 1 << shift and n % (1 << shift) == 0:
            return f"{n >> shift} {unit}"
    return f"{n:,} bytes"


def too_large(path: Path, what: str, limit: int) -> InvalidInputError:
    """The refusal of the input ``path`` (a ``what``) for holding more than ``limit`` bytes."""
    return InvalidInputError(
        f"{what} {path} holds more than {size_text(limit)}, far more than such a file does; "
        "refused without reading it whole."
    )


def check_input_size(path: Path, what: str, limit: int) -> None:
    """Refuse, before anything is read or loaded, the input ``path`` (a ``what``) where it is a
    regular file of more than ``limit`` bytes (:func:`too_large`, the message of
    :func:`read_limited`); anything else (missing, a folder, a FIFO) is left to its reader."""
    try:
        info = os.stat(_no_nul(Path(path)))
    except OSError:
        return
    if stat.S_ISREG(info.st_mode) and info.st_size > limit:
        raise too_large(Path(path), what, limit)


def read_limited(path: Path, what: str, limit: int, regular_only: bool = False) -> bytes:
    """The bytes of the input file ``path`` (a ``what``, for the messages), at most ``limit``.

    A regular file larger than ``limit`` is refused before any of it is read; a FIFO or a
    device (a pipe of a shell's ``<(...)``, /dev/zero) is read in chunks and refused at the
    first byte beyond ``limit``, so that memory stays bounded whatever the input. With
    ``regular_only`` (saved state, which is always a regular file), anything but a regular file
    is refused without opening it for reading (a FIFO would wait for a writer).

    Raises:
        InvalidInputError: ``path`` holds more than ``limit`` bytes, or is not a regular file
            where one is required.
        OSError: ``path`` cannot be read (missing, a folder: :class:`IsADirectoryError`, no
            permission), for the caller to name as it does (:func:`reading_error`).
    """
    path = _no_nul(Path(path))
    flags = os.O_RDONLY | getattr(os, "O_BINARY", 0) | (os.O_NONBLOCK if regular_only else 0)
    fd = os.open(path, flags)
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
        regular = stat.S_ISREG(info.st_mode)
        if regular_only and not regular:
            raise InvalidInputError(f"{what} {path} is not a regular file; refused.")
        if regular and info.st_size > limit:
            raise too_large(path, what, limit)
        if regular_only:
            os.set_blocking(fd, True)
        chunks: list[bytes] = []
        size = 0
        while chunk := os.read(fd, min(_READ_CHUNK, limit + 1 - size)):
            size += len(chunk)
            if size > limit:
                raise too_large(path, what, limit)
            chunks.append(chunk)
    finally:
        os.close(fd)
    return b"".join(chunks)


class NotAJSONNumber(ValueError):
    """NaN, Infinity or a number beyond a float's range in a JSON text: Python's reader takes them
    (as ``float("nan")``, ``float("inf")``), standard JSON has no such numbers, and bodyimage never
    writes one (:func:`json_bytes`). The message says which and where (``groups.a.b[2]``)."""


class _NotFinite:
    """Where :func:`_not_finite_at` parses a number JSON does not have."""

    def __init__(self, text: str):
        self.text = text if len(text) <= 40 else text[:39] + "…"


def _constant(name: str) -> Any:
    raise NotAJSONNumber(name)


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise NotAJSONNumber(text)
    return value


def _not_finite_at(data: bytes | str) -> tuple[str, str] | None:
    """The first number JSON does not have in ``data``, and its place (``key.key[index]``)."""
    marked = json.loads(
        data,
        parse_constant=_NotFinite,
        parse_float=lambda t: float(t) if math.isfinite(float(t)) else _NotFinite(t),
    )
    todo: list[tuple[Any, str]] = [(marked, "")]  # depth first, in the text's order
    while todo:
        node, where = todo.pop()
        if isinstance(node, _NotFinite):
            return node.text, where or "the top"
        if isinstance(node, dict):
            todo += reversed([(v, f"{where}.{k}" if where else str(k)) for k, v in node.items()])
        elif isinstance(node, list):
            todo += reversed([(v, f"{where}[{i}]") for i, v in enumerate(node)])
    return None


def json_loads(data: bytes | str) -> Any:
    """``json.loads`` of a file bodyimage wrote (standard JSON): NaN, Infinity and numbers beyond
    a float's range (``1e999``) raise :class:`NotAJSONNumber`, saying where, where Python's reader
    would give a non-finite float; every other error is ``json.loads``'."""
    try:
        return json.loads(data, parse_constant=_constant, parse_float=_finite_float)
    except NotAJSONNumber as exc:
        found = _not_finite_at(data)
        token, where = found if found is not None else (str(exc), "")
        where = where if len(where) <= 120 else where[:119] + "…"
        at = f" at {where}" if where else ""
        raise NotAJSONNumber(
            f"{token}{at}, a number that is not finite (standard JSON has none, and bodyimage "
            "writes none)"
        ) from None


def read_json(path: Path, what: str, limit: int = MAX_JSON_BYTES) -> Any:
    """Parse the JSON file ``path``, of at most ``limit`` bytes (:func:`read_limited`); an
    unreadable, oversized or malformed file, or one holding a number that is not finite
    (:func:`json_loads`), raises an error naming it.

    Args:
        path: the file.
        what: what the file is, for the message (e.g. ``"targets file"``).
        limit: the most bytes read (default :data:`MAX_JSON_BYTES`).
    """
    path = _no_nul(path)
    try:
        return json_loads(read_limited(path, what, limit).decode("utf-8"))
    except OSError as exc:
        raise reading_error(exc, what, path) from exc
    except NotAJSONNumber as exc:
        raise InvalidInputError(f"{what} {path} holds {exc}.") from exc
    except UnicodeDecodeError as exc:
        raise InvalidInputError(f"{what} {path} is not UTF-8 text ({exc.reason}).") from exc
    except (json.JSONDecodeError, RecursionError) as exc:
        raise InvalidInputError(f"{what} {path} is not valid JSON: {exc}.") from exc
    except ValueError as exc:  # an integer literal longer than Python converts
        raise InvalidInputError(
            f"{what} {path} holds an integer of more than {sys.get_int_max_str_digits()} digits."
        ) from exc


def _writable_folder(folder: Path, what: str) -> None:
    """Check that ``folder`` is a folder files can be created in, or can be created: its nearest
    part that exists is a folder in which a file can be created (a probe, removed at once).
    Nothing is left: the folder is made by what writes into it."""
    existing = folder
    for part in (folder, *folder.parents):
        try:
            mode = os.stat(part).st_mode
        except FileNotFoundError:
            continue
        except NotADirectoryError as exc:
            raise InvalidInputError(
                f"cannot create {what} {folder}: a part of the path is a file, not a folder."
            ) from exc
        except OSError as exc:
            raise InvalidInputError(f"cannot create {what} {folder}: {exc.strerror}.") from exc
        if not stat.S_ISDIR(mode):
            if part == folder:
                raise InvalidInputError(f"{what} {folder} is a file, not a folder.")
            raise InvalidInputError(
                f"cannot create {what} {folder}: a part of the path is a file, not a folder."
            )
        existing = part
        break
    probe = existing / f".bodyimage-probe.{secrets.token_hex(6)}.tmp"
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    except OSError as exc:
        doing = "write into" if existing == folder else "create"
        raise InvalidInputError(f"cannot {doing} {what} {folder}: {exc.strerror}.") from exc
    probe.unlink(missing_ok=True)


def check_output_dir(path: Path, what: str = "output folder") -> Path:
    """A folder to write into (``what``, for the messages) that exists or can be created, and
    that files can be created in. Nothing is created: :func:`output_folder` does the check and
    cleans up after a failure."""
    path = _no_nul(Path(path))
    if path.exists() and not path.is_dir():
        raise InvalidInputError(f"{what} {path} is a file, not a folder.")
    _writable_folder(path, what)
    return path


@contextmanager
def output_folder(path: Path) -> Iterator[Path]:
    """The output folder ``path`` for the block that writes into it, checked first
    (:func:`check_output_dir`). It is not created here: whatever writes the first file into it
    creates it (and its parents). If the block raises (an error, Ctrl-C), the folders that did
    not exist before and still hold no file are removed again, so that a command that fails
    leaves no empty output folder behind; a folder that existed stays as it is."""
    path = check_output_dir(path)
    missing = []
    for part in (path, *path.parents):
        if os.path.isdir(part):
            break
        missing.append(part)
    try:
        yield path
    except BaseException:
        remove_empty_folders(missing)
        raise


def folder_in_use(path: Path) -> bool:
    """Whether ``path`` is a folder that holds anything (a file, a folder, a link, hidden or
    not); False for a folder that is empty or does not exist, or a path that is not a folder."""
    path = _no_nul(Path(path))
    try:
        with os.scandir(path) as entries:
            return next(entries, None) is not None
    except (FileNotFoundError, NotADirectoryError):
        return False
    except OSError as exc:
        raise InvalidInputError(f"cannot read output folder {path}: {exc.strerror}.") from exc


def existing_output(path: Path) -> Path | None:
    """The regular file that writing the output ``path`` would replace: ``path`` itself, or the
    file at the end of its link (see :func:`output_target`). None where no file would be
    replaced: a new name, a link to a file not there yet, a FIFO or a character device (written
    in place, as a shell's ``>`` would). A folder and the other outputs :func:`output_target`
    refuses raise its error."""
    target, direct = output_target(path)
    if direct or not os.path.isfile(target):
        return None
    return target


def check_output_file(path: Path, *inputs: Path) -> Path:
    """An output file that can be written: not a folder (nor anything else
    :func:`output_target` refuses), not one of ``inputs``, its folder (the folder of a link's
    target) writable, or one that can be created; a FIFO or a device writable. Nothing is
    written to ``path`` itself, nor is any folder created (:func:`output_stream` makes it)."""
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
    target, direct = output_target(path)
    if direct:  # a FIFO or a device: written in place, its folder is not written
        if not os.access(path, os.W_OK):
            raise InvalidInputError(f"cannot write output {path}: permission denied.")
        return path
    _writable_folder(target.parent if str(target.parent) else Path("."), "folder of the output")
    return path


def relative_path(path: Path, start: Path) -> str:
    """``path`` relative to the folder ``start`` (POSIX separators), for files that must not
    carry absolute paths; the bare name where no relative path exists (another drive)."""
    try:
        return Path(os.path.relpath(Path(path).resolve(), Path(start).resolve())).as_posix()
    except ValueError:
        return Path(path).name
