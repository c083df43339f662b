"""Checkpoints written as one unit: all of a run's resume state, or none of it.

A checkpoint is a folder of files and a ``manifest.json`` holding each file's size and SHA-256
and the run's identity (seed, settings). It is committed by one rename: the files are written
and fsynced into a new folder under ``.checkpoints/``, then a symbolic link ``checkpoint`` is
swapped to point at it (``os.replace``, atomic), then older folders are deleted. Killed at any
moment, the output folder holds either the previous checkpoint or the new one, never a mix. A
checkpoint that cannot be written (a full disk: :class:`~bodyimage.exceptions.OutputError`) or
that is stopped (Ctrl-C, SIGTERM) before the swap is removed again, the previous one kept.
Loading checks every file against the manifest and names the file that does not match
(docs/architecture.md, "Files and failures").
"""

from __future__ import annotations

import hashlib
import json
import os
import secrets
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bodyimage.exceptions import InvalidInputError, OutputError
from bodyimage.io import (
    WRITE_FAILURES,
    fsync_dir,
    json_bytes,
    make_folders,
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
        manifest = json.loads(manifest_path.read_bytes())
    except FileNotFoundError as exc:
        raise InvalidInputError(f"checkpoint manifest {manifest_path} is missing.") from exc
    except (OSError, ValueError) as exc:
        raise InvalidInputError(f"checkpoint manifest {manifest_path} is damaged: {exc}") from exc
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise InvalidInputError(f"{manifest_path} is not a checkpoint manifest ({FORMAT}).")
    contents = {}
    for name, entry in manifest.get("files", {}).items():
        path = link / name
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise InvalidInputError(f"checkpoint file {path}: {exc.strerror}.") from exc
        if len(data) != entry.get("bytes") or _sha256(data) != entry.get("sha256"):
            raise InvalidInputError(
                f"checkpoint file {path} is damaged: its {len(data)} bytes do not match its "
                f"manifest ({entry.get('bytes')} bytes, SHA-256 {str(entry.get('sha256'))[:12]}…)."
            )
        contents[name] = data
    return manifest.get("meta", {}), contents
