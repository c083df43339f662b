"""The command stopped from outside (issue 30, rows 6 and 7): a reader of its standard output that
goes away ends it quietly (exit status 1, nothing on standard error, as the Python docs'
"Note on SIGPIPE" recommends); Ctrl-C (SIGINT), SIGTERM and SIGHUP end it with one line and exit
status 130, 143 and 129, and the temporary file of an output being written is removed. Each test
runs the real command in a process of its own."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from bodyimage.cli import app

pytestmark = pytest.mark.skipif(os.name != "posix", reason="POSIX signals and pipes")

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ik_targets.json"
#: Enough targets for a run of several seconds (the IK solves a few thousand a second).
MANY = 50_000


def write_targets(path: Path, count: int) -> Path:
    """``count`` reachable targets as JSON Lines (the example's first three, over and over)."""
    reachable = json.loads(EXAMPLE.read_text())["targets"][:3]
    lines = [json.dumps(t) + "\n" for t in reachable]
    path.write_text("".join(lines) * (count // 3) + "".join(lines[: count % 3]))
    return path


@pytest.fixture(scope="module")
def many_targets(tmp_path_factory) -> Path:
    return write_targets(tmp_path_factory.mktemp("targets") / "T.jsonl", MANY)


def at_default(*signums: int):
    """A ``preexec_fn`` that sets the signals ``signums`` to their default action."""

    def reset() -> None:
        for signum in signums:
            signal.signal(signum, signal.SIG_DFL)

    return reset


def start(*args: str, **popen) -> subprocess.Popen:
    """``python -m bodyimage ARGS`` in a process of its own, with SIGINT, SIGTERM and SIGHUP at
    their defaults (a shell starting a job in the background may have it ignore SIGINT)."""
    env = {**os.environ, "MUJOCO_GL": "egl"}
    env.pop("BODYIMAGE_DEBUG", None)
    return subprocess.Popen(
        [sys.executable, "-m", "bodyimage", *args],
        env=env,
        preexec_fn=at_default(signal.SIGINT, signal.SIGTERM, signal.SIGHUP),
        **popen,
    )


def no_traceback(stderr: str) -> None:
    for text in ("Traceback", "Exception ignored", "Error", "error:", "Aborted"):
        assert text not in stderr, stderr


def temporary_files(folder: Path) -> list[Path]:
    return sorted(folder.glob(".*.tmp"))


def wait_for_temporary_file(folder: Path, proc: subprocess.Popen, timeout: float = 30) -> Path:
    """The temporary file of the output, once something has been written to it."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.poll() is None, "the command ended before it wrote anything"
        found = [p for p in temporary_files(folder) if p.stat().st_size > 0]
        if found:
            return found[0]
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("no temporary output file appeared")


def test_a_reader_that_goes_away_ends_the_command_quietly(many_targets):
    proc = start(
        "ik",
        "--input",
        str(many_targets),
        "-o",
        "-",
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    head = proc.stdout.read(10)  # `| head -c 10`
    proc.stdout.close()
    _, stderr = proc.communicate(timeout=60)
    assert head == b'{"format_v'
    stderr = stderr.decode()
    no_traceback(stderr)
    assert stderr.strip() == "", stderr
    assert proc.returncode == 1


def test_a_reader_gone_before_the_first_line_ends_the_command_quietly(tmp_path):
    """The whole output fits the pipe's buffer: the error comes from the last flush."""
    few = write_targets(tmp_path / "few.jsonl", 5)
    read, write = os.pipe()
    os.close(read)  # nobody reads standard output
    try:
        proc = start("ik", "--input", str(few), "-o", "-", stdout=write, stderr=subprocess.PIPE)
    finally:
        os.close(write)
    _, stderr = proc.communicate(timeout=60)
    stderr = stderr.decode()
    no_traceback(stderr)
    assert stderr.strip() == "", stderr
    assert proc.returncode == 1


def test_a_fifo_output_whose_reader_goes_away_is_an_error_naming_it(tmp_path, many_targets):
    """Only standard output's reader may go away quietly: a FIFO given as the output is an
    output file, whose failure is an error (one line naming it, exit status 2)."""
    fifo = tmp_path / "r.jsonl"
    os.mkfifo(fifo)
    proc = start(
        "ik",
        "--input",
        str(many_targets),
        "-o",
        str(fifo),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    with open(fifo, "rb") as reader:  # the command opens it for writing meanwhile
        head = reader.read(10)
    stdout, stderr = proc.communicate(timeout=60)
    assert head == b'{"format_v'
    stderr = stderr.decode()
    for text in ("Traceback", "Exception ignored"):
        assert text not in stderr, stderr
    lines = [x for x in stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    assert str(fifo) in lines[0] and "Broken pipe" in lines[0], lines[0]
    assert proc.returncode == 2


@pytest.mark.parametrize(
    ("signum", "status", "line"),
    [
        (signal.SIGINT, 130, "interrupted"),
        (signal.SIGTERM, 143, "terminated"),
        (signal.SIGHUP, 129, "hung up"),
    ],
    ids=["SIGINT", "SIGTERM", "SIGHUP"],
)
def test_a_signal_ends_the_command_with_one_line_and_no_temporary_file(
    tmp_path, many_targets, signum, status, line
):
    out = tmp_path / "out"
    out.mkdir()
    proc = start(
        "ik",
        "--input",
        str(many_targets),
        "-o",
        str(out / "r.jsonl"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    wait_for_temporary_file(out, proc)
    started = time.monotonic()
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=30)
    assert time.monotonic() - started < 10, "the command went on after the signal"
    stderr = stderr.decode()
    no_traceback(stderr)
    assert [x for x in stderr.splitlines() if x.strip()] == [line], stderr
    assert proc.returncode == status, (proc.returncode, stderr)
    assert stdout.decode().strip() == ""
    assert list(out.iterdir()) == [], "the temporary file (or a partial output) was left"


def test_a_signal_leaves_an_existing_output_as_it_was(tmp_path, many_targets):
    out = tmp_path / "r.jsonl"
    out.write_text("the earlier result\n")
    proc = start(
        "ik",
        "--input",
        str(many_targets),
        "-o",
        str(out),
        "--overwrite",
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    wait_for_temporary_file(tmp_path, proc)
    proc.terminate()
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 143, stderr
    assert out.read_text() == "the earlier result\n"
    assert temporary_files(tmp_path) == []


def test_a_hang_up_ends_the_command_and_leaves_no_output_folder(tmp_path, many_targets):
    """SIGHUP (the terminal closed) ends it as SIGTERM does: the temporary file is removed, and
    so is the folder made for the output."""
    new = tmp_path / "new"
    proc = start(
        "ik",
        "--input",
        str(many_targets),
        "-o",
        str(new / "r.jsonl"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    wait_for_temporary_file(new, proc)
    proc.send_signal(signal.SIGHUP)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 129, stderr
    no_traceback(stderr.decode())
    assert not new.exists()


def test_a_hang_up_that_is_ignored_stays_ignored():
    """Run under ``nohup``, SIGHUP is ignored before the command starts: it is left so."""
    code = (
        "import signal; from bodyimage.cli import stop_signals\n"
        "with stop_signals():\n"
        "    print(signal.getsignal(signal.SIGHUP) == signal.SIG_IGN)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
        preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_IGN),
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True"


def test_importing_the_command_installs_no_signal_handler():
    code = (
        "import signal, bodyimage, bodyimage.cli, bodyimage.io;"
        "print(signal.getsignal(signal.SIGTERM) == signal.getsignal(signal.SIGHUP) =="
        " signal.SIG_DFL)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
        preexec_fn=at_default(signal.SIGTERM, signal.SIGHUP),
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True"


def test_a_run_in_this_process_gives_the_signal_handlers_back():
    signals = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)
    before = [signal.getsignal(s) for s in signals]
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0
    assert [signal.getsignal(s) for s in signals] == before


def test_the_help_tells_the_exit_statuses():
    result = CliRunner().invoke(app, ["--help"])
    assert result.exit_code == 0
    text = " ".join(result.stdout.split())
    for told in (
        "130 on Ctrl-C (SIGINT)",
        "143 on SIGTERM",
        "129 on SIGHUP",
        "1 when the reader of standard output",
    ):
        assert told in text, text
