"""Shared helpers of the fuzzing and hostile-input tests (issue 30): what every refusal must be,
the temporary files that must not be left, the long work of the commands replaced by a stub,
special files (FIFOs, device nodes) and a subprocess watched for its memory."""

from __future__ import annotations

import importlib
import os
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import typer
import typer.main
import typer.testing

from bodyimage.cli import app

#: The longest error line a fuzzed input may give (temporary paths included).
MAX_LINE = 500


def outcome(result) -> str | None:
    """The one error line of a refused command (exit status 2), None if it succeeded (0);
    anything else (a traceback, another status, several lines, "unexpected") fails."""
    assert result.exit_code in (0, 2), (result.exit_code, result.output, result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    assert "Traceback" not in result.output
    if result.exit_code == 0:
        return None
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    line = lines[0]
    assert line.startswith("error: "), line
    assert not line.startswith("error: unexpected"), line  # an error the CLI did not foresee
    assert len(line) < MAX_LINE, (len(line), line)
    return line


def temporaries(*folders: Path) -> list[Path]:
    """The temporary files of the project's writers left in ``folders`` (recursively): an atomic
    write's ``.NAME.HEX.tmp``, a folder's probe ``.bodyimage-probe.HEX.tmp``, a checkpoint's
    ``.checkpoint.HEX.tmp`` link, a video's ``.NAME.partial.mp4``."""
    found = []
    for folder in folders:
        for root, dirs, files in os.walk(folder):
            for name in dirs + files:
                if name.endswith(".tmp") or name.endswith(".partial.mp4"):
                    found.append(Path(root) / name)
    return found


# ---------------------------------------------------------------------- the long work stubbed


def _reached(*args, **kwargs):
    """Stand-in for a command's long work: the command line passed every check."""
    raise typer.Exit(0)


class _ReachedRun:
    def __init__(self, *args, **kwargs):
        raise typer.Exit(0)


#: The long work behind the commands (module, name): replaced by :func:`stub_long_work`.
LONG_WORK = (
    ("bodyimage.experiments.learning", "LearningRun"),
    ("bodyimage.experiments.demo", "steer_and_record"),
    ("bodyimage.experiments.demo", "run_demo"),
    ("bodyimage.experiments.reaching", "reach_and_record"),
    ("bodyimage.selfimage.pretrain", "pretrain"),
    ("bodyimage.posture.table1", "table1"),
    ("bodyimage.report.render", "render_camera"),
    ("bodyimage.experiments.sweep", "run_sweep"),
)


def stub_long_work(mp: pytest.MonkeyPatch, **stubs) -> None:
    """Replace the long work of every command (:data:`LONG_WORK`) by a stub that exits 0 once
    the command line has been checked (``stubs``: other stand-ins by name), and build the click
    command once (typer rebuilds it at every invocation, ~40 ms)."""
    for module, name in LONG_WORK:
        stub = stubs.get(name, _ReachedRun if name == "LearningRun" else _reached)
        mp.setattr(importlib.import_module(module), name, stub)
    fast_invocations(mp)


def fast_invocations(mp: pytest.MonkeyPatch) -> None:
    """Build the click command of ``bodyimage`` once for every ``CliRunner.invoke``."""
    command = typer.main.get_command(app)
    mp.setattr(typer.testing, "_get_command", lambda _app: command)


def ram_folder(tmp_path_factory, prefix: str) -> Path:
    """A new folder on a RAM file system where there is one (every write is fsynced, which costs
    ~4 ms on disk), else one of pytest's."""
    import tempfile

    shm = Path("/dev/shm")
    if shm.is_dir() and os.access(shm, os.W_OK):
        return Path(tempfile.mkdtemp(prefix=prefix, dir=shm))
    return tmp_path_factory.mktemp(prefix)


# ---------------------------------------------------------------------- special files


def kind(path: Path) -> str:
    """What ``path`` itself is (a link is not followed): LNK, FIFO, CHR, BLK, SOCK, DIR, REG."""
    mode = os.lstat(path).st_mode
    for name in ("LNK", "FIFO", "CHR", "BLK", "SOCK", "DIR", "REG"):
        if getattr(stat, f"S_IS{name}")(mode):
            return name
    return "other"


def char_device(path: Path, minor: int = 3) -> Path:
    """A character device node of memory device ``minor`` (3: null, 7: full) at ``path`` (never
    the real /dev/null), or a skip where nodes cannot be made or used there."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, minor))
    except PermissionError:
        pytest.skip("making a device node needs root (CAP_MKNOD)")
    try:
        os.close(os.open(path, os.O_WRONLY))
    except PermissionError:
        os.unlink(path)
        pytest.skip("the file system of the test folder does not allow device nodes (nodev)")
    return path


class FifoReader:
    """Reads a FIFO in a thread. The read end is opened (non-blocking) before the writer comes,
    so the writer's open does not wait, and a test of a writer that never opens it ends too."""

    def __init__(self, path: Path):
        self.fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        self.chunks: list[bytes] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._drain, daemon=True)
        self.thread.start()

    def _drain(self) -> None:
        while True:
            finished = self.stop.is_set()
            try:
                data = os.read(self.fd, 1 << 16)
            except BlockingIOError:
                data = b""
            if data:
                self.chunks.append(data)
            elif finished:
                return
            else:
                time.sleep(0.005)

    def received(self) -> bytes:
        """Everything written so far (call once the writer has closed the FIFO)."""
        self.stop.set()
        self.thread.join(10)
        os.close(self.fd)
        return b"".join(self.chunks)


