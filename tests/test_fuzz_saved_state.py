"""Fuzzing saved state (issue 30, round two): every file of a learning folder and of its
checkpoint, damaged, is loaded or refused in one line, and nothing non-finite gets in.

One small learning folder is made per session (conftest.smallest_learning_run). Hypothesis
(derandomized, a fixed number of examples) damages one file of a copy of it: bytes flipped, cut
short at any point, emptied, replaced by another file of the folder, garbage appended, or a value
inside it replaced by a hostile one (NaN, infinity, a huge or negative number, another type, a
deep nesting, a missing key; for archives and weights an array of another shape or type); then,
most of the time, the checksums are updated with the damage as an attacker or a faulty copy
would (the body image's ``weights_sha256``, the checkpoint's manifest), so that the damage
reaches the readers behind them. The copy is then loaded the way the commands load it, through
the command line in-process:

- the body image of the folder by ``bodyimage steer --body-image FOLDER`` (``BodyImage.load``),
  the steering replaced by a stub that receives the loaded image;
- the checkpoint by ``bodyimage learn --resume`` (the manifest check, then ``LearningRun._resume``:
  every file of it read and checked), the learning replaced by a stub after the resume. The
  resume's two expensive constructions that hold no saved state, the replay's pretraining samples
  (regenerated from the settings, 1 s) and the freshly placed plant the snapshot is restored into
  (0.4 s), are built once and handed out again (a fresh copy of the replay; the plant put back
  into its pristine state after each case).

Whatever the damage: exit status 0 or 2, never a traceback, never "unexpected"; a refusal is one
line of bounded length naming the damaged file (or, where the damage makes two files disagree,
the file it was checked against); a load that succeeds gives a body image whose every weight,
normalisation constant and servo offset is finite (and a checkpoint whose accepted teacher
samples are finite); no file of the folder changes and no temporary file is left.
"""

from __future__ import annotations

import copy
import hashlib
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
import typer
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.experiments import learning
from bodyimage.sim import snapshot
from conftest import SMALLEST_RUN
from fuzz_helpers import outcome, ram_folder, stub_long_work, temporaries
from selfimage_helpers import cache_dir

BODY_IMAGE_CASES = 250
CHECKPOINT_CASES = 600
SAVED_STATE_CASES = BODY_IMAGE_CASES + CHECKPOINT_CASES

runner = CliRunner()
BODY_IMAGE_FILES = ("body_image.pt", "body_image.json")
CHECKPOINT = "checkpoint"
MANIFEST = "manifest.json"


# ---------------------------------------------------------------------- the sandbox


class Loaded:
    """What the stubs were handed by the last command: the body image, the resumed run."""

    image = None
    run = None


def _steer_stub(seed, image, *args, **kwargs):
    Loaded.image = image
    raise typer.Exit(0)


def _resume_only(self, resume: bool = False):
    """``LearningRun.run`` up to the resume: the checkpoint read and checked, nothing learned."""
    assert resume
    Loaded.run = self._resume(None, None)
    assert Loaded.run is not None
    raise typer.Exit(0)


@pytest.fixture(scope="module")
def sandbox(smallest_learning_run, tmp_path_factory, request):
    root = ram_folder(tmp_path_factory, "bodyimage-state-fuzz-")
    built: dict = {}
    new_plant, new_replay = learning.LearningRun.new_plant, learning.LearningRun.new_replay

    def shared_plant(self):
        if "plant" not in built:
            built["plant"] = new_plant(self)
            built["pristine"] = snapshot.capture(built["plant"])
        built["used"] = True
        return built["plant"]

    def fresh_replay(self):
        if "replay" not in built:
            built["replay"] = new_replay(self)
        return built["replay"].fresh_copy(0)  # the samples and their trees are not changed

    def reset() -> None:
        if built.pop("used", False):
            try:
                snapshot.restore(built["plant"], built["pristine"])
            except Exception:  # noqa: BLE001 - damaged beyond its pristine state: build anew
                built.pop("plant").close()

    try:
        with pytest.MonkeyPatch.context() as mp:
            stub_long_work(mp, LearningRun=learning.LearningRun, steer_and_record=_steer_stub)
            mp.setattr(learning.LearningRun, "run", _resume_only)
            mp.setattr(learning.LearningRun, "new_plant", shared_plant)
            mp.setattr(learning.LearningRun, "new_replay", fresh_replay)
            yield root, smallest_learning_run, cache_dir(request), reset
        if "plant" in built:
            built["plant"].close()
    finally:  # also when the setup fails
        shutil.rmtree(root, ignore_errors=True)


