"""No command replaces an earlier output by accident (issue 30, rows 5, 14 and 18).

``steer`` and ``demo`` refuse a non-empty output folder as ``learn`` does (``--overwrite``
replaces; ``demo`` also reuses a folder holding only a previous demo's output), ``ik`` and
``table1`` refuse an existing file (``--overwrite`` replaces; standard output, FIFOs and
devices are written as before), ``table1 -o -`` writes standard output, and ``learn --resume``
refuses a folder with nothing to resume. The simulation behind ``steer``, ``demo`` and ``learn``
is replaced by a stub: the refusals must come before any of it starts.
"""

from __future__ import annotations

import importlib
import json
import os
import threading

import pytest
import typer
from typer.testing import CliRunner

from bodyimage.cli import app
from cli_helpers import failed

runner = CliRunner()
TARGETS = {"targets": [{"arm": "left", "position": [0.25, 0.2, -0.1]}]}
LEARNED = {"metrics.json": b'{"learned": 1}\n', "trace.csv": b"learning,trace\n"}


@pytest.fixture()
def work(monkeypatch):
    """The long work of steer, demo and learn stubbed; returns the list of what was started."""
    started: list[str] = []

    def stub(name):
        def run(*args, **kwargs):
            started.append(name)
            raise typer.Exit(0)  # the command line passed every check

        return run

    monkeypatch.setattr("bodyimage.cli.load_body_image", lambda *a, **k: object())
    demo = importlib.import_module("bodyimage.experiments.demo")
    monkeypatch.setattr(demo, "steer_and_record", stub("steer"))
    monkeypatch.setattr(demo, "run_demo", stub("demo"))
    learning = importlib.import_module("bodyimage.experiments.learning")
    monkeypatch.setattr(learning, "LearningRun", stub("learn"))
    return started


def _learning_folder(path):
    path.mkdir()
    for name, data in LEARNED.items():
        (path / name).write_bytes(data)
    return path


def _untouched(path):
    assert {p.name: p.read_bytes() for p in path.iterdir()} == LEARNED


# ------------------------------------------------------------------------------ steer (row 5)


def test_steer_refuses_the_learning_run_s_folder(tmp_path, work):
    learned = _learning_folder(tmp_path / "l")
    argv = ["steer", "--seed", "1", "--body-image", str(learned), "-o", str(learned)]
    failed(runner.invoke(app, argv), str(learned), "is not empty", "--overwrite")
    assert work == []
    _untouched(learned)


def test_steer_refuses_any_non_empty_folder_before_the_pretraining(tmp_path, work):
    out = _learning_folder(tmp_path / "o")
    failed(runner.invoke(app, ["steer", "-o", str(out)]), "is not empty")
    assert work == []
    _untouched(out)


def test_steer_overwrite_goes_on_and_an_empty_or_new_folder_needs_nothing(tmp_path, work):
    out = _learning_folder(tmp_path / "o")
    result = runner.invoke(app, ["steer", "-o", str(out), "--overwrite"])
    assert result.exit_code == 0, result.output
    (tmp_path / "empty").mkdir()
    for folder in (tmp_path / "empty", tmp_path / "new"):
        result = runner.invoke(app, ["steer", "-o", str(folder)])
        assert result.exit_code == 0, result.output
    assert work == ["steer"] * 3


# ------------------------------------------------------------------------------- demo (row 5)


def test_demo_refuses_a_folder_that_holds_something_else(tmp_path, work):
    out = _learning_folder(tmp_path / "o")
    failed(runner.invoke(app, ["demo", "-o", str(out)]), str(out), "is not empty", "--overwrite")
    assert work == []
    _untouched(out)
    result = runner.invoke(app, ["demo", "-o", str(out), "--overwrite"])
    assert result.exit_code == 0 and work == ["demo"]


def test_demo_reuses_a_previous_demo_s_folder(tmp_path, work):
    """`make demo` runs `bodyimage demo --output out/demo` again and again."""
    out = tmp_path / "demo"
    for folder in ("before", "learning", "after"):
        (out / folder).mkdir(parents=True)
    (out / "learning" / "body_image.pt").write_bytes(b"x")
    for name in ("table1.json", "steering.mp4", "metrics.json", "report.html"):
        (out / name).write_bytes(b"{}")
    (out / ".steering.partial.mp4").write_bytes(b"")  # left by a killed run
    result = runner.invoke(app, ["demo", "-o", str(out)])
    assert result.exit_code == 0, result.output
    # An interrupted demo: table1.json is its first file.
    partial = tmp_path / "partial"
    (partial / "before").mkdir(parents=True)
    (partial / "table1.json").write_bytes(b"{}")
    result = runner.invoke(app, ["demo", "-o", str(partial)])
    assert result.exit_code == 0, result.output
    # A learning folder named like the demo's is not a demo's output.
    (tmp_path / "mine" / "learning").mkdir(parents=True)
    failed(runner.invoke(app, ["demo", "-o", str(tmp_path / "mine")]), "is not empty")
    assert work == ["demo", "demo"]


