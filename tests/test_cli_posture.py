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
    res = runner.invoke(app, ["ik", "--input", str(targets_path), "-o", str(out), *extra])
    return res, out


def test_ik_output_format(tmp_path, targets_file):
    from bodyimage.formats import validate

    path, entries = targets_file
    res, out = run_ik(tmp_path, path)
    assert res.exit_code == 0, res.output
    data = json.loads(out.read_text())
    validate(data, "ik_result")
    assert data["format_version"] == 1 and data["strict_rhythm"] is False
    assert data["rhythm_ratio"] == pytest.approx(1 / 2.7)
    assert data["scapula"] is True
    assert len(data["results"]) == len(entries)
    robot = RobotModel()
    for i, (entry, r) in enumerate(zip(entries, data["results"], strict=True)):
        assert r["index"] == i and r["arm"] == entry["arm"]
        assert r["converged"] and r["failure"] is None
        assert set(r["joint_angles_rad"]) == set(robot.arm_joints(entry["arm"]))
        for name, rad in r["joint_angles_rad"].items():
            assert r["joint_angles_deg"][name] == pytest.approx(np.degrees(rad))
        # Format 0's names stay for old readers.
        assert r["joints"] == r["joint_angles_rad"] == r["stages"]["final"]
        assert r["stages"]["fixed_scapula"] == r["fixed_scapula_joint_angles_rad"]
        assert r["time_s"] > 0
        assert r["position_error_mm"] == pytest.approx(1000 * r["position_error_m"])
        if "quaternion" in entry:
            assert r["orientation_error_deg"] == pytest.approx(
                np.degrees(r["orientation_error_rad"])
            )
        else:
            assert r["orientation_error_rad"] is None and r["orientation_error_deg"] is None
        side = entry["arm"]
        shoulder = r["fixed_scapula_joint_angles_rad"][f"{side}_shoulder_roll"]
        assert 0.0 <= r["rhythm_scale"] <= 1.0
        assert r["joint_angles_rad"][f"{side}_scapula_roll"] == pytest.approx(
            r["rhythm_scale"] * shoulder / 2.7, abs=1e-9
        )


@pytest.mark.parametrize(
    ("target", "reason"),
    [
        ({"arm": "left", "position": [1.0, 0.2, 0.0]}, "out_of_reach"),
        ({"arm": "left", "position": [-0.2, 0.2, 0.0]}, "joint_limits"),
    ],
)
def test_ik_says_why_a_target_failed(tmp_path, target, reason):
    good = {"arm": "right", "position": [0.35, -0.15, -0.05]}
    path = tmp_path / "targets.json"
    path.write_text(json.dumps({"targets": [good, target]}))
    res, out = run_ik(tmp_path, path)
    assert res.exit_code == 0, res.output
    first, second = json.loads(out.read_text())["results"]
    assert first["failure"] is None and first["index"] == 0
    assert not second["converged"] and second["failure"] == reason and second["index"] == 1
    assert f"target 1 (left arm): {reason.replace('_', ' ')}" in res.output
    if reason == "joint_limits":
        assert "left_elbow_pitch" in second["joints_at_limit"]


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
    res, out = run_ik(tmp_path, path, "--strict-rhythm", "--overwrite")  # the same result.json
    assert res.exit_code == 0, res.output
    strict = json.loads(out.read_text())["results"][0]
    assert not strict["converged"] and strict["rhythm_scale"] == 1.0
    assert strict["failure"] == "out_of_reach"  # the moved shoulder leaves it out of reach


def test_ik_no_scapula_and_ratio(tmp_path, targets_file):
    path, _ = targets_file
    res, out = run_ik(tmp_path, path, "--no-scapula")
    assert res.exit_code == 0, res.output
    data = json.loads(out.read_text())
    assert data["scapula"] is False
    for r in data["results"]:
        scap = [v for k, v in r["joint_angles_rad"].items() if "scapula" in k]
        assert scap == [0.0, 0.0, 0.0]
        assert r["joint_angles_rad"] == r["fixed_scapula_joint_angles_rad"]
    res, out = run_ik(tmp_path, path, "--rhythm-ratio", "0.5", "--overwrite")
    assert res.exit_code == 0, res.output
    data = json.loads(out.read_text())
    assert data["rhythm_ratio"] == 0.5
    r = data["results"][0]
    side = r["arm"]
    want = 0.5 * r["fixed_scapula_joint_angles_rad"][f"{side}_shoulder_yaw"]
    lo, hi = RobotModel().joint_limits([f"{side}_scapula_yaw"])[0]
    got = r["joint_angles_rad"][f"{side}_scapula_yaw"]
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
    res = runner.invoke(app, ["table1", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "Table I" in res.output and "No scapula" in res.output
    data = json.loads(out.read_text())
    rows = {r["label"]: r["angles_rad"] for r in data["rows"]}
    # The elbow is bent by about 1.6 rad at the wheel grip.
    assert -np.pi < rows["No scapula"]["elbow_pitch"] < -1.0
    assert f"{np.degrees(rows['No scapula']['elbow_pitch']):.2f}" in res.output
    assert data["hand_distance_m"] <= 1e-4