# ---------------------------------------------------------------------- the damage

#: Values put in place of one value of a JSON document (plus a nesting too deep to read).
HOSTILE = [
    float("nan"),
    float("inf"),
    float("-inf"),
    1e308,
    -1e308,
    10**400,
    -(10**20),
    -1,
    0,
    2**63,
    0.5,
    "",
    "x" * 1000,
    "left_elbow_pitch",
    None,
    True,
    [],
    {},
    [[1.0, 2.0]],
    {"a": 1},
]
DEEP = "\x00deep\x00"  # replaced by 10,000 nested arrays once the document is written
TOKENS = ["nan", "inf", "-inf", "1e999", "-1e999", "", "x", "1" * 400, "-1", "1e308", '"', "0x10"]


def _paths(node, prefix=()):
    """Every path to a node of a JSON document (keys and indices)."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


def _set(node, path, value, delete: bool):
    if not path:
        return value
    parent = node
    for key in path[:-1]:
        parent = parent[key]
    if delete and isinstance(parent, dict):
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    return node


def _json_edit(draw, payload: bytes) -> bytes:
    doc = json.loads(payload)
    paths = list(_paths(doc))
    path = paths[draw(st.integers(0, len(paths) - 1))]
    value = draw(st.sampled_from([*HOSTILE, DEEP]))
    doc = _set(doc, path, copy.deepcopy(value), draw(st.integers(0, 5)) == 0)
    text = json.dumps(doc, allow_nan=True)  # NaN and Infinity are written as Python reads them
    return text.replace(json.dumps(DEEP), "[" * 10_000 + "]" * 10_000).encode()


def _array_edit(draw, a: np.ndarray):
    """``a`` with one hostile change: a non-finite or extreme element, another shape or type."""
    how = draw(st.sampled_from(["element", "element", "shape", "empty", "type", "scalar"]))
    if how == "element" and a.size and a.dtype.kind in "fiub":
        b = a.copy().reshape(-1)
        i = draw(st.integers(0, a.size - 1))
        if a.dtype.kind == "f":
            b[i] = draw(st.sampled_from([np.nan, np.inf, -np.inf, 1e308, -1e30]))
        elif a.dtype.kind in "iu":
            b[i] = draw(st.sampled_from([-1, np.iinfo(a.dtype).max, np.iinfo(a.dtype).min, 0]))
        else:
            b[i] = not b[i]
        return b.reshape(a.shape)
    if how == "shape":
        flat = a.reshape(-1)
        return np.concatenate([flat, flat[:1]]) if a.size else np.zeros(3, dtype=a.dtype)
    if how == "empty":
        return a.reshape(-1)[:0]
    if how == "type":
        return a.astype(str) if a.dtype.kind != "U" else np.zeros(a.shape)
    return np.array(draw(st.sampled_from([np.nan, 7, "x"])))


def _npz_edit(draw, payload: bytes) -> bytes:
    with np.load(io.BytesIO(payload), allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    key = draw(st.sampled_from(sorted(arrays)))
    what = draw(st.sampled_from(["array", "array", "array", "drop", "add"]))
    if what == "drop":
        del arrays[key]
    elif what == "add":
        arrays["extra"] = np.zeros(3)
    else:
        arrays[key] = _array_edit(draw, arrays[key])
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _tensor_edit(draw, t: torch.Tensor):
    how = draw(st.sampled_from(["element", "element", "shape", "type", "other"]))
    if how == "element" and t.numel() and t.is_floating_point():
        t = t.clone().reshape(-1)
        t[draw(st.integers(0, t.numel() - 1))] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
        return t
    if how == "shape":
        return torch.cat([t.reshape(-1), t.reshape(-1)[:1]]) if t.numel() else torch.zeros(2)
    if how == "type":
        return t.to(torch.int64)
    return draw(st.sampled_from([7, "x", [1.0], None]))


def _pt_edit(draw, payload: bytes) -> bytes:
    state = torch.load(io.BytesIO(payload), weights_only=True)
    tensors = state.get("tensors", state) if isinstance(state, dict) else state
    if "meta" in state and draw(st.booleans()):  # the optimizer's structure, as JSON
        state["meta"] = _json_edit(draw, state["meta"].encode()).decode()
    elif tensors:
        key = draw(st.sampled_from(sorted(tensors)))
        if draw(st.integers(0, 5)) == 0:
            del tensors[key]
        else:
            tensors[key] = _tensor_edit(draw, tensors[key])
    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


def _csv_edit(draw, payload: bytes) -> bytes:
    lines = payload.decode().split("\n")
    row = draw(st.integers(0, len(lines) - 1))
    cells = lines[row].split(",")
    col = draw(st.integers(0, len(cells) - 1))
    how = draw(st.sampled_from(["cell", "cell", "drop", "add", "row"]))
    if how == "cell":
        cells[col] = draw(st.sampled_from(TOKENS))
    elif how == "drop":
        del cells[col]
    elif how == "add":
        cells.insert(col, draw(st.sampled_from(TOKENS)))
    lines[row] = ",".join(cells)
    if how == "row":
        lines.insert(row, lines[row])
    return "\n".join(lines).encode()


EDITS = {".json": _json_edit, ".npz": _npz_edit, ".pt": _pt_edit, ".csv": _csv_edit}
MUTATIONS = ["flip", "truncate", "empty", "replace", "append", "edit", "edit", "edit"]


def _damage(draw, path: Path, others: list[Path]) -> str:
    """Damage the file ``path`` in place; what was done, for the failure's report."""
    payload = path.read_bytes()
    how = draw(st.sampled_from(MUTATIONS))
    if how == "edit" and path.suffix not in EDITS:
        how = "flip"
    if how == "flip":
        data = bytearray(payload)
        for _ in range(draw(st.integers(1, 8))):
            data[draw(st.integers(0, len(data) - 1))] ^= draw(st.integers(1, 255))
        new = bytes(data)
    elif how == "truncate":
        new = payload[: draw(st.integers(0, len(payload) - 1))]
    elif how == "empty":
        new = b""
    elif how == "replace":
        other = draw(st.sampled_from(others))
        new, how = other.read_bytes(), f"replace by {other.name}"
    elif how == "append":
        new = payload + draw(
            st.one_of(st.binary(min_size=1, max_size=64), st.sampled_from([b"\x00" * 4096, b"{}"]))
        )
    else:
        new = EDITS[path.suffix](draw, payload)
    path.write_bytes(new)
    return how


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _sign_weights(folder: Path) -> None:
    """Record the (damaged) weights' SHA-256 in ``body_image.json``, where it is still JSON."""
    js = folder / "body_image.json"
    try:
        meta = json.loads(js.read_bytes())
        meta["weights_sha256"] = _sha256((folder / "body_image.pt").read_bytes())
    except (ValueError, TypeError, KeyError, IndexError):
        return
    js.write_text(json.dumps(meta, allow_nan=True))


