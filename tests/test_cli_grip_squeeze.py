"""``--grip-squeeze``: the hands' squeeze on the rim, an operator's setting (docs/architecture.md,
"Grip"). A squeeze the finger motor cannot be set to is refused before any work starts; a valid
one reaches the run's settings."""

from __future__ import annotations

import importlib

import pytest
import typer
from typer.testing import CliRunner

from bodyimage.cli import app
from cli_helpers import failed

runner = CliRunner()


@pytest.fixture()
def started(monkeypatch):
    """The runs behind steer, demo and sweep stubbed; returns what each was started with."""
    calls: list[tuple[str, object]] = []
    demo = importlib.import_module("bodyimage.experiments.demo")
    sweep = importlib.import_module("bodyimage.experiments.sweep")

    def stub(name, pick):
        def run(*args, **kwargs):
            calls.append((name, pick(args, kwargs)))
            raise typer.Exit(0)

        return run

    monkeypatch.setattr("bodyimage.cli.load_body_image", lambda *a, **k: object())
    monkeypatch.setattr(demo, "steer_and_record", stub("steer", lambda a, k: a[3].grip_squeeze))
    monkeypatch.setattr(demo, "run_demo", stub("demo", lambda a, k: k["grip_squeeze"]))
    monkeypatch.setattr(sweep, "run_sweep", stub("sweep", lambda a, k: a[0].grip_squeeze))
    return calls


@pytest.mark.parametrize("command", ["steer", "demo", "sweep"])
@pytest.mark.parametrize("squeeze", ["100", "2", "nan"])
def test_a_squeeze_the_motor_cannot_give_is_refused_first(tmp_path, started, command, squeeze):
    out = tmp_path / "out"
    argv = [command, "--grip-squeeze", squeeze, "-o", str(out)]
    failed(runner.invoke(app, argv), "grip squeeze", "5", "40")
    assert started == [] and not out.exists()


@pytest.mark.parametrize("command", ["steer", "demo", "sweep"])
def test_the_squeeze_reaches_the_run(tmp_path, started, command):
    argv = [command, "--grip-squeeze", "12.5", "-o", str(tmp_path / "out")]
    result = runner.invoke(app, argv)
    assert result.exit_code == 0, result.output
    assert started == [(command, 12.5)]
