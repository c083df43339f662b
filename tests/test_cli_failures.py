"""Clean failures (docs/architecture.md, "Files and failures"): one line on stderr naming the
path and what is wrong, exit status 2, no traceback, and nothing written."""

from __future__ import annotations

import json
import os
import stat

import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.io import atomic_write_bytes
from cli_helpers import failed

runner = CliRunner()
TARGETS = {"targets": [{"arm": "left", "position": [0.25, 0.2, -0.1]}]}


@pytest.fixture()
def targets(tmp_path):
    path = tmp_path / "targets.json"
    path.write_text(json.dumps(TARGETS))
    return path


def test_ik_refuses_to_write_over_its_input(targets):
    before = targets.read_bytes()
    failed(runner.invoke(app, ["ik", "--input", str(targets), "--output", str(targets)]), "input")
    assert targets.read_bytes() == before


@pytest.mark.parametrize(
    "output, expected",
    [
        ("/proc/x/result.json", "/proc/x"),
        ("{tmp}", "is a folder"),
        ("{tmp}/targets.json/below.json", "file, not a folder"),
    ],
)
def test_ik_output_that_cannot_be_written(tmp_path, targets, output, expected):
    output = output.format(tmp=tmp_path)
    failed(runner.invoke(app, ["ik", "--input", str(targets), "--output", output]), expected)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["targets.json"]


@pytest.mark.parametrize("command", [["learn"], ["steer"], ["demo"], ["model", "render"]])
def test_output_folder_that_is_a_file(tmp_path, command):
    plain = tmp_path / "plain"
    plain.write_bytes(b"keep")
    failed(runner.invoke(app, [*command, "-o", str(plain)]), str(plain), "is a file")
    failed(runner.invoke(app, [*command, "-o", str(plain / "sub")]), "file, not a folder")
    assert plain.read_bytes() == b"keep"


@pytest.mark.parametrize("command", ["learn", "steer", "demo"])
def test_negative_seed_is_refused_by_the_option(tmp_path, command):
    failed(runner.invoke(app, [command, "--seed", "-1", "-o", str(tmp_path / "o")]), "--seed")
    assert not (tmp_path / "o").exists()


def test_messages_are_printed_as_they_are(tmp_path):
    """Brackets are text: rich markup would swallow ``[w, x, y, z]`` and ``[bold]``."""
    path = tmp_path / "t.json"
    path.write_text(json.dumps({"targets": [{"arm": "[bold]", "position": [0, 0, 0]}]}))
    out = str(tmp_path / "r.json")
    failed(runner.invoke(app, ["ik", "--input", str(path), "--output", out]), "got '[bold]'")
    missing = tmp_path / "[bold]gone [w, x, y, z].json"
    failed(runner.invoke(app, ["ik", "--input", str(missing), "--output", out]), f"{missing} not")


@pytest.mark.parametrize("where", ["before", "after", "last"])
def test_debug_shows_the_traceback(tmp_path, where):
    """``--debug`` on either side of the command's name, as ``--robot`` (issue 30)."""
    command = ["ik", "--input", str(tmp_path / "none.json"), "--output", str(tmp_path / "r.json")]
    argv = {
        "before": ["--debug", *command],
        "after": [command[0], "--debug", *command[1:]],
        "last": [*command, "--debug"],
    }[where]
    result = runner.invoke(app, argv)
    assert result.exit_code == 1 and result.exception is not None, result.output
    assert "not found" in str(result.exception)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "command", [["model", "info"], ["model", "render"], ["table1"], ["learn"], ["sweep"]]
)
def test_every_command_takes_debug(tmp_path, command):
    argv = [*command, "--robot", str(tmp_path / "none.toml"), "--debug"]
    if command[-1] not in ("info", "table1"):
        argv += ["-o", str(tmp_path / "out")]
    result = runner.invoke(app, argv)
    assert result.exit_code == 1 and result.exception is not None, result.output
    assert "not found" in str(result.exception)
    assert "--debug" in runner.invoke(app, [*command, "--help"]).output
    assert list(tmp_path.iterdir()) == []


def test_debug_after_the_command_stays_off_without_it(tmp_path):
    result = runner.invoke(app, ["ik", "--input", str(tmp_path / "none.json"), "-o", "r.json"])
    failed(result, "not found")


def test_files_honour_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        path = atomic_write_bytes(tmp_path / "a" / "f.bin", b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o755
    old = os.umask(0o077)
    try:
        path = atomic_write_bytes(tmp_path / "g.bin", b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []


def test_a_line_break_in_what_the_user_gave_stays_one_line_of_error(tmp_path):
    for brk in ("\r", "\n", "\u2028"):
        res = CliRunner().invoke(
            app, ["steer", "--body-image", f"a{brk}b", "-o", str(tmp_path / "out")]
        )
        failed(res, "not found")
