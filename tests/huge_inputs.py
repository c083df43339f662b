"""Inputs of 1 GB of each kind a command reads, for the memory test (tests/test_huge_inputs.py)
and its benchmark (benchmarks/huge_inputs.py): each is a sparse file (a valid-looking start,
then NUL bytes up to 1 GiB: no disk is spent on it) or a FIFO fed a valid-looking start and then
spaces, up to 1 GiB, by a thread; the command runs in a subprocess watched for its peak memory
(:func:`fuzz_helpers.run_watched`) and must refuse it in one line naming it.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from fuzz_helpers import Zeros, run_watched

GIB = 1 << 30


@dataclass
class Huge:
    """One huge input: how a command is run on it and what its refusal says."""

    name: str
    argv: list[str]
    expected: list[str]
    #: The FIFO to feed (None: a regular, sparse file) and what it is fed first.
    fifo: Path | None = None
    prefix: bytes = b""
    #: The same command refused on a small input of the same kind: what it costs anyway.
    baseline: list[str] = field(default_factory=list)


def _sparse(path: Path, prefix: bytes, size: int = GIB) -> Path:
    with path.open("wb") as f:
        f.write(prefix)
        f.truncate(size)
    return path


def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def huge_inputs(work: Path, learning: Path, cache: Path) -> dict[str, Huge]:
    """Every huge input, made in the empty folder ``work``; ``learning``: a learning folder
    with its checkpoint (conftest.smallest_learning_run), copied; ``cache``: its pretraining
    cache."""
    out = str(work / "r.json")
    small = work / "small"
    small.mkdir()
    (small / "t.json").write_text("[]")
    (small / "t.jsonl").write_text("[]\n")
    (small / "robot.toml").write_text("name = 1\n")
    ik = ["ik", "-o", out, "--input"]
    cases = [
        Huge(
            "ik JSON, 1 GiB file",
            [*ik, str(_sparse(work / "huge.json", b'{"targets": ['))],
            ["huge.json", "64 MiB"],
            baseline=[*ik, str(small / "t.json")],
        ),
        Huge(
            "ik JSON, 1 GiB stream",
            [*ik, str(_fifo(work / "stream.json"))],
            ["stream.json", "64 MiB"],
            fifo=work / "stream.json",
            prefix=b'{"targets": [',
            baseline=[*ik, str(small / "t.json")],
        ),
        Huge(
            "ik JSON Lines, 1 GiB file",
            [*ik, str(_sparse(work / "huge.jsonl", b'{"arm": "left", "position": ['))],
            ["huge.jsonl", "line 1"],
            baseline=[*ik, str(small / "t.jsonl")],
        ),
        Huge(
            "ik JSON Lines, 1 GiB stream",
            [*ik, str(_fifo(work / "stream.jsonl"))],
            ["stream.jsonl", "line 1"],
            fifo=work / "stream.jsonl",
            prefix=b'{"arm": "left", "position": [',
            baseline=[*ik, str(small / "t.jsonl")],
        ),
        Huge(
            "robot TOML, 1 GiB file",
            ["--robot", str(_sparse(work / "huge.toml", b'name = "huge"\n')), "model", "info"],
            ["huge.toml", "4 MiB"],
            baseline=["--robot", str(small / "robot.toml"), "model", "info"],
        ),
        Huge(
            "robot TOML, 1 GiB stream",
            ["--robot", str(_fifo(work / "stream.toml")), "model", "info"],
            ["stream.toml", "4 MiB"],
            fifo=work / "stream.toml",
            prefix=b"# a robot\n",
            baseline=["--robot", str(small / "robot.toml"), "model", "info"],
        ),
    ]
    steer = ["steer", "-o", str(work / "steer"), "--body-image"]
    image = work / "image"
    image.mkdir()
    for name in ("body_image.pt", "body_image.json"):
        shutil.copy(learning / name, image / name)
    _sparse(image / "body_image.json", b'{"format": "bodyimage.body_image", "info": "')
    weights = work / "weights"
    weights.mkdir()
    shutil.copy(learning / "body_image.json", weights / "body_image.json")
    _sparse(weights / "body_image.pt", b"PK\x03\x04")
    small_image = small / "image"
    small_image.mkdir()
    (small_image / "body_image.json").write_text("[]")
    shutil.copy(learning / "body_image.pt", small_image / "body_image.pt")
    cases += [
        Huge(
            "body_image.json, 1 GiB file",
            [*steer, str(image)],
            ["body_image.json", "16 MiB"],
            baseline=[*steer, str(small_image)],
        ),
        Huge(
            "body_image.pt, 1 GiB file",
            [*steer, str(weights)],
            ["body_image.pt", "64 MiB"],
            baseline=[*steer, str(small_image)],
        ),
    ]
    learn = ["learn", "--seed", "1", "--postures", "1", "--cache", str(cache), "--resume", "-o"]
    for signed in (True, False):
        run = work / f"run-{'signed' if signed else 'unsigned'}"
        shutil.copytree(learning, run, symlinks=True)
        state = run / "checkpoint" / "learning_state.json"
        _sparse(state, b'{"counters": {"postures_seen": ')
        if signed:  # the manifest says 1 GiB, as an attacker would
            manifest = run / "checkpoint" / "manifest.json"
            meta = json.loads(manifest.read_text())
            meta["files"]["learning_state.json"] = {"bytes": GIB, "sha256": "0" * 64}
            manifest.write_text(json.dumps(meta))
        what = "manifest updated" if signed else "manifest as it was"
        cases.append(
            Huge(
                f"learning_state.json, 1 GiB file ({what})",
                [*learn, str(run)],
                ["learning_state.json", "16 MiB" if signed else "do not match its manifest"],
            )
        )
    small_run = small / "run"
    shutil.copytree(learning, small_run, symlinks=True)
    (small_run / "checkpoint" / "learning_state.json").write_text("[]")
    for case in cases[-2:]:
        case.baseline = [*learn, str(small_run)]
    return {case.name: case for case in cases}


def run_huge(case: Huge, cwd: Path, timeout: float = 120.0):
    """Run ``case`` in a subprocess (its FIFO fed meanwhile): (status, stderr, peak bytes,
    why it was killed or None). Killed past 1.5 GB: the input was read whole."""
    feeder = None
    if case.fifo is not None:
        fifo = case.fifo
        feeder = Zeros(
            lambda: os.open(fifo, os.O_WRONLY | os.O_NONBLOCK), case.prefix, b" ", limit=GIB
        )
    try:
        return run_watched(case.argv, cwd, timeout=timeout, rss_limit=3 << 29)
    finally:
        if feeder is not None:
            feeder.stop()
