"""A damaged or tampered learning checkpoint is refused in one line (issue 30, rows 9 and 15).

The manifest of a checkpoint holds each file's size and SHA-256, so a file cut short by accident
is refused by name already (tests/test_experiments_resume.py). Here the manifest is updated with
the damage, as an attacker or a faulty copy would: the damage reaches the readers of each file,
which refuse it with one line naming the file (row 9), and counters no run reaches (a negative
posture count, more postures than the run has, counts that disagree with the teacher data or the
trace) are refused before anything runs (row 15: a negative count ran 106 postures and exited 0).
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from bodyimage.cli import app
from cli_helpers import failed
from selfimage_helpers import cache_dir

runner = CliRunner()
#: The smallest learning run of the command line: one posture, one round.
RUN = ["learn", "--seed", "1", "--postures", "1"]


@pytest.fixture(scope="module")
def finished(smallest_learning_run) -> Path:
    """A learning folder of :data:`RUN` (conftest.SMALLEST_RUN), with its checkpoint."""
    return smallest_learning_run


@pytest.fixture()
def run(finished, tmp_path) -> Path:
    """A copy of the finished learning folder, to damage."""
    out = tmp_path / "run"
    shutil.copytree(finished, out, symlinks=True)
    return out


def tamper(folder: Path, name: str, edit) -> None:
    """Apply ``edit`` (bytes -> bytes) to the checkpoint's file ``name`` and record the result
    in the manifest, as one who meant it would."""
    checkpoint = folder / "checkpoint"
    payload = edit((checkpoint / name).read_bytes())
    (checkpoint / name).write_bytes(payload)
    manifest = json.loads((checkpoint / "manifest.json").read_text())
    manifest["files"][name] = {"bytes": len(payload), "sha256": hashlib.sha256(payload).hexdigest()}
    (checkpoint / "manifest.json").write_text(json.dumps(manifest))


def state_edit(edit):
    """A :func:`tamper` edit of ``learning_state.json`` by ``edit`` (the parsed state)."""

    def apply(payload: bytes) -> bytes:
        state = json.loads(payload)
        edit(state)
        return json.dumps(state).encode()

    return apply


def resume_refused(folder: Path, request, *expected: str) -> str:
    """``learn --resume`` fails with one line naming ``expected``, and the outputs stay."""
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    result = runner.invoke(
        app, [*RUN, "--cache", str(cache_dir(request)), "-o", str(folder), "--resume"]
    )
    line = failed(result, str(folder / "checkpoint"), "cannot be resumed", *expected)
    assert "unexpected" not in line and len(line) < 500, line
    assert {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()} == before
    return line


def half(payload: bytes) -> bytes:
    return payload[: len(payload) // 2]


# ---------------------------------------------------------------------- row 9: damaged files


@pytest.mark.parametrize(
    "name, expected",
    [
        ("teacher_data.npz", "teacher_data.npz cannot be read as teacher data"),
        ("plant.npz", "plant.npz cannot be read as a plant snapshot"),
        ("replay.npz", "replay.npz cannot be read as a replay state"),
        ("learning_state.json", "learning_state.json cannot be read as a learning state"),
        ("trace.csv", "trace.csv is truncated"),
        ("optimizer.pt", "optimizer.pt is truncated or damaged"),
    ],
)
def test_a_truncated_checkpoint_file_is_refused_naming_it(run, request, name, expected):
    # The trace's header is most of it: its one row is cut instead.
    tamper(run, name, (lambda payload: payload[:-10]) if name == "trace.csv" else half)
    resume_refused(run, request, expected)


def test_a_trace_with_a_row_of_too_few_cells_is_refused(run, request):
    tamper(run, "trace.csv", lambda payload: payload[: payload.rindex(b",")] + b"\n")
    resume_refused(run, request, "trace.csv cannot be read as a trace")


@pytest.mark.parametrize("name", ["teacher_data.npz", "plant.npz", "optimizer.pt"])
def test_an_empty_checkpoint_file_is_refused_naming_it(run, request, name):
    tamper(run, name, lambda payload: b"")
    resume_refused(run, request, name)


def test_an_optimizer_state_holding_objects_is_refused_without_torchs_advice(run, request):
    buf = io.BytesIO()
    torch.save({"meta": Path("/"), "tensors": {}}, buf)
    tamper(run, "optimizer.pt", lambda payload: buf.getvalue())
    line = resume_refused(run, request, "optimizer.pt holds objects other than tensors; refused")
    assert "weights_only" not in line


@pytest.mark.parametrize(
    "edit, expected",
    [
        (lambda s: s.pop("counters"), "counters missing"),
        (lambda s: s.update(metrics=[]), "metrics is not an object"),
        (lambda s: s.update(rng={"bit_generator": "MT19937"}), "learning_state.json cannot be"),
    ],
)
def test_a_learning_state_of_another_shape_is_refused(run, request, edit, expected):
    tamper(run, "learning_state.json", state_edit(edit))
    resume_refused(run, request, "learning_state.json", expected)


# ---------------------------------------------------------------------- row 15: counters


def test_a_negative_posture_count_is_refused_before_any_posture(run, request):
    counters = {"postures_seen": -100, "updates": 1, "unusable_in_a_row": 0}
    tamper(run, "learning_state.json", state_edit(lambda s: s.update(counters=counters)))
    resume_refused(run, request, "impossible for this run", "postures_seen = -100")
    assert len((run / "trace.csv").read_text().splitlines()) == 2  # still the one posture


@pytest.mark.parametrize(
    "counters, expected",
    [
        ({"postures_seen": 100}, "postures_seen = 100, more than the run's 1"),
        ({"postures_seen": 0}, "the manifest says 1"),
        ({"postures_seen": "1"}, "postures_seen = '1': a counter is a whole number"),
        ({"postures_seen": 1.0}, "postures_seen = 1.0"),
        ({"updates": -1}, "updates = -1"),
        ({"updates": 2}, "updates = 2, more than the postures seen"),
        ({"unusable_in_a_row": 30}, "unusable_in_a_row = 30"),
        ({"restarts": 0}, "the counters are"),
        # An integer of 400 digits is quoted cut short (the line stays bounded).
        ({"postures_seen": 10**400}, "postures_seen = 1000000"),
    ],
)
def test_impossible_counters_are_refused(run, request, counters, expected):
    tamper(run, "learning_state.json", state_edit(lambda s: s["counters"].update(counters)))
    resume_refused(run, request, "learning_state.json", expected)


def test_a_trace_that_disagrees_with_the_counters_is_refused(run, request):
    tamper(run, "trace.csv", lambda payload: payload.splitlines(keepends=True)[0])
    resume_refused(run, request, "trace.csv has 0 rows, one a posture")


def test_an_untouched_checkpoint_still_resumes(run, request):
    result = runner.invoke(
        app, [*RUN, "--cache", str(cache_dir(request)), "-o", str(run), "--resume"]
    )
    assert result.exit_code == 0, result.output


# ---------------------------------------------------------------------- found by fuzzing
# (tests/test_fuzz_saved_state.py; issue 30, round two)


def npz_edit(edit):
    """A :func:`tamper` edit of an npz archive by ``edit`` (its arrays by name, changed)."""

    def apply(payload: bytes) -> bytes:
        with np.load(io.BytesIO(payload), allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
        edit(arrays)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        return buf.getvalue()

    return apply


def manifest_edit(folder: Path, edit) -> None:
    path = folder / "checkpoint" / "manifest.json"
    manifest = json.loads(path.read_text())
    edit(manifest)
    path.write_text(json.dumps(manifest))


@pytest.mark.parametrize(
    "edit, expected",
    [
        (lambda m: m.update(meta=1.5), "meta is 1.5, not an object"),
        (lambda m: m.update(files=[]), "files is [], not an object"),
        (lambda m: m["files"].update({"plant.npz": 3}), "the entry of 'plant.npz' is 3"),
        (lambda m: m["files"].update({"../x": {}}), "'../x' is not the name of a file"),
    ],
)
def test_a_manifest_of_another_shape_is_refused(run, request, edit, expected):
    """Was "unexpected AttributeError: 'float' object has no attribute 'get'"; a name with a
    folder in it would have read a file outside the checkpoint."""
    manifest_edit(run, edit)
    line = failed(
        runner.invoke(app, [*RUN, "--cache", str(cache_dir(request)), "-o", str(run), "--resume"]),
        "manifest.json is damaged",
        expected,
    )
    assert "unexpected" not in line


def test_settings_of_another_shape_are_quoted_by_excerpts_naming_the_manifest(run, request):
    """The settings' differences were quoted whole (1,358 characters for a config of null)."""
    manifest_edit(run, lambda m: m["meta"].update(config=None, update="x" * 5000))
    result = runner.invoke(
        app, [*RUN, "--cache", str(cache_dir(request)), "-o", str(run), "--resume"]
    )
    line = failed(result, "manifest.json records a run with other settings", "config = None")
    assert len(line) < 500, len(line)


