"""A command that fails leaves no empty output folder behind (issue 30, row 11): everything is
checked before anything is created (the output's folder, the robot, the targets, the backend,
the pretraining cache), and a folder made for an output is removed again when the command fails
before writing into it (``bodyimage.io.output_folder``, ``output_stream``). The commands that
take ``-o``: ``ik``, ``table1``, ``learn``, ``steer``, ``demo``, ``sweep``, ``model render``."""

from __future__ import annotations

import importlib
import json

import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from cli_helpers import failed

runner = CliRunner()
#: What makes each command fail; ``{tmp}`` is the test's folder.
BAD_ROBOT = ["--robot", "{tmp}/bad.toml"]
CASES = {
    "ik malformed target": (["ik", "--input", "{tmp}/bad.json", "-o"], "r.json", "'middle'"),
    "ik malformed line": (["ik", "--input", "{tmp}/bad.jsonl", "-o"], "r.jsonl", "line 2"),
    "ik bad robot": (["ik", *BAD_ROBOT, "--input", "{tmp}/bad.json", "-o"], "r.json", "TOML"),
    "table1 bad robot": (["table1", *BAD_ROBOT, "-o"], "t1.json", "TOML"),
    "sweep unknown backend": (["sweep", "--backend", "foo", "-o"], "b1", "backend 'foo'"),
    "learn cache a file": (["learn", "--cache", "{tmp}/file", "-o"], "run", "{tmp}/file"),
    "steer cache a file": (["steer", "--cache", "{tmp}/file", "-o"], "run", "{tmp}/file"),
    "demo cache a file": (["demo", "--quick", "--cache", "{tmp}/file", "-o"], "run", "{tmp}/file"),
    "sweep cache a file": (["sweep", "--cache", "{tmp}/file", "-o"], "b1", "{tmp}/file"),
    "render bad robot": (["model", "render", *BAD_ROBOT, "-o"], "r", "TOML"),
}


@pytest.fixture()
def inputs(tmp_path):
    (tmp_path / "bad.json").write_text(
        json.dumps({"targets": [{"arm": "middle", "position": [0.3, 0.1, 0.0]}]})
    )
    good = json.dumps({"arm": "left", "position": [0.25, 0.2, -0.1]})
    (tmp_path / "bad.jsonl").write_text(good + "\n" + '{"arm": "left", "position": [1, 2]}\n')
    (tmp_path / "bad.toml").write_text("nonsense = [\n")
    (tmp_path / "file").write_text("not a folder\n")
    return tmp_path


@pytest.mark.parametrize("case", CASES)
def test_a_failed_command_leaves_no_folder(inputs, case):
    argv, name, expected = CASES[case]
    argv = [a.format(tmp=inputs) for a in argv]
    new = inputs / "new"
    failed(runner.invoke(app, [*argv, str(new / "dir" / name)]), expected.format(tmp=inputs))
    assert not new.exists(), sorted(str(p) for p in new.rglob("*"))


@pytest.fixture()
def failing_work(monkeypatch):
    """The long work of every folder command fails once it started: after it made the output
    folder (and a folder inside it), before it wrote a file."""

    def fail(*args, **kwargs):
        for value in (*args, *kwargs.values()):
            if hasattr(value, "mkdir") and "new" in str(value):
                (value / "inside").mkdir(parents=True)
        raise RuntimeError("the work failed")

    class Run:
        def __init__(self, seed, output, *args, **kwargs):
            self.output = output

        def run(self, resume=False):
            fail(self.output)

    monkeypatch.setattr("bodyimage.cli.load_body_image", lambda *a, **k: object())
    demo = importlib.import_module("bodyimage.experiments.demo")
    monkeypatch.setattr(demo, "steer_and_record", fail)
    monkeypatch.setattr(demo, "run_demo", fail)
    learning = importlib.import_module("bodyimage.experiments.learning")
    monkeypatch.setattr(learning, "LearningRun", Run)
    sweep = importlib.import_module("bodyimage.experiments.sweep")
    monkeypatch.setattr(sweep, "run_sweep", fail)


@pytest.mark.parametrize("command", ["learn", "steer", "demo", "sweep"])
def test_a_folder_made_for_a_run_that_failed_is_removed(tmp_path, failing_work, command):
    new = tmp_path / "new"
    failed(runner.invoke(app, [command, "-o", str(new / "run")]), "the work failed")
    assert not new.exists(), sorted(str(p) for p in new.rglob("*"))


def test_a_folder_that_existed_stays(tmp_path, failing_work):
    out = tmp_path / "run"
    out.mkdir()
    failed(runner.invoke(app, ["steer", "-o", str(out)]), "the work failed")
    assert out.is_dir()
    assert not (out / "inside").exists()  # made by the failed run, empty: removed


def test_what_a_failed_run_wrote_stays(tmp_path, monkeypatch):
    """Only empty folders go: a file written before the failure (a checkpoint, a cell) stays."""

    def fail(settings, output, *args, **kwargs):
        (output / "cells").mkdir(parents=True)
        (output / "sweep.json").write_text("{}")
        raise RuntimeError("the work failed")

    sweep = importlib.import_module("bodyimage.experiments.sweep")
    monkeypatch.setattr(sweep, "run_sweep", fail)
    out = tmp_path / "new" / "b1"
    failed(runner.invoke(app, ["sweep", "-o", str(out)]), "the work failed")
    assert sorted(p.name for p in out.iterdir()) == ["sweep.json"]


def test_a_read_only_cache_that_holds_the_pretraining_is_accepted(tmp_path, monkeypatch, robot):
    """The cache is checked up front like an output folder, but one that cannot be written
    (shared, read-only) is fine where the pretraining is there already: it is only read."""
    from bodyimage import cli
    from bodyimage import io as bio
    from bodyimage.exceptions import InvalidInputError
    from bodyimage.selfimage.pretrain import PretrainConfig, cache_key

    def read_only(path, what="output folder"):
        raise InvalidInputError(f"cannot write into {what} {path}: Read-only file system.")

    monkeypatch.setattr(bio, "check_output_dir", read_only)
    cache = tmp_path / "cache"
    cache.mkdir()
    with pytest.raises(InvalidInputError, match="Read-only"):
        cli.pretraining_cache(cache, robot)
    entry = cache / f"pretrain-{cache_key(robot, PretrainConfig.for_robot(robot))}"
    entry.mkdir()
    (entry / "body_image.json").write_text("{}")
    assert cli.pretraining_cache(cache, robot) == cache
