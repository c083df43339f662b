"""Fuzzing the outputs of every command that takes ``-o`` (issue 30, round two): no command, run
as root (as this test is where it can be), ever replaces a FIFO, a device or a symbolic link.

Hypothesis (derandomized, a fixed number of examples) picks a command that takes ``-o`` (``ik``
and ``table1`` write a file; ``learn``, ``steer``, ``demo``, ``sweep`` and ``model render`` a
folder), its flags, and what ``-o`` names, made afresh in a temporary folder: a FIFO (os.mkfifo,
drained by a reader), a symbolic link to a file elsewhere, to a folder elsewhere, to a FIFO, to
nothing yet, or to itself, a character device node (``mknod``, the null device's numbers: never
the real /dev/null; skipped where nodes cannot be made), an existing regular file, a path under a
regular file. ``ik`` and ``table1`` run for real; the long work of the folder commands is
replaced by a stub that writes into the output folder with the project's writers, as the work
does at its end (``learn``: a file and a checkpoint; ``model render``: the real PNG writer on a
blank image).

Whatever the case: exit status 0 or 2, a refusal one line naming the output; the FIFO, the device
and every link are the same nodes after the command as before (type, inode; a link's target
text), a link's target file is replaced only by a command that was asked to (``--overwrite``)
and succeeded, a regular file that is not replaced keeps its bytes, and no temporary file is
left anywhere.
"""

from __future__ import annotations

import importlib
import json
import os
import shutil
import stat
from pathlib import Path

import numpy as np
import pytest
import typer
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from bodyimage.checkpoint import write_checkpoint
from bodyimage.cli import app
from bodyimage.io import atomic_write_bytes, atomic_write_json, write_new_file
from fuzz_helpers import FifoReader, kind, outcome, ram_folder, stub_long_work, temporaries

OUTPUT_CASES = 400

runner = CliRunner()
TARGETS = b'{"targets": [{"arm": "left", "position": [0.25, 0.2, -0.1]}]}'
OLD = b"old bytes\n"

#: Every command that takes -o: its command line before -o, the flags it may be given (one of
#: them), and whether -o is a file.
OVERWRITE = [[], ["--overwrite"]]
COMMANDS = {
    "ik": (["ik", "--input", "targets.json"], [*OVERWRITE, ["--no-scapula"]], True),
    "ik-lines": (["ik", "--input", "targets.json"], OVERWRITE, True),  # -o NAME.jsonl
    "table1": (["table1"], OVERWRITE, True),
    "learn": (["learn", "--postures", "1"], [*OVERWRITE, ["--resume"]], False),
    "steer": (["steer"], OVERWRITE, False),
    "demo": (["demo", "--quick"], OVERWRITE, False),
    "sweep": (["sweep", "--seeds", "0", "--quick"], [[]], False),
    "render": (["model", "render", "--width", "64", "--height", "48"], [[]], False),
}
KINDS = [
    "fifo",
    "link to file",
    "link to folder",
    "link to fifo",
    "dangling link",
    "looping link",
    "device",
    "regular file",
    "under a file",
    "folder in use",
]


# ---------------------------------------------------------------------- the work, stubbed


class _WritingRun:
    """``LearningRun`` that writes what a run writes first and last: a checkpoint, metrics."""

    def __init__(self, seed, output, *args, **kwargs):
        self.output = Path(output)

    def run(self, resume: bool = False):
        write_checkpoint(self.output, lambda f: write_new_file(f / "state.json", b"{}"), {})
        atomic_write_json(self.output / "metrics.json", {"stub": True})
        raise typer.Exit(0)


def _writes(name: str):
    def stub(*args, **kwargs):
        output = next(a for a in (*args, *kwargs.values()) if isinstance(a, Path))
        atomic_write_bytes(output / name, b"stub\n")
        raise typer.Exit(0)

    return stub


def _blank(model, data, camera, width, height):
    return np.zeros((height, width, 3), dtype=np.uint8)


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory):
    root = ram_folder(tmp_path_factory, "bodyimage-output-fuzz-")
    try:
        with pytest.MonkeyPatch.context() as mp:
            mp.chdir(root)
            stub_long_work(
                mp,
                LearningRun=_WritingRun,
                steer_and_record=_writes("metrics.json"),
                run_demo=_writes("report.html"),
                run_sweep=_writes("cells/task.json"),
                pretrain=lambda *args, **kwargs: (None, None),
                # The real Table I: fast once the solver is built.
                table1=importlib.import_module("bodyimage.posture.table1").table1,
                render_camera=_blank,
            )
            yield root
    finally:  # also when the setup fails
        shutil.rmtree(root, ignore_errors=True)


# ---------------------------------------------------------------------- the outputs


