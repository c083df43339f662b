"""Hand targets that are too big, too far or too long (issue 30, rows 2, 4, 8 and 12).

- Row 2: a JSON targets file is read in chunks up to a bound on its size, a JSON Lines line up to
  a bound on its length; an endless input (a FIFO or a pipe fed zeros, /dev/zero) is refused in
  bounded memory, with one line naming the file and the bound.
- Row 4: quaternions are normalised without overflow; positions farther than 10 m from the body
  frame's origin, or numbers too large for a float, are refused in one line (no NumPy warning).
- Row 8: an error quotes at most an 80-character excerpt of a bad value.
- Row 12: an error in a JSON Lines input names the file and the line (blank lines count), as
  docs/formats.md promises; in a JSON document, the file and the target.

Every subprocess runs under a timeout and a memory watchdog, so a regression fails the test
instead of filling the machine's memory.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from bodyimage import formats
from bodyimage.cli import app
from bodyimage.exceptions import InvalidInputError
from bodyimage.formats import validate
from bodyimage.posture import files
from bodyimage.posture import target as target_module
from bodyimage.posture.target import HandTarget
from cli_helpers import failed
from fuzz_helpers import Zeros, run_watched
from robot_files import OTHER_TOML

runner = CliRunner()
GOOD = {"arm": "left", "position": [0.3, 0.2, -0.2]}
#: The documented bounds (docs/formats.md): a JSON targets file's size, a JSON Lines line's length.
DOCUMENT_BYTES = 16 << 20
LINE_CHARS = 65536
#: An error line is at most this much longer than the input's name (each quoted value is an
#: excerpt of at most formats.EXCERPT_CHARS).
LINE_BUDGET = 400


def run_ik(tmp_path: Path, target: Path | str, *extra: str):
    out = tmp_path / "r.json"
    return runner.invoke(app, ["ik", "--input", str(target), "-o", str(out), *extra]), out


def short_failure(res, path, *words) -> str:
    line = failed(res, str(path), *words)
    assert len(line) < LINE_BUDGET + len(str(path)), len(line)
    assert not line.startswith("error: unexpected"), line  # an error the CLI did not foresee
    return line


# ---------------------------------------------------------------------- row 2: sizes


def test_bounds_are_far_above_real_targets():
    one = json.dumps({"arm": "right", "position": [0.1 / 3] * 3, "quaternion": [0.1 / 3] * 4})
    assert len(one) < 250
    assert (files.MAX_DOCUMENT_BYTES, files.MAX_LINE_CHARS) == (DOCUMENT_BYTES, LINE_CHARS)
    assert files.MAX_LINE_CHARS >= 100 * len(one)
    # More targets than a single process solves in a quarter of an hour (~20 ms each), indented.
    pretty = json.dumps({"targets": [json.loads(one)]}, indent=2)
    assert files.MAX_DOCUMENT_BYTES >= (900 / 0.02) * len(pretty)
    assert files.MAX_DOCUMENT_BYTES <= 256 << 20  # and held in memory, parsed, stays < ~1 GB


def test_a_json_file_over_the_bound_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / "big.json"
    with path.open("wb") as f:  # sparse: no time or disk spent on it
        f.truncate(DOCUMENT_BYTES + 1)
    res, out = run_ik(tmp_path, path)
    short_failure(res, path, "16 MiB", "JSON Lines")
    assert not out.exists()


def test_the_document_bound_is_exact(tmp_path, monkeypatch):
    monkeypatch.setattr(files, "MAX_DOCUMENT_BYTES", 1000)
    text = json.dumps({"targets": [GOOD]})
    at = tmp_path / "at.json"
    at.write_text(text + " " * (1000 - len(text)))
    res, out = run_ik(tmp_path, at)
    assert res.exit_code == 0, res.output
    over = tmp_path / "over.json"
    over.write_text(text + " " * (1001 - len(text)))
    short_failure(run_ik(tmp_path, over, "--overwrite")[0], over, "1000 bytes")


def test_a_json_lines_line_over_the_bound_is_named(tmp_path):
    path = tmp_path / "t.jsonl"
    long = json.dumps({**GOOD, "position": [0.3, 0.2, -0.2] + [0.0] * LINE_CHARS})
    path.write_text(json.dumps(GOOD) + "\n\n" + long + "\n")
    res, out = run_ik(tmp_path, path)
    short_failure(res, path, "line 3", f"{LINE_CHARS} characters")
    assert not out.exists()


def test_the_line_bound_is_exact(tmp_path, monkeypatch):
    line = json.dumps(GOOD)
    monkeypatch.setattr(files, "MAX_LINE_CHARS", len(line) + 1)  # the newline counts
    path = tmp_path / "t.jsonl"
    path.write_text(f"{line}\n{line}\n")
    assert run_ik(tmp_path, path)[0].exit_code == 0
    path.write_text(f"{line}\n {line}\n")
    short_failure(run_ik(tmp_path, path, "--overwrite")[0], path, "line 2")
    path.write_text(f"{line}\n{line} ")  # no newline at the end: at the bound
    assert run_ik(tmp_path, path, "--overwrite")[0].exit_code == 0
    path.write_text(f"{line}\n{line}  ")
    short_failure(run_ik(tmp_path, path, "--overwrite")[0], path, "line 2")


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    """Peak resident memory of an ``ik`` that reads a one-line file and refuses it (imports,
    robot and solver: what every run below costs before it reads its input)."""
    folder = tmp_path_factory.mktemp("baseline")
    (folder / "t.json").write_text("[]")
    status, err, peak, killed = run_watched(["ik", "--input", "t.json", "-o", "r.json"], folder)
    assert killed is None and status == 2, err
    return peak


needs_proc = pytest.mark.skipif(
    not Path("/proc/self/status").exists() or not hasattr(os, "mkfifo"),
    reason="needs /proc and FIFOs (Linux)",
)


@needs_proc
@pytest.mark.parametrize(
    ("name", "bound", "words"),
    [
        ("zeros", "MAX_DOCUMENT_BYTES", ["16 MiB"]),
        ("zeros.jsonl", "MAX_LINE_CHARS", ["line 1", "characters"]),
    ],
)
def test_an_endless_fifo_is_refused_in_bounded_memory(tmp_path, baseline, name, bound, words):
    fifo = tmp_path / name
    os.mkfifo(fifo)
    zeros = Zeros(lambda: os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
    try:
        status, err, peak, killed = run_watched(["ik", "--input", name, "-o", "r.json"], tmp_path)
    finally:
        zeros.stop()
    assert killed is None, (killed, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert status == 2 and len(lines) == 1, err
    assert name in lines[0] and all(w in lines[0] for w in words), lines[0]
    grew = peak - baseline
    assert grew < getattr(files, bound) + (64 << 20), (grew >> 20, "MiB")
    assert not (tmp_path / "r.json").exists()


@needs_proc
def test_endless_standard_input_is_refused_in_bounded_memory(tmp_path, baseline):
    def feed(proc):
        fd = proc.stdin.fileno()
        os.set_blocking(fd, False)
        return Zeros(lambda: fd)

    status, err, peak, killed = run_watched(
        ["ik", "--input", "-", "-o", "r.jsonl"], tmp_path, stdin=feed
    )
    assert killed is None, (killed, err)
    assert status == 2 and "standard input line 1" in err and "characters" in err, err
    assert peak - baseline < files.MAX_LINE_CHARS + (64 << 20)


@needs_proc
@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_dev_zero_as_in_the_issue(tmp_path, baseline):
    """``bodyimage ik --input /dev/zero -o r.json`` grew to 11 GB; now refused at the bound."""
    status, err, peak, killed = run_watched(
        ["ik", "--input", "/dev/zero", "-o", "r.json"], tmp_path
    )
    assert killed is None, (killed, err)
    assert status == 2 and "/dev/zero" in err and "16 MiB" in err, err
    assert peak - baseline < files.MAX_DOCUMENT_BYTES + (64 << 20)


# ---------------------------------------------------------------------- row 4: big numbers


def test_quaternions_are_normalised_without_overflow():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for big in ([1e308, 1e308, 0, 0], [1.7e308, -1.7e308, 1.7e308, 1.7e308]):
            t = HandTarget("left", [0.3, 0.2, -0.2], big)
            expected = np.sign(big) * (np.abs(big) > 0) / np.sqrt(np.count_nonzero(big))
            np.testing.assert_allclose(t.quaternion, expected, atol=1e-15)
        small = HandTarget("left", [0.3, 0.2, -0.2], [3e-9, 0, 0, -4e-9])
        np.testing.assert_allclose(small.quaternion, [0.6, 0, 0, -0.8], rtol=1e-15)
    for zero in ([0, 0, 0, 0], [5e-324, 0, 0, 0], [5e-10, 0, 5e-10, 0]):  # norm below 1e-9
        with pytest.raises(InvalidInputError, match="zero norm"):
            HandTarget("left", [0.3, 0.2, -0.2], zero)


def test_a_huge_quaternion_gives_the_result_of_the_same_rotation(tmp_path):
    results = []
    for i, quat in enumerate(([1e308, 1e308, 0, 0], [1, 1, 0, 0])):
        path = tmp_path / f"t{i}.json"
        path.write_text(json.dumps({"targets": [{**GOOD, "quaternion": quat}]}))
        out = tmp_path / f"r{i}.json"
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            res = runner.invoke(app, ["ik", "--input", str(path), "-o", str(out)])
        assert res.exit_code == 0, res.output
        (r,) = json.loads(out.read_text())["results"]
        results.append((r["joint_angles_rad"], r["orientation_error_rad"], r["failure"]))
    assert results[0] == results[1]


@pytest.mark.parametrize(
    "position",
    [[1e308, 0.2, -0.2], [10.5, 0.0, 0.0], [6.0, 6.0, 6.0], [0.0, -1e300, 1e300]],
)
def test_positions_beyond_the_reach_bound_are_refused(tmp_path, position):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidInputError, match="target: field 'position'.* 10 m"):
            HandTarget.from_dict({"arm": "left", "position": position})
        path = tmp_path / "t.json"
        path.write_text(json.dumps({"targets": [GOOD, {"arm": "left", "position": position}]}))
        res, out = run_ik(tmp_path, path)
    short_failure(res, path, "target 1", "position", "10 m")
    assert not out.exists()


def test_positions_within_the_bound_are_kept():
    assert target_module.MAX_REACH_M == 10.0
    for position in ([9.99, 0, 0], [0, 0, -10.0], [5.7, 5.7, 5.7]):
        target = HandTarget.from_dict({"arm": "right", "position": position})
        np.testing.assert_array_equal(target.position, position)
    # Targets made in code (vision's estimates) are not bounded: one far off is "not reached".
    np.testing.assert_array_equal(HandTarget("left", [20.0, 0, 0]).position, [20.0, 0, 0])


@pytest.mark.parametrize("digits", [400, 5000])
@pytest.mark.parametrize("suffix", [".json", ".jsonl"])
def test_integers_too_large_for_a_float_are_refused(tmp_path, digits, suffix):
    big = "1" + "0" * digits
    target = '{"arm": "left", "position": [' + big + ", 0, 0]}"
    path = tmp_path / f"t{suffix}"
    path.write_text(target + "\n" if suffix == ".jsonl" else '{"targets": [' + target + "]}")
    res, out = run_ik(tmp_path, path)
    where = ["line 1"] if suffix == ".jsonl" else []
    # Beyond Python's 4300 digits the parser refuses the number; below, the target's field does.
    short_failure(res, path, *where, "4300 digits" if digits > 4300 else "position")
    assert not out.exists()


# ---------------------------------------------------------------------- row 8: excerpts


def test_excerpt_is_bounded():
    assert formats.excerpt("abc") == "'abc'"
    assert formats.excerpt([0.5, 1]) == "[0.5, 1]"
    long = formats.excerpt("x" * 10**7)
    assert len(long) == formats.EXCERPT_CHARS and long.endswith("…") and long.startswith("'xxx")
    assert len(formats.excerpt(list(range(10**6)))) <= formats.EXCERPT_CHARS
    assert len(formats.excerpt({"k" * 500: ["v" * 500] * 500})) <= formats.EXCERPT_CHARS


def test_a_10_mb_position_string_gives_a_short_error(tmp_path):
    # Issue 30's row 8 was a 20 MB string; a document that large is now refused by its size
    # (above), so the string that reaches the field's check is 10 MB.
    path = tmp_path / "t.json"
    path.write_text(json.dumps({"targets": [{"arm": "left", "position": "x" * 10_000_000}]}))
    res, _ = run_ik(tmp_path, path)
    line = short_failure(res, path, "target 0", "position", "…")
    assert "x" * formats.EXCERPT_CHARS not in line


@pytest.mark.parametrize(
    "target",
    [
        {"arm": "a" * 50_000, "position": [0.3, 0.2, -0.2]},
        {**GOOD, "quaternion": "q" * 50_000},
        {**GOOD, "position": [0.0] * 20_000},
        {**GOOD, "position": [0.3, "p" * 50_000, 0.2]},
        {**GOOD, "f" * 50_000: 1},
        {**GOOD, **{f"extra{i}": i for i in range(3000)}},
    ],
)
@pytest.mark.parametrize("suffix", [".json", ".jsonl"])
def test_long_bad_values_are_quoted_by_an_excerpt(tmp_path, target, suffix):
    path = tmp_path / f"t{suffix}"
    if suffix == ".jsonl":
        path.write_text(json.dumps(GOOD) + "\n" + json.dumps(target) + "\n")
    else:
        path.write_text(json.dumps({"targets": [GOOD, target]}))
    res, _ = run_ik(tmp_path, path)
    short_failure(res, path, "line 2" if suffix == ".jsonl" else "target 1")


def test_schema_errors_quote_an_excerpt():
    with pytest.raises(InvalidInputError) as err:
        validate({"targets": [{"arm": "a" * 10**6, "position": [0, 0, 0]}]}, "ik_targets", "t")
    message = str(err.value)
    assert len(message) < LINE_BUDGET and "…" in message and "targets/0/arm" in message
    assert "is not one of" in message


# ---------------------------------------------------------------------- row 12: lines


@pytest.mark.parametrize(
    ("bad", "words"),
    [
        ({**GOOD, "quaternion": [0, 0, 0, 0]}, ["quaternion", "zero norm"]),
        ({**GOOD, "position": [1e308, 0, 0]}, ["position", "10 m"]),
        ({"arm": "left", "position": [0.3, 0.2]}, ["position"]),
    ],
)
def test_a_json_lines_error_names_the_line_not_the_target(tmp_path, bad, words):
    path = tmp_path / "t.jsonl"
    # Line 2 is blank: it counts as a line but not as a target (line 4 is target 2).
    path.write_text(f"{json.dumps(GOOD)}\n\n{json.dumps(GOOD)}\n{json.dumps(bad)}\n")
    res, out = run_ik(tmp_path, path)
    line = short_failure(res, path, *words)
    assert f"{path} line 4: " in line, line
    assert "target 2" not in line
    assert not out.exists()


def test_an_arm_the_robot_lacks_is_named_by_its_line(tmp_path):
    right = {"arm": "right", "position": [0.3, -0.2, -0.1]}
    path = tmp_path / "t.jsonl"
    path.write_text(f"{json.dumps(right)}\n\n{json.dumps(right)}\n{json.dumps(GOOD)}\n")
    out = tmp_path / "r.json"
    argv = ["--robot", str(OTHER_TOML), "ik", "--input", str(path), "-o", str(out)]
    res = runner.invoke(app, argv)
    line = short_failure(res, path, "'arm' must be 'right'", "'left'")
    assert f"{path} line 4: " in line and "target 2" not in line, line
    assert not out.exists()


def test_a_json_document_error_names_the_file_and_the_target(tmp_path):
    path = tmp_path / "t.json"
    bad = {**GOOD, "quaternion": [0, 0, 0, 0]}
    path.write_text(json.dumps({"targets": [GOOD, GOOD, bad]}))
    line = short_failure(run_ik(tmp_path, path)[0], path)
    assert f"{path}: target 2: field 'quaternion'" in line, line