# ------------------------------------------------------------------------- ik, table1 (row 5)


@pytest.fixture()
def targets(tmp_path):
    path = tmp_path / "targets.json"
    path.write_text(json.dumps(TARGETS))
    return path


def _commands(targets):
    return {"ik": ["ik", "--input", str(targets), "-o"], "table1": ["table1", "-o"]}


@pytest.mark.parametrize("command", ["ik", "table1"])
def test_an_existing_file_is_refused_and_replaced_with_overwrite(tmp_path, targets, command):
    out = tmp_path / "result.json"
    out.write_bytes(b"old\n")
    argv = [*_commands(targets)[command], str(out)]
    failed(runner.invoke(app, argv), str(out), "exists", "--overwrite")
    assert out.read_bytes() == b"old\n"
    result = runner.invoke(app, [*argv, "--overwrite"])
    assert result.exit_code == 0, result.output
    assert ("results" if command == "ik" else "rows") in json.loads(out.read_text())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json", "targets.json"]


@pytest.mark.parametrize("command", ["ik", "table1"])
def test_a_link_to_an_existing_file_is_refused(tmp_path, targets, command):
    target = tmp_path / "elsewhere.json"
    target.write_bytes(b"old\n")
    link = tmp_path / "result.json"
    os.symlink(target, link)
    failed(runner.invoke(app, [*_commands(targets)[command], str(link)]), "exists", "--overwrite")
    assert target.read_bytes() == b"old\n" and link.is_symlink()
    # A link to a file not there yet creates it.
    os.unlink(link)
    target.unlink()
    os.symlink(target, link)
    result = runner.invoke(app, [*_commands(targets)[command], str(link)])
    assert result.exit_code == 0, result.output
    assert target.is_file() and link.is_symlink()


@pytest.mark.parametrize("command", ["ik", "table1"])
def test_a_fifo_and_a_device_are_not_existing_files(tmp_path, targets, command):
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    got: dict[str, bytes] = {}

    def read():
        with open(fifo, "rb") as f:
            got["data"] = f.read()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    result = runner.invoke(app, [*_commands(targets)[command], str(fifo)])
    reader.join(timeout=30)
    assert result.exit_code == 0, result.output
    assert json.loads(got["data"])
    result = runner.invoke(app, [*_commands(targets)[command], os.devnull])
    assert result.exit_code == 0, result.output


# ------------------------------------------------------------------------------ table1 (row 14)


def test_table1_to_standard_output(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["table1", "-o", "-"])
    assert result.exit_code == 0, result.output
    assert list(tmp_path.iterdir()) == []  # no file named "-"
    document = json.loads(result.stdout)  # standard output is only the JSON
    assert {r["label"] for r in document["rows"]} == {"No scapula", "With scapula"}
    assert "Table I" in result.stderr and "wrote standard output" in result.stderr


# ------------------------------------------------------------------------------- learn (row 18)


def test_learn_resume_refuses_a_folder_with_nothing_to_resume(tmp_path, work):
    new = tmp_path / "a" / "new" / "folder"
    failed(runner.invoke(app, ["learn", "--resume", "-o", str(new)]), str(new), "nothing to resume")
    assert not (tmp_path / "a").exists()
    # A folder without a checkpoint: nothing to resume either (and nothing replaced).
    out = _learning_folder(tmp_path / "o")
    failed(runner.invoke(app, ["learn", "--resume", "-o", str(out)]), "nothing to resume")
    _untouched(out)
    assert work == []


def test_learn_resume_goes_on_where_there_is_a_checkpoint(tmp_path, work):
    from bodyimage.checkpoint import write_checkpoint

    out = tmp_path / "run"
    out.mkdir()
    # A checkpoint whose files match its manifest: the command checks them before it loads the
    # learning code (what they hold, the stubbed run would read).
    write_checkpoint(out, lambda folder: None, {"postures_seen": 50})
    result = runner.invoke(app, ["learn", "--resume", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert work == ["learn"]
