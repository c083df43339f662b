"""The ``bodyimage ik`` and ``bodyimage table1`` commands."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.posture.target import fk_targets
from bodyimage.robot.model import RobotModel

runner = CliRunner()


@pytest.fixture(scope="module")
def targets_file(tmp_path_factory):
    robot = RobotModel()
    targets, _ = fk_targets(robot, 4, seed=9)
    entries = []
    for i, t in enumerate(targets):
        entry = {"arm": t.side, "position": t.position.tolist()}
        if i != 1:
            entry["quaternion"] = t.quaternion.tolist()
        entries.append(entry)
    path = tmp_path_factory.mktemp("ik") / "targets.json"
    path.write_text(json.dumps({"targets": entries}))
    return path, entries


def run_ik(tmp_path, targets_path, *extra):
    out = tmp_path / "result.json"
    res = runner.invoke(app, ["ik", "--input", str(targets_path), "--output", str(out), *extra])
    return res, out


def test_ik_output_format(tmp_path, targets_file):
    path, entries = targets_file
    res, out = run_ik(tmp_path, path)
    assert res.exit_code == 0, res.output
    data = json.loads(out.read_text())
    assert data["rhythm_ratio"] == pytest.approx(1 / 2.7)
    assert data["scapula"] is True
    assert len(data["results"]) == len(entries)
    robot = RobotModel()
    for entry, r in zip(entries, data["results"], strict=True):
        assert r["arm"] == entry["arm"]
        assert set(r["joints"]) == set(robot.arm_joints(entry["arm"]))
        assert set(r["stages"]) == {"fixed_scapula", "final"}
        assert r["stages"]["final"] == r["joints"]
        assert isinstance(r["converged"], bool) and r["time_s"] > 0
        assert r["position_error_m"] >= 0
        if "quaternion" in entry:
            assert r["orientation_error_rad"] >= 0
        else:
            assert r["orientation_error_rad"] is None
        side = entry["arm"]
        shoulder = r["stages"]["fixed_scapula"][f"{side}_shoulder_roll"]
        assert 0.0 <= r["rhythm_scale"] <= 1.0
        assert r["joints"][f"{side}_scapula_roll"] == pytest.approx(
            r["rhythm_scale"] * shoulder / 2.7, abs=1e-9
        )


def test_ik_strict_rhythm(tmp_path):
    """A target the full rhythm puts out of reach: limited by default, unreached with --strict."""
    from bodyimage.posture import RhythmIK

    robot = RobotModel()
    rhythm = RhythmIK()
    targets, _ = fk_targets(robot, 60, seed=11)
    target = next(t for t in targets if rhythm.solve(t).reach_limited)
    path = tmp_path / "one.json"
    entry = {"arm": target.side, "position": target.position.tolist()}
    path.write_text(json.dumps({"targets": [{**entry, "quaternion": target.quaternion.tolist()}]}))
    res, out = run_ik(tmp_path, path)
    assert res.exit_code == 0 and "limited to reach" in res.output
    limited = json.loads(out.read_text())["results"][0]
    assert limited["converged"] and 0.0 <= limited["rhythm_scale"] < 1.0
    res, out = run_ik(tmp_path, path, "--strict-rhythm")
    assert res.exit_code == 0, res.output
    strict = json.loads(out.read_text())["results"][0]
    assert not strict["converged"] and strict["rhythm_scale"] == 1.0


def test_ik_no_scapula_and_ratio(tmp_path, targets_file):
    path, _ = targets_file
    res, out = run_ik(tmp_path, path, "--no-scapula")
    assert res.exit_code == 0, res.output
    data = json.loads(out.read_text())
    assert data["scapula"] is False
    for r in data["results"]:
        scap = [v for k, v in r["joints"].items() if "scapula" in k]
        assert scap == [0.0, 0.0, 0.0]
        assert r["stages"]["final"] == r["stages"]["fixed_scapula"]
    res, out = run_ik(tmp_path, path, "--rhythm-ratio", "0.5")
    assert res.exit_code == 0, res.output
    data = json.loads(out.read_text())
    assert data["rhythm_ratio"] == 0.5
    r = data["results"][0]
    side = r["arm"]
    want = 0.5 * r["stages"]["fixed_scapula"][f"{side}_shoulder_yaw"]
    lo, hi = RobotModel().joint_limits([f"{side}_scapula_yaw"])[0]
    got = r["joints"][f"{side}_scapula_yaw"]
    assert got == pytest.approx(r["rhythm_scale"] * np.clip(want, lo, hi), abs=1e-9)


@pytest.mark.parametrize(
    ("target", "words"),
    [
        ({"arm": "middle", "position": [0.3, 0.2, -0.2]}, ["target 1", "arm"]),
        ({"arm": "left", "position": [0.3, 0.2]}, ["target 1", "position"]),
        ({"arm": "left", "position": [0.3, float("nan"), 0.0]}, ["target 1", "position"]),
        (
            {"arm": "left", "position": [0.3, 0.2, -0.2], "quaternion": [1, 0, 0]},
            ["target 1", "quaternion"],
        ),
        (
            {"arm": "left", "position": [0.3, 0.2, -0.2], "quaternion": [0, 0, 0, 0]},
            ["target 1", "quaternion"],
        ),
        ({"arm": "left", "position": ["a", 0.2, -0.2]}, ["target 1", "position"]),
        ({"arm": "left"}, ["target 1", "position"]),
    ],
)
def test_ik_bad_targets(tmp_path, target, words):
    good = {"arm": "left", "position": [0.3, 0.2, -0.2]}
    path = tmp_path / "targets.json"
    path.write_text(json.dumps({"targets": [good, target]}))
    res, out = run_ik(tmp_path, path)
    assert res.exit_code != 0
    for w in words:
        assert w in res.output
    assert not out.exists()


@pytest.mark.parametrize("content", [None, "{not json", '{"goals": []}', "[1, 2]"])
def test_ik_unreadable_input(tmp_path, content):
    path = tmp_path / "targets.json"
    if content is not None:
        path.write_text(content)
    res, out = run_ik(tmp_path, path)
    assert res.exit_code != 0
    assert "targets" in res.output
    assert not out.exists()


def test_table1_command(tmp_path):
    out = tmp_path / "table1.json"
    res = runner.invoke(app, ["table1", "--output", str(out)])
    assert res.exit_code == 0, res.output
    assert "Table I" in res.output and "No scapula" in res.output
    data = json.loads(out.read_text())
    rows = {r["label"]: r for r in data["rows"]}
    # Radians in the JSON: the elbow is bent by about 1.6 rad at the wheel grip.
    assert -np.pi < rows["No scapula"]["elbow_pitch"] < -1.0
    assert f"{np.degrees(rows['No scapula']['elbow_pitch']):.2f}" in res.output
    assert data["hand_distance_m"] <= 1e-4
