"""Inputs read whole are bounded (issue 30, round two; ``io.read_limited``), JSON that bodyimage
reads back holds finite numbers only (``io.json_loads``), and a sweep's damaged records are run
again rather than crash it. The memory these bounds keep is measured in tests/test_huge_inputs.py.
"""

from __future__ import annotations

import json
import os

import pytest

from bodyimage import io
from bodyimage.cli import BODY_IMAGE_FILES
from bodyimage.exceptions import InvalidInputError
from bodyimage.experiments import sweep
from fuzz_helpers import Zeros


def test_the_bounds_are_far_above_real_files(smallest_learning_run):
    from bodyimage.robot.description import kengoro_path

    assert kengoro_path().stat().st_size * 100 < io.MAX_ROBOT_FILE_BYTES
    checkpoint = smallest_learning_run / "checkpoint"
    for path in checkpoint.iterdir():
        bound = io.MAX_JSON_BYTES if path.suffix == ".json" else io.MAX_CHECKPOINT_FILE_BYTES
        assert path.stat().st_size * 100 < bound, path.name
    assert (smallest_learning_run / "body_image.pt").stat().st_size * 100 < io.MAX_WEIGHTS_BYTES


def test_the_bound_is_exact(tmp_path):
    path = tmp_path / "f"
    path.write_bytes(b"x" * 100)
    assert io.read_limited(path, "input", 100) == b"x" * 100
    with pytest.raises(InvalidInputError, match=f"input {path} holds more than 99 bytes"):
        io.read_limited(path, "input", 99)


def test_a_stream_is_refused_at_the_first_byte_beyond_the_bound(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    feeder = Zeros(lambda: os.open(fifo, os.O_WRONLY | os.O_NONBLOCK), b"{", b" ")
    try:
        with pytest.raises(InvalidInputError, match="holds more than 1 MiB"):
            io.read_limited(fifo, "input", 1 << 20)
    finally:
        feeder.stop()
    assert feeder.written < 4 << 20


def test_saved_state_is_read_from_regular_files_only(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)  # nobody writes it: opening it to read would wait forever
    with pytest.raises(InvalidInputError, match="is not a regular file"):
        io.read_limited(fifo, "checkpoint file", 100, regular_only=True)
    with pytest.raises(IsADirectoryError):
        io.read_limited(tmp_path, "checkpoint file", 100, regular_only=True)


@pytest.mark.parametrize("text", ["NaN", "Infinity", "-Infinity", "1e999", "[1, -1e400]"])
def test_json_that_no_writer_of_bodyimage_gives_is_refused(tmp_path, text):
    with pytest.raises(io.NotAJSONNumber):
        io.json_loads(text)
    path = tmp_path / "f.json"
    path.write_text(f'{{"x": {text}}}')
    with pytest.raises(InvalidInputError, match=f"record {path} holds .* at x.*not finite"):
        io.read_json(path, "record")
    assert io.json_loads("[1e308, -0.0, 1]") == [1e308, -0.0, 1]


def test_the_command_line_checks_the_body_image_files_its_reader_reads():
    from bodyimage.selfimage.body_image import METADATA_FILE, WEIGHTS_FILE

    assert sorted(BODY_IMAGE_FILES) == sorted([METADATA_FILE, WEIGHTS_FILE])
    for _, limit in BODY_IMAGE_FILES.values():
        assert isinstance(getattr(io, limit), int)


@pytest.mark.parametrize("record", ["[]", "3", '"ok"', "NaN", '{"status": "ok", "x": NaN}'])
def test_a_sweep_record_of_another_shape_is_run_again(tmp_path, record):
    """A record that was JSON but no object ("[]") stopped the sweep with "unexpected
    AttributeError: 'list' object has no attribute 'get'"."""
    settings = sweep.SweepSettings(seeds=(0,))
    task = sweep.tasks_of(settings)[-1]  # a learned task: its learning run's metrics are read
    path = tmp_path / "cells" / f"{task.name}.json"
    path.parent.mkdir()
    path.write_text(record)
    assert sweep.load_kept(tmp_path, settings, task) is None
    metrics = tmp_path / "learning" / task.name / "metrics.json"
    metrics.parent.mkdir(parents=True)
    for text in (record, json.dumps({"final": [1], "geometric": "x"})):
        metrics.write_text(text)
        split = sweep._joint_error_split(tmp_path, task)
        assert set(split.values()) == {None}