def _sign_manifest(checkpoint: Path) -> None:
    """Record every file's size and SHA-256 in the manifest, where it is still JSON."""
    path = checkpoint / MANIFEST
    try:
        manifest = json.loads(path.read_bytes())
        files = manifest["files"]
        for name in list(files):
            data = (checkpoint / name).read_bytes()
            files[name] = {"bytes": len(data), "sha256": _sha256(data)}
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, OSError):
        return
    path.write_text(json.dumps(manifest, allow_nan=True))


def _contents(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in folder.rglob("*")
        if p.is_file() and not p.is_symlink()
    }


# ---------------------------------------------------------------------- what a load must give


def _finite_image(image) -> None:
    """Every weight, normalisation constant and servo offset of ``image`` is finite."""
    for name, net in image.networks.items():
        for key, tensor in [*net.named_parameters(), *net.named_buffers()]:
            assert torch.isfinite(tensor).all(), f"{name}.{key} is not finite"
    assert np.isfinite(image.servo_offsets).all(), image.servo_offsets


def _finite_run(run) -> None:
    _finite_image(run.image)
    if run.fast is not None:
        _finite_image(run.fast)
    teacher = run.teacher
    valid = teacher.valid.any(axis=1)
    for key in ("lengths", "tensions", "qpos"):
        assert np.isfinite(getattr(teacher, key)[valid]).all(), f"teacher {key} not finite"


