"""Rerun recordings (``.rrd``): a recording stream written atomically to a file, and the viewer
that opens one (docs/architecture.md, "Recordings"; the entity paths: docs/formats.md,
"Recordings").

Rerun is an optional dependency (``pip install 'bodyimage[rerun]'``): nothing here imports it
until a recording is made or viewed, so runs without ``--record`` never load it.
"""

from __future__ import annotations

import os
import secrets
import subprocess
import sys
import uuid
from pathlib import Path
from types import ModuleType

from bodyimage.exceptions import InvalidInputError
from bodyimage.io import (
    PARTIAL_FILE,
    fsync_dir,
    make_folders,
    output_target,
    remove_empty_folders,
    replace_file,
    writing_error,
)

#: How to install what ``--record`` needs.
RERUN_INSTALL = "pip install 'bodyimage[rerun]'"
#: The recordings' application id (what the viewer groups them by).
APPLICATION_ID = "bodyimage"
#: The one timeline of a recording: the simulator's clock (the robot's time), s.
TIMELINE = "sim_time"


def rerun_module() -> ModuleType:
    """The Rerun SDK (``rerun``), imported now; a clear error where it is not installed."""
    try:
        import rerun
    except ImportError as exc:
        raise InvalidInputError(
            f"recordings need the Rerun SDK, which is not installed: {RERUN_INSTALL}"
        ) from exc
    return rerun


def check_recording_path(path: Path) -> Path:
    """A path that a recording can be written to: a regular file or a new name ending in
    ``.rrd`` whose folder can be written (nothing is created); refused by name otherwise."""
    from bodyimage.io import check_output_file

    path = Path(path)
    if path.suffix != ".rrd":
        raise InvalidInputError(f"recording {path}: the file name must end in .rrd.")
    check_output_file(path)
    if output_target(path)[1]:
        raise InvalidInputError(f"recording {path} is not a regular file; give a file name.")
    return path


class RecordingFile:
    """A Rerun recording stream whose data end up in ``path`` (a context manager).

    The stream writes to a temporary file beside ``path``; when the block ends without an
    error it is flushed, fsynced and renamed onto ``path``; when the block raises, the
    temporary file is removed (an old recording at ``path`` stays), so a failed run leaves no
    half recording under the final name. ``stream`` is the ``rerun.RecordingStream`` (its one
    timeline :data:`TIMELINE`; Rerun's wall-clock ``log_time`` is off).

    Args:
        path: the ``.rrd`` file.
        name: the recording's name in the viewer.
    """

    def __init__(self, path: str | Path, name: str = "bodyimage"):
        self.path = Path(path)
        self.name = name
        self.stream = None
        #: Called, in order, when the block ends without an error, before the file is closed
        #: (a recorder sends what it kept).
        self.on_close: list = []
        self._tmp: Path | None = None
        self._made: list[Path] = []

    def __enter__(self) -> RecordingFile:
        rr = rerun_module()
        target, direct = output_target(self.path)
        if direct:
            raise InvalidInputError(f"recording {self.path} is not a regular file.")
        try:
            self._made = make_folders(target.parent)
        except OSError as exc:
            raise writing_error(exc, self.path) from exc
        self._target = target
        self._tmp = target.parent / f".{target.name}.{secrets.token_hex(6)}.tmp"
        stream = rr.RecordingStream(
            APPLICATION_ID, recording_id=uuid.uuid4(), send_properties=False
        )
        stream.set_log_time_enabled(False)
        stream.save(self._tmp)
        stream.send_recording_name(self.name)
        self.stream = stream
        return self

    def set_time(self, seconds: float) -> None:
        """Log what follows at simulator time ``seconds`` (s)."""
        self.stream.set_time(TIMELINE, duration=float(seconds))

    def __exit__(self, kind, exc, tb) -> None:
        stream, tmp, failed = self.stream, self._tmp, kind is not None
        self.stream = None
        try:
            try:
                for close in () if failed else self.on_close:
                    close()
            finally:
                stream.flush()
                stream.disconnect()
            if not failed:
                try:
                    with open(tmp, "rb+") as f:
                        os.fsync(f.fileno())
                    replace_file(tmp, self._target)
                except OSError as error:
                    raise writing_error(error, self.path, PARTIAL_FILE) from error
        except BaseException:
            failed = True
            raise
        finally:
            if failed:  # the run's error, or the recording's own: no half file is left
                tmp.unlink(missing_ok=True)
                remove_empty_folders(self._made)
        fsync_dir(self._target.parent)


def rerun_viewer_command(path: Path) -> list[str]:
    """The command that opens the recording ``path`` in Rerun's viewer (the ``rerun`` program
    that the Rerun SDK's package ships)."""
    rerun_module()
    return [sys.executable, "-m", "rerun_cli", str(path)]


def check_recording_file(path: str | Path) -> Path:
    """A recording to open: a regular file that begins as a Rerun recording does; refused by
    name otherwise (and where the Rerun SDK is not installed)."""
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(f"recording {path} does not exist or is not a file.")
    try:
        with open(path, "rb") as f:
            magic = f.read(3)
    except OSError as exc:
        raise InvalidInputError(f"cannot read recording {path}: {exc.strerror}.") from exc
    if magic != b"RRF":  # the .rrd files' magic bytes (RRF2 from Rerun 0.2x on)
        raise InvalidInputError(f"recording {path} is not a Rerun recording (.rrd).")
    rerun_module()
    return path


def view_recording(path: str | Path) -> int:
    """Open the recording ``path`` in Rerun's viewer and wait until it is closed; its exit
    status. The file is checked first (:func:`check_recording_file`)."""
    path = check_recording_file(path)
    return subprocess.call(rerun_viewer_command(path))
