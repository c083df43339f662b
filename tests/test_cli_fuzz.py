"""Fuzzing the command line (docs/architecture.md, "Files and failures").

Hypothesis drives ``ik`` (random and hostile targets files, options and output paths) and the
option parsing of every command. Whatever comes in: exit status 0 or 2, never a traceback, an
error is one line on stderr, no temporary file is left behind, and on failure an existing output
file and the input are untouched. The long-running work behind ``learn``, ``steer``, ``demo``,
``table1``, ``sweep`` and ``model render`` is replaced by a stub that exits 0 once the command
line has been checked: only parsing and validation are fuzzed, not the physics.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from bodyimage.cli import app
from fuzz_helpers import outcome, ram_folder, stub_long_work, temporaries

IK_CASES = 1100
OPTION_CASES = 1000
EXISTING = b'{"keep": "me"}\n'

runner = CliRunner()


FIXED = {
    "targets.json": b'{"targets": [{"arm": "left", "position": [0.25, 0.2, -0.1]}]}',
    "existing.json": EXISTING,
    "plain_file": b"not a folder",
}


def _reset(root: Path) -> None:
    """The sandbox's files as they were (a successful command may have replaced one, or
    written ``new_out``, which would turn a later case's ``new_out/deeper/...`` into a path
    under a file)."""
    for name, data in FIXED.items():
        (root / name).write_bytes(data)
    made = root / "new_out"
    if made.is_dir() and not made.is_symlink():
        shutil.rmtree(made)
    elif made.exists() or made.is_symlink():
        made.unlink()


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory):
    """A folder with an input, an existing output, a folder and a plain file; the work stubbed."""
    root = ram_folder(tmp_path_factory, "bodyimage-fuzz-")
    (root / "folder").mkdir()
    _reset(root)
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        stub_long_work(mp)
        yield root
    shutil.rmtree(root, ignore_errors=True)


HOSTILE = [
    "",
    "-1",
    "-0",
    "0",
    "1",
    "nan",
    "inf",
    "-inf",
    "1e309",
    "99999999999999999999999",
    "0x10",
    "[bold]",
    "[w, x, y, z]",
    "[/]",
    "--",
    "-",
    "--help-not",
    "\x00",
    "é ü 漢字",
    "x" * 300,
]
PATHS = [
    "new_out",
    "new_out/deeper/result.json",
    "existing.json",
    "folder",
    "plain_file",
    "plain_file/below",
    "targets.json",
    "/proc/x/out",
    "[bold]out[/]",
    "with space/[w, x]",
    "",
    ".",
    "a" * 300,
]
numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1.0, 1.0),
    st.integers(-(10**30), 10**30),
)
texts = st.one_of(st.sampled_from(HOSTILE), st.text(max_size=20))
values = st.one_of(numbers.map(repr), texts)


def _json_value():
    scalar = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=10))
    return st.recursive(
        scalar,
        lambda inner: st.one_of(
            st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=4)
        ),
        max_leaves=12,
    )


def _target():
    vec = lambda n: st.one_of(  # noqa: E731
        st.lists(st.floats(-0.6, 0.6), min_size=n, max_size=n),
        st.lists(numbers, min_size=0, max_size=n + 1),
        _json_value(),
    )
    fields = {
        "arm": st.one_of(st.sampled_from(["left", "right"]), _json_value()),
        "position": vec(3),
        "quaternion": vec(4),
        "extra": _json_value(),
    }
    return st.fixed_dictionaries(
        {},
        optional=fields,
    ).filter(lambda d: "extra" not in d or len(d) > 1)


def _encode(obj) -> bytes:
    return json.dumps(obj, allow_nan=True).encode()


targets_files = st.one_of(
    st.lists(_target(), max_size=3).map(lambda t: _encode({"targets": t})),
    _json_value().map(_encode),
    st.binary(max_size=40),
    st.lists(_target(), min_size=1, max_size=2).map(
        lambda t: _encode({"targets": t})[: max(1, len(_encode({"targets": t})) // 2)]
    ),
)


#: Targets as JSON Lines: one target (or any JSON value, or broken text) a line.
target_lines = st.one_of(
    st.lists(st.one_of(_target(), _json_value()), max_size=3).map(
        lambda lines: b"".join(_encode(t) + b"\n" for t in lines)
    ),
    st.binary(max_size=40),
)


def _count_targets(content: bytes, name: str) -> int:
    """How many targets a successfully read input held."""
    if name.endswith(".jsonl"):
        return sum(1 for line in content.decode().splitlines() if line.strip())
    return len(json.loads(content)["targets"])


@st.composite
def ik_cases(draw):
    argv = ["ik"]
    lines = draw(st.integers(0, 3)) == 0
    content = draw(target_lines if lines else targets_files)
    flags = draw(st.sets(st.sampled_from(["--no-scapula", "--strict-rhythm", "--overwrite"])))
    argv += sorted(flags)
    if draw(st.booleans()):
        argv += ["--rhythm-ratio", draw(values)]
    output = draw(st.one_of(st.sampled_from(PATHS), st.just("result.json")))
    if draw(st.integers(0, 9)):
        argv += ["--input", "input.jsonl" if lines else "input.json"]
    if draw(st.integers(0, 9)):
        argv += ["--output", output]
    return content, argv


def _read(path: Path) -> bytes | None:
    """The file's bytes, or None if there is no readable file there."""
    try:
        return path.read_bytes()
    except (OSError, ValueError):
        return None


