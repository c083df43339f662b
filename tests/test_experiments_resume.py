"""Exact resume: a learning run interrupted anywhere and resumed ends bit for bit like the run
that was not interrupted (docs/architecture.md, "Files and failures")."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import bodyimage.checkpoint as checkpoint
from bodyimage.exceptions import InvalidInputError
from bodyimage.experiments.learning import LearningConfig, LearningRun
from selfimage_helpers import cache_dir

#: Three rounds of one posture: a checkpoint after each.
SMALL = LearningConfig(
    postures=3,
    postures_per_round=1,
    update_every=1,
    eval_postures=1,
    settle_s=0.3,
    refinements=1,
    refine_s=0.2,
    width=640,
    height=480,
    corrupt_frames=0.5,  # the camera-fault stream and its ledger resume too
    average_window=2,  # and the trained weights beside their average
)


class Killed(Exception):
    """Stands for kill -9 at that point (nothing after it runs)."""


def files_of(folder: Path) -> dict[str, bytes]:
    """Every output file and every file of the committed checkpoint, by name."""
    out = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    out.update({f"checkpoint/{p.name}": p.read_bytes() for p in (folder / "checkpoint").iterdir()})
    return out


def kill_on_call(n: int):
    """A stand-in that raises :class:`Killed` on its ``n``-th call (and does nothing before)."""
    calls = {"n": 0}

    def hook(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == n:
            raise Killed

    return hook


@pytest.fixture(scope="module")
def reference(tmp_path_factory, request):
    out = tmp_path_factory.mktemp("reference") / "run"
    LearningRun(0, out, SMALL, cache_dir=cache_dir(request)).run()
    return out


def run_until_killed(out: Path, request, monkeypatch, where: str, resume: bool) -> None:
    """One start of the run in ``out`` (resuming or not), killed at ``where``."""
    run = LearningRun(0, out, SMALL, cache_dir=cache_dir(request))
    with monkeypatch.context() as mp:
        if where == "mid_round":  # the second posture done, its round not finished
            progress = kill_on_call(2)
            run.progress = lambda done, total, note: progress() if note.startswith("round") else 0
        elif where == "mid_checkpoint":  # the checkpoint's files written, not swapped in
            real = checkpoint.fsync_dir
            hook = kill_on_call(1)
            mp.setattr(checkpoint, "fsync_dir", lambda p: (hook(), real(p)))
        elif where == "after_checkpoint":  # the checkpoint swapped in, the outputs not written
            mp.setattr(LearningRun, "_write_outputs", kill_on_call(1))
        with pytest.raises(Killed):
            run.run(resume=resume)


def postures_in_checkpoint(out: Path) -> int:
    state = json.loads((out / "checkpoint" / "learning_state.json").read_text())
    return state["counters"]["postures_seen"]


def test_resume_is_exact_after_kills_anywhere(tmp_path, request, monkeypatch, reference):
    out = tmp_path / "run"
    run_until_killed(out, request, monkeypatch, "mid_round", resume=False)
    assert postures_in_checkpoint(out) == 1
    run_until_killed(out, request, monkeypatch, "mid_checkpoint", resume=True)
    assert postures_in_checkpoint(out) == 1  # the second checkpoint was not committed...
    assert len(list((out / ".checkpoints").iterdir())) == 2  # ...though all of it was written
    run_until_killed(out, request, monkeypatch, "after_checkpoint", resume=True)
    assert postures_in_checkpoint(out) == 2
    LearningRun(0, out, SMALL, cache_dir=cache_dir(request)).run(resume=True)
    want, got = files_of(reference), files_of(out)
    assert sorted(got) == sorted(want)
    assert [name for name in want if got[name] != want[name]] == []
    assert len(list((out / ".checkpoints").iterdir())) == 1
    assert [p for p in out.rglob("*.tmp")] == []


def test_a_damaged_checkpoint_is_refused_naming_the_file(tmp_path, request, reference):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(reference, out, symlinks=True)
    for name in ("teacher_data.npz", "learning_state.json", "optimizer.pt", "manifest.json"):
        target = out / "checkpoint" / name
        saved = target.read_bytes()
        target.write_bytes(saved[: len(saved) // 2])  # truncated
        with pytest.raises(InvalidInputError, match=f"checkpoint.*{name}.*damaged"):
            LearningRun(0, out, SMALL, cache_dir=cache_dir(request)).run(resume=True)
        target.write_bytes(saved)
