"""Hostile inputs, round two (issue 30, rows 13, 16 and 17).

- Row 13: ``sweep --seeds 0-1000000000`` and ``sweep --workers 100000`` are refused, in one line,
  before a task list is built (the seed range is counted, not expanded).
- Row 16: a robot description whose ``model`` is a folder or a device says so, not "does not
  exist".
- Row 17: a UTF-8 byte order mark at the start of a robot description or of a targets file (JSON
  or JSON Lines) is accepted.
"""

from __future__ import annotations

import json
import os

import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.exceptions import InvalidInputError
from bodyimage.experiments import sweep
from bodyimage.experiments.sweep import parse_seeds
from bodyimage.posture import files
from bodyimage.robot.description import load_description
from cli_helpers import failed
from robot_files import other_copy

runner = CliRunner()
BOM = "\ufeff"
GOOD = {"arm": "left", "position": [0.3, 0.2, -0.2]}


# ---------------------------------------------------------------------- row 13: sweep bounds


def test_seed_bound_is_exact_and_counted_over_all_parts():
    bound = sweep.MAX_SEEDS
    assert bound == 10_000
    assert len(parse_seeds(f"0-{bound - 1}")) == bound
    for text in (f"0-{bound}", f"0-{bound - 1},{bound}", f"0-4999,5000-{bound}"):
        with pytest.raises(InvalidInputError, match="at most 10,000 seeds"):
            parse_seeds(text)


def test_a_huge_seed_range_is_refused_without_expanding_it(monkeypatch):
    def no_range(*args):  # the range must be counted, never built
        raise AssertionError("range built")

    monkeypatch.setattr(sweep, "range", no_range, raising=False)
    with pytest.raises(InvalidInputError, match="0-1000000000 gives 1,000,000,001 seeds"):
        parse_seeds("0-1000000000")


@pytest.fixture
def no_sweep(monkeypatch):
    """Fail, instead of running tasks, if the sweep command gets as far as running them."""

    def refuse(*args, **kwargs):
        raise AssertionError("the sweep was run")

    monkeypatch.setattr(sweep, "run_sweep", refuse)


def test_sweep_refuses_too_many_seeds_in_one_line(tmp_path, no_sweep):
    out = tmp_path / "sweep"
    res = runner.invoke(app, ["sweep", "--seeds", "0-10000", "-o", str(out)])
    failed(res, "at most 10,000 seeds")
    assert not out.exists()


@pytest.mark.parametrize("workers", ["100000", "257"])
def test_sweep_refuses_too_many_workers_in_one_line(tmp_path, no_sweep, workers):
    out = tmp_path / "sweep"
    res = runner.invoke(app, ["sweep", "--workers", workers, "-o", str(out)])
    failed(res, "--workers", "at most 256")
    assert not out.exists()


# ---------------------------------------------------------------------- row 16: model not a file


def test_a_model_that_is_a_folder_says_so(tmp_path):
    path = other_copy(tmp_path, (r'^model = "[^"]+"', 'model = "/etc"'))
    with pytest.raises(InvalidInputError, match="is a folder") as info:
        load_description(path)
    assert "does not exist" not in str(info.value)


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_a_model_that_is_a_device_says_so(tmp_path):
    path = other_copy(tmp_path, (r'^model = "[^"]+"', 'model = "/dev/zero"'))
    with pytest.raises(InvalidInputError, match="is not a regular file") as info:
        load_description(path)
    assert "does not exist" not in str(info.value)


def test_a_missing_model_still_does_not_exist(tmp_path):
    path = other_copy(tmp_path, (r'^model = "[^"]+"', 'model = "missing.xml"'))
    with pytest.raises(InvalidInputError, match="does not exist"):
        load_description(path)


# ---------------------------------------------------------------------- row 17: byte order mark


def test_a_robot_description_with_a_bom_is_read(tmp_path):
    path = other_copy(tmp_path)
    plain = load_description(path)
    path.write_bytes(BOM.encode() + path.read_bytes())
    assert load_description(path).name == plain.name


def test_a_json_targets_file_with_a_bom_is_read(tmp_path):
    path = tmp_path / "t.json"
    path.write_text(BOM + json.dumps({"targets": [GOOD, GOOD]}), encoding="utf-8")
    assert len(list(files.read_targets(path, ("left", "right")))) == 2


def test_a_json_lines_file_with_a_bom_is_read(tmp_path):
    path = tmp_path / "t.jsonl"
    path.write_text(BOM + json.dumps(GOOD) + "\n" + json.dumps(GOOD) + "\n", encoding="utf-8")
    assert len(list(files.read_targets(path, ("left", "right")))) == 2


def test_a_bom_is_stripped_from_the_first_line_only(tmp_path):
    path = tmp_path / "t.jsonl"
    path.write_text(json.dumps(GOOD) + "\n" + BOM + json.dumps(GOOD) + "\n", encoding="utf-8")
    with pytest.raises(InvalidInputError, match="line 2"):
        list(files.read_targets(path, ("left", "right")))


def test_ik_reads_a_bom_json_file(tmp_path):
    path = tmp_path / "t.json"
    path.write_text(BOM + json.dumps({"targets": [GOOD]}), encoding="utf-8")
    res = runner.invoke(app, ["ik", "--input", str(path), "-o", str(tmp_path / "r.json")])
    assert res.exit_code == 0, res.output
    assert len(json.loads((tmp_path / "r.json").read_text())["results"]) == 1
