"""Outputs that cannot be written (issue 30, row 10): a full disk (ENOSPC), a full quota (EDQUOT),
a read-only file system (EROFS) or a permission denied (EACCES) is one line naming the output,
exit status 2, and nothing half written is left: the temporary file, the new checkpoint's folder
and the folders made for the output are removed, an earlier output or checkpoint stays as it was.

Every writer goes through ``bodyimage.io``, so the faults are injected there (``os.write``,
``os.fsync``, ``os.open``); where the test may mount a small tmpfs (as root), the real ``learn``
and ``table1`` fill a real file system."""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from bodyimage import io as bio
from bodyimage.checkpoint import read_checkpoint, write_checkpoint
from bodyimage.cli import app
from bodyimage.exceptions import BodyImageError, OutputError
from cli_helpers import failed
from selfimage_helpers import cache_dir

runner = CliRunner()
PAYLOAD = bytes(range(256)) * 1024  # 256 KiB: several writes of the buffered stream
FAILURES = {
    errno.ENOSPC: "No space left on device",
    errno.EDQUOT: "Disk quota exceeded",
    errno.EROFS: "Read-only file system",
    errno.EACCES: "Permission denied",
}


def leftovers(folder: Path) -> list[str]:
    """Temporary files anywhere below ``folder``."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*.tmp"))


class Disk:
    """A disk that takes ``room`` more bytes, then fails every write with ``code``."""

    def __init__(self, monkeypatch, code: int = errno.ENOSPC, room: int = 10_000):
        self.code, self.room = code, room
        real = os.write

        def write(fd, data):
            data = memoryview(data)
            if self.room <= 0:
                raise OSError(self.code, os.strerror(self.code))
            taken = min(len(data), self.room)
            self.room -= taken
            return real(fd, data[:taken])

        monkeypatch.setattr(os, "write", write)


def one_line(exc: BaseException) -> str:
    text = str(exc)
    assert "\n" not in text and len(text) < 400, text
    return text


# ------------------------------------------------------------------------------ the writers


@pytest.mark.parametrize("code", FAILURES, ids=[errno.errorcode[c] for c in FAILURES])
def test_a_failed_write_names_the_output_and_leaves_no_temporary_file(tmp_path, monkeypatch, code):
    out = tmp_path / "out.bin"
    out.write_bytes(b"the earlier output")
    Disk(monkeypatch, code)
    with pytest.raises(OutputError) as caught:
        bio.atomic_write_bytes(out, PAYLOAD)
    text = one_line(caught.value)
    assert str(out) in text and FAILURES[code] in text, text
    assert "removed" in text, text
    assert isinstance(caught.value, BodyImageError) and isinstance(caught.value, OSError)
    assert caught.value.errno == code
    assert out.read_bytes() == b"the earlier output"
    assert leftovers(tmp_path) == []


def test_a_failed_write_removes_the_folders_made_for_the_output(tmp_path, monkeypatch):
    out = tmp_path / "new" / "dir" / "r.json"
    Disk(monkeypatch, room=0)
    with pytest.raises(OutputError, match="No space left on device"):
        bio.atomic_write_json(out, {"x": list(range(10_000))})
    assert list(tmp_path.iterdir()) == []


def test_a_failed_fsync_is_told_as_a_failed_write(tmp_path, monkeypatch):
    """Network and some local file systems report a full disk at fsync (or close), not write."""

    def fsync(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(OutputError) as caught:
        bio.atomic_write_bytes(tmp_path / "f.bin", PAYLOAD)
    assert str(tmp_path / "f.bin") in one_line(caught.value)
    assert list(tmp_path.iterdir()) == []


def test_a_file_that_cannot_be_created_is_named(tmp_path, monkeypatch):
    real = os.open

    def refuse(path, flags, *args, **kwargs):
        if flags & os.O_CREAT:
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), path)
        return real(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", refuse)
    with pytest.raises(OutputError) as caught:
        bio.atomic_write_bytes(tmp_path / "f.bin", b"x")
    assert str(tmp_path / "f.bin") in one_line(caught.value)
    assert "Read-only file system" in str(caught.value)
    with pytest.raises(OutputError, match="Read-only file system"):
        bio.write_new_file(tmp_path / "g.bin", b"x")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("fault", ["write", "fsync"])
def test_write_new_file_removes_its_partial_file(tmp_path, monkeypatch, fault):
    path = tmp_path / "state.bin"
    if fault == "write":
        Disk(monkeypatch)
    else:

        def fsync(fd):
            raise OSError(errno.EDQUOT, os.strerror(errno.EDQUOT))

        monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(OutputError) as caught:
        bio.write_new_file(path, PAYLOAD)
    text = one_line(caught.value)
    assert str(path) in text and ("No space" in text or "quota" in text), text
    assert list(tmp_path.iterdir()) == []


def test_other_write_errors_still_name_the_output(tmp_path, monkeypatch):
    """An error that is not about room or rights (here EIO) passes as it is, with the path."""
    Disk(monkeypatch, errno.EIO, room=0)
    with pytest.raises(OSError) as caught:
        bio.atomic_write_bytes(tmp_path / "f.bin", PAYLOAD)
    assert caught.value.errno == errno.EIO and caught.value.filename == str(tmp_path / "f.bin")
    assert list(tmp_path.iterdir()) == []


# -------------------------------------------------------------------------- the checkpoint


def _files(names: dict[str, bytes]):
    def write(folder: Path) -> None:
        for name, payload in names.items():
            bio.write_new_file(folder / name, payload)

    return write


def test_a_checkpoint_that_does_not_fit_is_removed_and_the_previous_one_kept(tmp_path, monkeypatch):
    run = tmp_path / "run"
    run.mkdir()
    write_checkpoint(run, _files({"a.bin": b"first", "b.bin": b"first too"}), {"postures_seen": 1})
    Disk(monkeypatch, room=len(PAYLOAD) + 100)  # the first file fits, the second does not
    with pytest.raises(OutputError) as caught:
        write_checkpoint(run, _files({"a.bin": PAYLOAD, "b.bin": PAYLOAD}), {"postures_seen": 2})
    monkeypatch.undo()
    text = one_line(caught.value)
    assert str(run / "checkpoint") in text and "No space left on device" in text, text
    assert "partial checkpoint was removed" in text, text
    meta, contents = read_checkpoint(run)
    assert meta["postures_seen"] == 1
    assert contents == {"a.bin": b"first", "b.bin": b"first too"}
    assert len(list((run / ".checkpoints").iterdir())) == 1
    assert leftovers(run) == []


def test_a_first_checkpoint_that_does_not_fit_leaves_nothing(tmp_path, monkeypatch):
    run = tmp_path / "run"
    run.mkdir()
    Disk(monkeypatch, room=100)
    with pytest.raises(OutputError, match="partial checkpoint was removed"):
        write_checkpoint(run, _files({"a.bin": PAYLOAD}), {"postures_seen": 1})
    monkeypatch.undo()
    assert read_checkpoint(run) is None
    assert list(run.iterdir()) == []


def test_a_checkpoint_stopped_before_the_swap_is_removed(tmp_path):
    """Ctrl-C or a stop signal (a KeyboardInterrupt) while the files are written."""
    run = tmp_path / "run"
    write_checkpoint(run, _files({"a.bin": b"first"}), {"postures_seen": 1})

    def stopped(folder: Path) -> None:
        bio.write_new_file(folder / "a.bin", b"second")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_checkpoint(run, stopped, {"postures_seen": 2})
    assert read_checkpoint(run) == ({"postures_seen": 1}, {"a.bin": b"first"})
    assert len(list((run / ".checkpoints").iterdir())) == 1
    assert leftovers(run) == []


def test_a_stop_right_after_the_swap_keeps_the_new_checkpoint(tmp_path, monkeypatch):
    run = tmp_path / "run"
    write_checkpoint(run, _files({"a.bin": b"first"}), {"postures_seen": 1})
    real = os.replace

    def replace_then_stop(src, dst):
        real(src, dst)
        if Path(dst) == run / "checkpoint":
            raise KeyboardInterrupt  # the signal came just after the swap

    monkeypatch.setattr(os, "replace", replace_then_stop)
    with pytest.raises(KeyboardInterrupt):
        write_checkpoint(run, _files({"a.bin": b"second"}), {"postures_seen": 2})
    monkeypatch.undo()
    assert read_checkpoint(run) == ({"postures_seen": 2}, {"a.bin": b"second"})


def test_the_command_says_the_error_in_one_line_naming_the_output(tmp_path, monkeypatch):
    out = tmp_path / "t1.json"
    Disk(monkeypatch, room=0)
    line = failed(runner.invoke(app, ["table1", "-o", str(out)]), str(out), "No space left")
    assert line.startswith("error: cannot write")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ a real full file system


@pytest.fixture()
def small_disk(tmp_path):
    """A tmpfs of 900 KiB at ``tmp_path / "disk"`` (root only; skipped where mounting is not
    allowed, as in most containers)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.name != "posix" or os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root and mount(8)")
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=900k", "tmpfs", str(disk)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def _command(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    env.pop("BODYIMAGE_DEBUG", None)
    return subprocess.run(
        [sys.executable, "-m", "bodyimage", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )


def _used(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file() and not p.is_symlink())


def test_learn_on_a_full_file_system(small_disk, tmp_path, request):
    """Two rounds: the first checkpoint fits (~0.5 MB), the second does not. The command ends
    with one line naming the checkpoint, the partial checkpoint is gone (the disk is no longer
    full) and the first is intact."""
    out = small_disk / "run"
    cache = cache_dir(request)
    done = _command(
        "learn", "--postures", "4", "--per-round", "2", "-o", str(out), "--cache", str(cache),
        cwd=tmp_path,
    )  # fmt: skip
    lines = [x for x in done.stderr.splitlines() if x.strip()]
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert lines[-1].startswith("error: cannot write"), lines
    assert str(out) in lines[-1] and "No space left on device" in lines[-1], lines[-1]
    assert leftovers(small_disk) == []
    meta, _ = read_checkpoint(out)
    assert meta["postures_seen"] == 2
    assert len(list((out / ".checkpoints").iterdir())) == 1
    free = os.statvfs(small_disk)
    assert free.f_bavail * free.f_frsize > 100_000, "the partial checkpoint still fills the disk"
    assert _used(small_disk) < 900 * 1024


def fill(disk: Path) -> None:
    """Fill ``disk`` to its last byte."""
    with open(disk / "filler", "wb", buffering=0) as f:
        try:
            while True:
                f.write(b"\0" * 4096)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC


def test_table1_on_a_full_file_system(small_disk, tmp_path):
    fill(small_disk)
    out = small_disk / "new" / "t1.json"
    done = _command("table1", "-o", str(out), cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    line = [x for x in done.stderr.splitlines() if x.strip()][-1]
    assert str(out) in line and "No space left on device" in line, line
    assert sorted(p.name for p in small_disk.iterdir()) == ["filler"]
    assert json.dumps(leftovers(small_disk)) == "[]"


def test_folders_made_before_a_part_that_cannot_be_made_are_removed(tmp_path, monkeypatch):
    from pathlib import Path as RealPath

    real = RealPath.mkdir

    def mkdir(self, *args, **kwargs):
        if self.name == "c":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(RealPath, "mkdir", mkdir)
    with pytest.raises(OutputError, match="No space left on device"):
        bio.atomic_write_bytes(tmp_path / "a" / "b" / "c" / "f.bin", b"x")
    assert list(tmp_path.iterdir()) == []
