"""`bodyimage ik` on JSON Lines: results as they are solved, in constant memory, on several
processes with the same results, and bad lines named by their number."""

from __future__ import annotations

import json
import tracemalloc

import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.formats import validate
from bodyimage.posture import files
from bodyimage.posture.ik import HandIK
from bodyimage.posture.target import fk_targets
from bodyimage.robot.model import RobotModel
from cli_helpers import failed

runner = CliRunner()


@pytest.fixture(scope="module")
def entries():
    targets, _ = fk_targets(RobotModel(), 12, seed=4)
    out = [{"arm": t.side, "position": t.position.tolist()} for t in targets]
    for entry, t in zip(out[::2], targets[::2], strict=True):
        entry["quaternion"] = t.quaternion.tolist()
    out.append({"arm": "left", "position": [1.0, 0.2, 0.0]})  # out of reach
    return out


def write_lines(path, entries):
    path.write_text("".join(json.dumps(e) + "\n" for e in entries))
    return path


def read_lines(path):
    """A JSON Lines result as the JSON document it splits: the header and its results."""
    header, *results = [json.loads(line) for line in path.read_text().splitlines()]
    return {**header, "results": results}


def without_times(doc):
    return [{k: v for k, v in r.items() if k != "time_s"} for r in doc["results"]]


def test_json_lines_give_the_json_results_on_one_or_two_processes(tmp_path, entries):
    (tmp_path / "t.json").write_text(json.dumps({"targets": entries}))
    lines = write_lines(tmp_path / "t.jsonl", entries)
    reference = tmp_path / "r.json"
    assert (
        runner.invoke(
            app, ["ik", "--input", str(tmp_path / "t.json"), "-o", str(reference)]
        ).exit_code
        == 0
    )
    document = json.loads(reference.read_text())
    validate(document, "ik_result")
    for workers in ("1", "2"):
        out = tmp_path / f"r{workers}.jsonl"
        res = runner.invoke(
            app, ["ik", "--input", str(lines), "-o", str(out), "--workers", workers]
        )
        assert res.exit_code == 0, res.output
        assert "12/13 targets converged" in res.stdout
        assert "target 12 (left arm): out of reach" in res.stdout
        streamed = read_lines(out)
        validate(streamed, "ik_result")
        assert [r["index"] for r in streamed["results"]] == list(range(13))
        assert without_times(streamed) == without_times(document)
        assert {k: v for k, v in streamed.items() if k != "results"} == {
            k: v for k, v in document.items() if k != "results"
        }
    # JSON Lines in, one JSON document out (on two processes): the same document.
    res = runner.invoke(
        app, ["ik", "--input", str(lines), "-o", str(tmp_path / "r2.json"), "--workers", "2"]
    )
    assert res.exit_code == 0, res.output
    assert without_times(json.loads((tmp_path / "r2.json").read_text())) == without_times(document)


def test_standard_input_and_output(tmp_path, entries):
    text = "".join(json.dumps(e) + "\n\n" for e in entries[:3])  # blank lines are skipped
    res = runner.invoke(app, ["ik", "--input", "-", "-o", "-"], input=text)
    assert res.exit_code == 0, res.stderr
    header, *results = [json.loads(line) for line in res.stdout.splitlines()]
    assert header["format_version"] == 1 and len(results) == 3
    # What is said goes to standard error: standard output is only the results.
    assert "3/3 targets converged" in res.stderr and "wrote standard output" in res.stderr


GOOD = '{"arm": "left", "position": [0.3, 0.2, -0.2]}'


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (GOOD + '\n{"arm": "left"\n', ["line 2", "JSON"]),
        (
            GOOD + '\n\n{"arm": "up", "position": [0, 0, 0]}\n',
            ["line 3", "arm"],
        ),
        ('{"arm": "left", "position": [0.3, 0.2]}\n', ["line 1", "position"]),
        ("\n\n", ["no targets"]),
        (b"\xff\xfe\n", ["line 1", "UTF-8"]),
    ],
)
def test_a_bad_line_is_named_and_the_old_output_kept(tmp_path, content, words):
    path = tmp_path / "t.jsonl"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    out = tmp_path / "r.jsonl"
    out.write_text("old results\n")
    for workers in ("1", "2"):
        argv = ["ik", "--input", str(path), "-o", str(out), "--workers", workers, "--overwrite"]
        res = runner.invoke(app, argv)
        failed(res, str(path), *words)
        assert out.read_text() == "old results\n"
        assert sorted(p.name for p in tmp_path.iterdir()) == ["r.jsonl", "t.jsonl"]


def test_memory_does_not_grow_with_the_number_of_targets(tmp_path, entries):
    """Streaming: the peak of Python allocations while solving 40 or 400 targets is the same
    (the solver, one record), where holding the results would grow tenfold."""
    spec = files.SolverSpec(None, None, reach_limited=True, scapula=True)
    rhythm = spec.build(HandIK(RobotModel()))
    peaks = []
    for n in (40, 400):
        path = write_lines(tmp_path / f"t{n}.jsonl", (entries[:12] * 40)[:n])
        tracemalloc.start()
        with files.open_output(tmp_path / f"r{n}.jsonl") as stream:
            records = files.solve_all(files.read_targets(path, ("left", "right")), spec, rhythm)
            count = files.write_results(
                stream, files.result_header(rhythm.ratio, spec), records, True
            )
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert count == n
    size = (tmp_path / "r400.jsonl").stat().st_size
    assert peaks[1] < 1.3 * peaks[0], peaks
    assert peaks[1] < size / 4, (peaks, size)  # far less than the results written