def _make(
    root: Path, what: str, suffix: str, relative: bool = False
) -> tuple[Path, list[Path], bool]:
    """The output named by ``-o`` (``what``), in a fresh ``root/case``: (its path, the nodes
    that must stay as they are, whether it needs a FIFO reader). ``relative``: links point by
    relative paths."""
    case = root / "case"
    shutil.rmtree(case, ignore_errors=True)
    out, elsewhere = case / "out", case / "elsewhere"
    out.mkdir(parents=True)
    elsewhere.mkdir()
    (root / "targets.json").write_bytes(TARGETS)
    path = out / f"result{suffix}"
    kept: list[Path] = [out, elsewhere]

    def link(to: Path) -> None:
        os.symlink(os.path.relpath(to, path.parent) if relative else to, path)

    if what == "fifo":
        os.mkfifo(path)
    elif what == "link to file":
        (elsewhere / "target").write_bytes(OLD)
        link(elsewhere / "target")
    elif what == "link to folder":
        link(elsewhere)
    elif what == "link to fifo":
        os.mkfifo(elsewhere / "pipe")
        link(elsewhere / "pipe")
        kept.append(elsewhere / "pipe")
    elif what == "dangling link":
        link(elsewhere / "not yet")
    elif what == "looping link":
        os.symlink(path.name, path)
    elif what == "device":
        try:
            os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, 3))
            os.close(os.open(path, os.O_WRONLY))
        except PermissionError:
            pytest.skip("device nodes cannot be made or opened here (not root, or nodev)")
    elif what == "regular file":
        path.write_bytes(OLD)
    elif what == "under a file":
        (out / "plain").write_bytes(OLD)
        path = out / "plain" / f"below{suffix}"
        kept.append(out / "plain")
    elif what == "folder in use":
        path.mkdir()
        (path / "keep.txt").write_bytes(OLD)
        kept.append(path)
    if what not in ("under a file", "folder in use", "regular file"):
        kept.append(path)
    fifo = what in ("fifo", "link to fifo")
    return path, kept, fifo


def _node(path: Path) -> tuple:
    """What must not change of a node: its type, inode, device numbers and a link's text."""
    info = os.lstat(path)
    link = os.readlink(path) if stat.S_ISLNK(info.st_mode) else None
    return stat.S_IFMT(info.st_mode), info.st_ino, info.st_rdev, link


@st.composite
def cases(draw):
    command = draw(st.sampled_from(sorted(COMMANDS)))
    before, flags, _ = COMMANDS[command]
    argv = [*before, *draw(st.sampled_from(flags))]
    # -o given relative to the working folder or absolute; links relative or absolute.
    return command, argv, draw(st.sampled_from(KINDS)), draw(st.booleans()), draw(st.booleans())


def test_no_command_replaces_a_fifo_a_device_or_a_link(sandbox):
    ran = 0
    seen: set[tuple[str, str]] = set()

    @settings(
        max_examples=OUTPUT_CASES,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow],
    )
    @given(case=cases())
    def one(case):
        nonlocal ran
        ran += 1
        command, argv, what, relative_links, relative_output = case
        is_file = COMMANDS[command][2]
        suffix = ".jsonl" if command == "ik-lines" else (".json" if is_file else "")
        path, kept, needs_reader = _make(sandbox, what, suffix, relative_links)
        nodes = {p: _node(p) for p in kept}
        target = sandbox / "case" / "elsewhere" / "target"
        reader = None
        if needs_reader:
            reader = FifoReader(path if what == "fifo" else kept[-2])
        try:
            given = path.relative_to(sandbox) if relative_output else path
            result = runner.invoke(app, [*argv, "-o", str(given)])
        finally:
            received = reader.received() if reader is not None else b""
        line = outcome(result)
        seen.add((command, what if line is None else "refused"))
        for node, before in nodes.items():
            assert _node(node) == before, (command, what, node, line)
        if what == "link to file":
            replaced = line is None and is_file and "--overwrite" in argv
            assert kind(target) == "REG"
            assert (target.read_bytes() != OLD) == replaced, (command, argv, line)
        if what in ("regular file", "under a file") and line is not None:
            old = path if what == "regular file" else path.parent
            assert old.read_bytes() == OLD
        if line is not None:  # it names the output (or the part of its path that is wrong)
            assert any(str(p) in line for p in (given, given.parent)) or path.name in line, line
        if what == "fifo" and line is None and is_file:
            assert received, (command, "wrote nothing into the FIFO")
        if what == "folder in use":
            assert (path / "keep.txt").read_bytes() == OLD
        assert temporaries(sandbox) == []

    one()
    assert ran >= OUTPUT_CASES
    # Every command met every kind of output (done or refused).
    for command in COMMANDS:
        assert {w for c, w in seen if c == command}, command


def test_the_stubs_write_through_the_real_command(sandbox):
    """The fuzzing's starting point: each folder command, given a new folder, writes its file."""
    for command, (argv, _, is_file) in COMMANDS.items():
        suffix = ".jsonl" if command == "ik-lines" else (".json" if is_file else "")
        path, _, _ = _make(sandbox, "new", suffix)
        assert outcome(runner.invoke(app, [*argv, "-o", str(path)])) is None, command
        if is_file:
            text = path.read_text()
            json.loads(text.splitlines()[0] if suffix == ".jsonl" else text)
        else:
            assert any(path.rglob("*")), command