def test_a_plant_snapshot_of_another_format_is_refused_naming_the_file(run, request):
    """The snapshot's refusal did not say which file it was about."""
    tamper(run, "plant.npz", npz_edit(lambda a: a.update(format=np.array("other"))))
    resume_refused(run, request, "plant.npz cannot be read as a plant snapshot", "Not a plant")


def test_damaged_compressed_data_of_the_plant_is_refused(run, request):
    """zlib's error was "unexpected error: Error -3 while decompressing data"."""

    def flip(payload: bytes) -> bytes:
        """A byte in the middle of the largest array's deflated data (found from the zip's own
        headers, so that it stays there whatever else the snapshot holds)."""
        import io
        import struct
        import zipfile

        member = max(zipfile.ZipFile(io.BytesIO(payload)).infolist(), key=lambda i: i.compress_size)
        name_len, extra_len = struct.unpack("<HH", payload[member.header_offset + 26 :][:4])
        start = member.header_offset + 30 + name_len + extra_len
        data = bytearray(payload)
        data[start + member.compress_size // 2] ^= 0x42
        return bytes(data)

    tamper(run, "plant.npz", flip)
    resume_refused(run, request, "plant.npz cannot be read as a plant snapshot")


def test_an_optimizer_state_whose_structure_is_not_its_own_is_refused(run, request):
    """Was "unexpected AttributeError: 'float' object has no attribute 'items'"."""

    def edit(payload: bytes) -> bytes:
        saved = torch.load(io.BytesIO(payload), weights_only=True)
        saved["meta"] = json.dumps({"dict": [[{"value": "left_arm"}, 1.5]]})
        buf = io.BytesIO()
        torch.save(saved, buf)
        return buf.getvalue()

    tamper(run, "optimizer.pt", edit)
    resume_refused(run, request, "optimizer.pt cannot be read as an optimizer state")


def test_teacher_data_recorded_with_other_joints_is_refused_in_a_bounded_line(run, request):
    """The names only the robot has were listed whole (690 characters)."""
    renamed = lambda a: a.update(joints=np.array([f"joint_{i}" for i in range(len(a["joints"]))]))  # noqa: E731
    tamper(run, "teacher_data.npz", npz_edit(renamed))
    line = resume_refused(run, request, "teacher_data.npz was recorded with other joints")
    assert "…" in line


@pytest.mark.parametrize(
    "edit, expected",
    [
        (lambda a: a["lengths"].__setitem__((0, 3), np.nan), "accepted samples with non-finite"),
        (lambda a: a.update(tensions=a["tensions"].astype(str)), "another type or shape"),
        (lambda a: a.update(valid=a["valid"].astype(np.int64)), "valid int64"),
    ],
)
def test_teacher_data_no_run_writes_is_refused(run, request, edit, expected):
    """An accepted sample with a NaN length was resumed (the next update learns from it), and
    lengths of text were taken."""
    tamper(run, "teacher_data.npz", npz_edit(edit))
    resume_refused(run, request, "teacher_data.npz is damaged", expected)


@pytest.mark.parametrize(
    "edit, expected",
    [
        (lambda s: s["ledger"].update(harmful=float("-inf")), "-Infinity at ledger.harmful"),
        (
            lambda s: s["metrics"]["rounds"][0].update(x=float("nan")),
            r"NaN at metrics.rounds\[0\].x",
        ),
    ],
)
def test_a_learning_state_holding_nan_or_infinity_is_refused(run, request, edit, expected):
    """Python's JSON reader takes NaN and Infinity: the resumed run failed at its first
    checkpoint, whose writer refuses them ("unexpected ValueError: Out of range float")."""

    def apply(payload: bytes) -> bytes:
        state = json.loads(payload)
        edit(state)
        return json.dumps(state, allow_nan=True).encode()

    tamper(run, "learning_state.json", apply)
    resume_refused(run, request, "learning_state.json cannot be read as a learning state")
    with pytest.raises(ValueError, match=expected):
        from bodyimage.io import json_loads

        json_loads(apply((run / "checkpoint" / "learning_state.json").read_bytes()))


@pytest.mark.parametrize(
    "ledger, expected",
    [
        ({"clean_rejected_by": 5}, "ledger.clean_rejected_by = 5, not a table"),
        ({"harmful": -3}, "ledger.harmful = -3, not a count"),
        ({"harmful": "3"}, "ledger.harmful = '3', not a count"),
        ({"more": 1}, "ledger has the keys"),
    ],
)
def test_a_frame_ledger_no_run_counts_is_refused(run, request, ledger, expected):
    """A ledger of another make was resumed, to fail at the first frame it counted."""
    tamper(run, "learning_state.json", state_edit(lambda s: s["ledger"].update(ledger)))
    resume_refused(run, request, "learning_state.json", expected)


def test_replay_flags_of_another_type_are_refused(run, request):
    """Flags saved as text were taken, "False" as true (NumPy's cast of a non-empty string)."""
    key = "allowed.left_arm"
    tamper(run, "replay.npz", npz_edit(lambda a: a.update({key: a[key].astype(str)})))
    resume_refused(run, request, "replay.npz cannot be read as a replay state", "<U5")