def _invariants(result, root: Path) -> None:
    """What every invocation must satisfy, whatever its input."""
    if result.exit_code == 2 and result.output.startswith("Usage:"):  # the help
        return
    if outcome(result) is not None:
        for name, data in FIXED.items():
            assert (root / name).read_bytes() == data, name
    assert temporaries(root) == []


def test_ik_with_random_and_hostile_input(sandbox):
    ran = 0

    @settings(
        max_examples=IK_CASES,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    )
    @given(case=ik_cases())
    def one(case):
        nonlocal ran
        ran += 1
        content, argv = case
        _reset(sandbox)
        name = argv[argv.index("--input") + 1] if "--input" in argv else "input.json"
        (sandbox / name).write_bytes(content)
        before = {p: p.read_bytes() for p in (sandbox / "existing.json", sandbox / name)}
        output = Path(argv[argv.index("--output") + 1]) if "--output" in argv else None
        result_before = _read(output) if output is not None else None
        result = runner.invoke(app, argv)
        _invariants(result, sandbox)
        if "--input" in argv:
            assert (sandbox / name).read_bytes() == content  # never overwritten
        if result.exit_code == 0:
            written = json.loads(output.read_text())
            assert len(written["results"]) == _count_targets(content, name)
            for r in written["results"]:
                assert math.isfinite(r["position_error_m"])
        else:
            for path, data in before.items():
                assert path.read_bytes() == data
            if result_before is not None:
                assert _read(output) == result_before
        if output is not None and output.name == "result.json":
            output.unlink(missing_ok=True)

    one()
    assert ran >= IK_CASES


OPTIONS = {
    ("learn",): {
        "--seed": values,
        "--postures": values,
        "--output": st.sampled_from(PATHS),
        "--per-round": values,
        "--relative-to": st.one_of(st.sampled_from(["object", "camera"]), texts),
        "--cache": st.sampled_from(PATHS),
        "--severity": values,
        "--resume": None,
        "--no-resume": None,
    },
    ("steer",): {
        "--seed": values,
        "--body-image": st.one_of(st.just("geometric"), st.sampled_from(PATHS), texts),
        "--amplitude-deg": values,
        "--cycles": values,
        "--output": st.sampled_from(PATHS),
        "--overwrite": None,
        "--cache": st.sampled_from(PATHS),
        "--severity": values,
    },
    ("demo",): {
        "--seed": values,
        "--output": st.sampled_from(PATHS),
        "--overwrite": None,
        "--quick": None,
        "--cache": st.sampled_from(PATHS),
        "--severity": values,
    },
    ("table1",): {"--output": st.sampled_from(PATHS), "--overwrite": None},
    ("sweep",): {
        "--seeds": st.one_of(st.sampled_from(["0-3", "1,2", "5"]), texts),
        "--condition": st.one_of(st.sampled_from(["paper", "camera-relative"]), texts),
        "--severity": values,
        "--postures": values,
        "--amplitude-deg": values,
        "--workers": values,
        "--backend": st.one_of(st.sampled_from(["local", "ray"]), texts),
        "--output": st.sampled_from(PATHS),
        "--quick": None,
    },
    ("ik",): {
        "--input": st.sampled_from(PATHS),
        "--output": st.sampled_from(PATHS),
        "--rhythm-ratio": values,
        "--no-scapula": None,
        "--strict-rhythm": None,
        "--overwrite": None,
    },
    ("model", "info"): {"--model": st.sampled_from(PATHS)},
    ("model", "render"): {
        "--output": st.sampled_from(PATHS),
        "--keyframe": st.one_of(st.sampled_from(["home", "initial"]), texts),
        "--width": values,
        "--height": values,
    },
    (): {"--debug-not": None, "--version-not": None},
}


@st.composite
def command_lines(draw):
    command = draw(st.sampled_from(sorted(OPTIONS)))
    options = OPTIONS[command]
    argv = list(command)
    if command == ("model", "info"):  # the packaged model's tables are covered elsewhere (0.1 s)
        argv += ["--model", draw(st.sampled_from(PATHS))]
    for name in draw(st.lists(st.sampled_from(sorted(options)), max_size=6)):
        argv.append(name)
        strategy = options[name]
        if strategy is not None:
            argv.append(draw(strategy))
    if draw(st.integers(0, 7)) == 0:  # a stray token somewhere
        argv.insert(draw(st.integers(0, len(argv))), draw(texts))
    return argv


def test_option_parsing_of_every_command(sandbox):
    ran = 0

    @settings(
        max_examples=OPTION_CASES, deadline=None, suppress_health_check=[HealthCheck.too_slow]
    )
    @given(argv=command_lines())
    def one(argv):
        nonlocal ran
        ran += 1
        _reset(sandbox)
        result = runner.invoke(app, argv)
        _invariants(result, sandbox)
        if result.exit_code != 0:
            for name, data in FIXED.items():
                assert (sandbox / name).read_bytes() == data, name

    one()
    assert ran >= OPTION_CASES