# ---------------------------------------------------------------------- memory of a subprocess


class Zeros:
    """Writes zero bytes (or ``prefix`` and then ``fill`` bytes, up to ``limit`` bytes in all)
    into a file descriptor from a thread, without blocking, until the reader is gone or
    :meth:`stop` is called. ``open_fd`` is retried until it succeeds (a FIFO's write end opens
    only once a reader has it open)."""

    def __init__(self, open_fd, prefix: bytes = b"", fill: bytes = b"\0", limit: int | None = None):
        self.open_fd = open_fd
        self.prefix, self.fill, self.limit = prefix, fill, limit
        self.written = 0
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        fd = None
        while fd is None and not self._stop.is_set():
            try:
                fd = self.open_fd()
            except OSError:  # ENXIO: no reader yet
                time.sleep(0.01)
        if fd is None:
            return
        chunk = self.fill * (1 << 16)
        pending = self.prefix
        try:
            while not self._stop.is_set():
                if self.limit is not None and self.written >= self.limit:
                    break
                data = pending or chunk
                try:
                    n = os.write(fd, data)
                except BlockingIOError:
                    time.sleep(0.001)
                    continue
                self.written += n
                pending = data[n:] if pending else b""
        except OSError:  # EPIPE: the reader closed its end
            pass
        finally:
            os.close(fd)

    def stop(self) -> None:
        self._stop.set()
        self.thread.join(10)


#: Runs a command as its own child and reports the child's pid, then its peak resident memory
#: (``wait4``), into the file ``argv[1]``; exits with the child's status. The command is forked
#: from this small process: forked (or vforked, as subprocess does) from the test process, its
#: peak would count the test process's memory (the kernel keeps the largest of a process's
#: images across exec), hundreds of MB once torch is loaded.
_LAUNCHER = """
import os, sys
report = sys.argv[1]
pid = os.fork()
if pid == 0:
    os.execv(sys.argv[2], sys.argv[2:])
with open(report, "w") as f:
    f.write(f"{pid}\\n")
_, status, usage = os.wait4(pid, 0)
with open(report, "a") as f:
    f.write(f"{usage.ru_maxrss}\\n")
code = os.waitstatus_to_exitcode(status)
sys.exit(code if code >= 0 else 128 - code)
"""


def run_watched(argv, cwd: Path, stdin=None, timeout: float = 60.0, rss_limit: int = 1 << 30):
    """``python -m bodyimage *argv`` in a subprocess, killed after ``timeout`` s or once its
    resident memory passes ``rss_limit`` bytes; (exit status, stderr, peak resident bytes, why it
    was killed or None). ``stdin``: a callable given the process, started once it runs. The
    command runs as the child of a small launcher (:data:`_LAUNCHER`), so that its peak is its
    own; killed, its status is the signal's (negative)."""
    err_path = cwd / "stderr.txt"
    report = cwd / "rusage.txt"
    report.unlink(missing_ok=True)
    command = [sys.executable, "-m", "bodyimage", *argv]
    with err_path.open("wb") as err:
        proc = subprocess.Popen(
            [sys.executable, "-c", _LAUNCHER, str(report), *command],
            cwd=cwd,
            stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=err,
            env={**os.environ, "MUJOCO_GL": "egl"},
        )
    feeder = stdin(proc) if stdin else None
    deadline, killed, child = time.monotonic() + timeout, None, None
    try:
        while proc.poll() is None:
            if child is None:
                child = _child_pid(report)
            rss = _resident(child) if child is not None else 0
            if killed is None and rss > rss_limit:
                killed = f"resident memory {rss >> 20} MiB"
            elif killed is None and time.monotonic() > deadline:
                killed = f"still running after {timeout} s"
            if killed is not None and child is not None:
                try:
                    os.kill(child, 9)
                except ProcessLookupError:
                    pass
            time.sleep(0.02)
    finally:
        if feeder is not None:
            feeder.stop()
        if proc.stdin is not None:
            try:
                proc.stdin.close()
            except OSError:
                pass
    lines = report.read_text().split() if report.exists() else []
    peak = int(lines[1]) * 1024 if len(lines) > 1 else 0
    status = proc.returncode if proc.returncode < 128 else -(proc.returncode - 128)
    return status, err_path.read_text(errors="replace"), peak, killed


def _child_pid(report: Path) -> int | None:
    try:
        text = report.read_text()
    except OSError:
        return None
    return int(text.split()[0]) if text.endswith("\n") and text.split() else None


def _resident(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0