def _names_the_file(line: str, damaged: str) -> None:
    """A refusal names the damaged file, or the file it was checked against."""
    checked_against = {
        "body_image.pt": ("body_image.json",),  # the weights' checksum, their shapes
        "body_image.json": ("body_image.pt",),
        "teacher_data.npz": ("learning_state.json",),  # the counters that count its samples
        "trace.csv": ("learning_state.json",),
        "learning_state.json": ("teacher_data.npz", "trace.csv", MANIFEST),
        MANIFEST: ("learning_state.json",),  # the posture count it records
    }
    names = (damaged, *checked_against.get(damaged, ()))
    assert any(name in line for name in names), (damaged, line)


# ---------------------------------------------------------------------- the tests


def _one_case(data, sandbox, folder_files: tuple[str, ...] | None, argv) -> None:
    root, finished, cache, reset = sandbox
    case = root / "case"
    shutil.rmtree(case, ignore_errors=True)
    shutil.copytree(finished, case, symlinks=True)
    checkpoint = case / CHECKPOINT
    if folder_files is None:  # a file of the checkpoint
        names = sorted(p.name for p in checkpoint.iterdir())
        where = checkpoint
    else:
        names, where = list(folder_files), case
    name = data.draw(st.sampled_from(names), label="file")
    target = where / name
    others = sorted(
        p for p in [*case.iterdir(), *checkpoint.iterdir()] if p.is_file() and p.name != name
    )
    how = _damage(data.draw, target, others)
    if data.draw(st.integers(0, 6), label="signed") > 0:  # most often, as an attacker would
        if name == "body_image.pt":
            _sign_weights(where)
        if folder_files is None and name != MANIFEST:
            _sign_manifest(checkpoint)
    before = _contents(case)
    Loaded.image = Loaded.run = None
    try:
        result = runner.invoke(app, [*argv(case), "--cache", str(cache)])
        line = outcome(result)
        if line is None:
            if folder_files is None:
                _finite_run(Loaded.run)
            else:
                _finite_image(Loaded.image)
        else:
            _names_the_file(line, name)
        assert _contents(case) == before, how  # nothing is written, nothing destroyed
        assert temporaries(root) == []
        assert not (root / "steer-out").exists()
    finally:
        reset()


def _fuzz(sandbox, cases: int, files, argv) -> None:
    """``cases`` damaged copies of the sandbox's files (``files``; None: the checkpoint's),
    each given to the command ``argv(case folder)``; every one is run."""
    ran = 0

    @settings(
        max_examples=cases,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(data=st.data())
    def one(data):
        nonlocal ran
        ran += 1
        _one_case(data, sandbox, files, argv)

    one()
    assert ran >= cases


def test_a_damaged_body_image_is_refused_or_finite(sandbox):
    out = sandbox[0] / "steer-out"
    _fuzz(
        sandbox,
        BODY_IMAGE_CASES,
        BODY_IMAGE_FILES,
        lambda case: ["steer", "--body-image", str(case), "-o", str(out)],
    )


def test_a_damaged_checkpoint_is_refused_or_finite(sandbox):
    _fuzz(
        sandbox,
        CHECKPOINT_CASES,
        None,
        lambda case: [*SMALLEST_RUN, "-o", str(case), "--resume"],
    )


def test_the_pristine_copy_loads(sandbox):
    """The fuzzing's starting point: the untouched folder resumes and its image loads."""
    root, finished, cache, reset = sandbox
    case = root / "pristine"
    shutil.copytree(finished, case, symlinks=True)
    try:
        argv = [*SMALLEST_RUN, "-o", str(case), "--resume", "--cache", str(cache)]
        assert outcome(runner.invoke(app, argv)) is None
        _finite_run(Loaded.run)
        argv = ["steer", "--body-image", str(case), "-o", str(root / "steer-out")]
        assert outcome(runner.invoke(app, [*argv, "--cache", str(cache)])) is None
        _finite_image(Loaded.image)
    finally:
        reset()
        shutil.rmtree(case)
    assert temporaries(root) == []
