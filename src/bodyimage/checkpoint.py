"""Checkpoints written as one unit: all of a run's resume state, or none of it.

A checkpoint is a folder of files and a ``manifest.json`` holding each file's size and SHA-256
and the run's identity (seed, settings). It is committed by one rename: the files are written
and fsynced into a new folder under ``.checkpoints/``, then a symbolic link ``checkpoint`` is
swapped to point at it (``os.replace``, atomic), then older folders are deleted. Killed at any
moment, the output folder holds either the previous checkpoint or the new one, never a mix. A
checkpoint that cannot be written (a full disk: :class:`~bodyimage.exceptions.OutputError`) or
that is stopped (Ctrl-C, SIGTERM) before the swap is removed again, the previous one kept.
Loading checks every file against the manifest and names the file that does not match
(docs/architecture.md, "Files and failures"); a file whose size is not the manifest's is refused
before it is read, and no file is read beyond ``io.MAX_CHECKPOINT_FILE_BYTES`` (a JSON file
beyond ``io.MAX_JSON_BYTES``).
"""

from __future__ import annotations

import hashlib
import os
import secrets
import shutil
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bodyimage.exceptions import InvalidInputError, OutputError
from bodyimage.formats import excerpt
from bodyimage.io import (
    MAX_CHECKPOINT_FILE_BYTES,
    MAX_JSON_BYTES,
    WRITE_FAILURES,
    fsync_dir,
    json_bytes,
    json_loads,
    make_folders,
    read_limited,
    remove_empty_folders,
    write_new_file,
    writing_error,
)

LINK = "checkpoint"
STORE = ".checkpoints"
MANIFEST = "manifest.json"
FORMAT = "bodyimage.checkpoint.v1"


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def write_checkpoint(
    folder: str | Path, write: Callable[[Path], None], meta: dict[str, Any]
) -> Path:
    """Commit a new checkpoint of the run in ``folder``.

    Args:
        folder: the run's output folder.
        write: writes the checkpoint's files into the (new, empty) folder it is given.
        meta: JSON-able identity and counters of the run, stored in the manifest.

    Returns:
        The committed checkpoint's folder.
    """
    folder = Path(folder)
    store = folder / STORE
    link = folder / LINK
    name = f"{meta.get('postures_seen', 0):08d}-{secrets.token_hex(4)}"
    new = store / name
    tmp = folder / f".{LINK}.{secrets.token_hex(4)}.tmp"
    made: list[Path] = []
    previous = os.path.lexists(link)
    try:
        made = make_folders(store)
        if link.is_dir() and not link.is_symlink():  # a copy that followed the link: adopt it
            os.replace(link, store / f"adopted-{secrets.token_hex(4)}")
        new.mkdir()
        write(new)
        files = {}
        for path in sorted(new.iterdir()):
            data = path.read_bytes()
            files[path.name] = {"bytes": len(data), "sha256": _sha256(data)}
        manifest = json_bytes({"format": FORMAT, "meta": meta, "files": files})
        write_new_file(new / MANIFEST, manifest)
        fsync_dir(new)
        fsync_dir(store)
        os.symlink(os.path.join(STORE, name), tmp)
        os.replace(tmp, link)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if _committed(link, name):  # stopped after the swap: the new checkpoint is the one
            raise
        if isinstance(exc, OSError | KeyboardInterrupt):
            # A write that failed (a full disk is freed again), Ctrl-C or a stop signal: the
            # uncommitted folder goes; the link still points at the previous checkpoint. Killed
            # outright (or by a bug), the folder stays until the next commit removes it.
            shutil.rmtree(new, ignore_errors=True)
            remove_empty_folders(made)
        if isinstance(exc, OSError) and exc.errno in WRITE_FAILURES:
            removed = "the partial checkpoint was removed" + (
                ", the previous one is kept" if previous else ""
            )
            raise writing_error(_cause(exc), link, removed) from exc
        raise
    fsync_dir(folder)
    for old in store.iterdir():
        if old.name != name:
            shutil.rmtree(old, ignore_errors=True)
    return new


def _committed(link: Path, name: str) -> bool:
    """Whether ``link`` points at the checkpoint folder ``name`` (the swap was done)."""
    try:
        return os.readlink(link) == os.path.join(STORE, name)
    except OSError:
        return False


def _cause(exc: OSError) -> OSError:
    """The system's error behind ``exc``: an :class:`OutputError` names the file of the
    checkpoint it failed on, where the checkpoint's error names the checkpoint."""
    return OSError(exc.errno, exc.strerror, exc.filename) if isinstance(exc, OutputError) else exc


def has_checkpoint(folder: str | Path) -> bool:
    """Whether ``folder`` holds a checkpoint to resume (its ``checkpoint`` entry, even a broken
    one: :func:`read_checkpoint` names what is wrong with it)."""
    return os.path.lexists(Path(folder) / LINK)


def read_checkpoint(folder: str | Path) -> tuple[dict[str, Any], dict[str, bytes]] | None:
    """The committed checkpoint of ``folder``: (meta, {file name: contents}); None if none.

    Raises:
        InvalidInputError: naming the file, if the manifest is unreadable or a file is missing
            or does not match it.
    """
    link = Path(folder) / LINK
    if not link.exists():
        if link.is_symlink():
            raise InvalidInputError(f"checkpoint {link} points at a folder that does not exist.")
        return None
    manifest_path = link / MANIFEST
    try:
        manifest = json_loads(
            read_limited(manifest_path, "checkpoint manifest", MAX_JSON_BYTES, regular_only=True)
        )
    except FileNotFoundError as exc:
        raise InvalidInputError(f"checkpoint manifest {manifest_path} is missing.") from exc
    except (OSError, ValueError) as exc:  # an InvalidInputError too: it says what it is
        if isinstance(exc, InvalidInputError):
            raise
        raise InvalidInputError(f"checkpoint manifest {manifest_path} is damaged: {exc}") from exc
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise InvalidInputError(f"{manifest_path} is not a checkpoint manifest ({FORMAT}).")
    problem = _manifest_problem(manifest)
    if problem:
        raise InvalidInputError(f"checkpoint manifest {manifest_path} is damaged: {problem}.")
    contents = {}
    for name, entry in manifest["files"].items():
        path = link / name
        size = _size(path)
        if size is not None and size != entry.get("bytes"):  # refused before it is read
            raise _damaged(path, size, entry)
        # A JSON file is parsed whole (Python's objects take ~10 times its size): its own bound.
        limit = MAX_JSON_BYTES if name.endswith(".json") else MAX_CHECKPOINT_FILE_BYTES
        try:
            data = read_limited(path, "checkpoint file", limit, regular_only=True)
        except OSError as exc:
            raise InvalidInputError(f"checkpoint file {path}: {exc.strerror}.") from exc
        if len(data) != entry.get("bytes") or _sha256(data) != entry.get("sha256"):
            raise _damaged(path, len(data), entry)
        contents[name] = data
    return manifest["meta"], contents


def _manifest_problem(manifest: dict[str, Any]) -> str | None:
    """What makes a manifest's ``meta`` and ``files`` unusable (None: nothing): the meta is an
    object; the files an object of plain file names (no folder, nothing outside the checkpoint)
    and each ``{"bytes": size, "sha256": hex}``."""
    meta, files = manifest.get("meta"), manifest.get("files")
    if not isinstance(meta, dict):
        return f"meta is {excerpt(meta)}, not an object"
    if not isinstance(files, dict):
        return f"files is {excerpt(files)}, not an object"
    for name, entry in files.items():
        if not name or name in (".", "..") or "/" in name or "\\" in name or "\x00" in name:
            return f"the file name {excerpt(name)} is not the name of a file in the checkpoint"
        size = entry.get("bytes") if isinstance(entry, dict) else None
        sha = entry.get("sha256") if isinstance(entry, dict) else None
        sized = isinstance(size, int) and not isinstance(size, bool) and size >= 0
        if not (sized and isinstance(sha, str)):
            return f"the entry of {excerpt(name)} is {excerpt(entry)}, not its size and SHA-256"
    return None


def _size(path: Path) -> int | None:
    """The size of the regular file ``path``, None for anything else (its reader refuses it)."""
    try:
        info = os.stat(path)
    except OSError:
        return None
    return info.st_size if stat.S_ISREG(info.st_mode) else None


def _damaged(path: Path, size: int, entry: dict) -> InvalidInputError:
    return InvalidInputError(
        f"checkpoint file {path} is damaged: its {size} bytes do not match its manifest "
        f"({entry.get('bytes')} bytes, SHA-256 {str(entry.get('sha256'))[:12]}…)."
    )
