"""Every file under examples/ runs (scripts, at tiny size) or validates (JSON), and the README's
Python example runs."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from bodyimage.formats import validate
from selfimage_helpers import cache_dir

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

#: Each JSON example and its schema.
JSON_EXAMPLES = {"ik_targets.json": "ik_targets", "ik_result.json": "ik_result"}
#: Each script, in the order they build on each other, and its arguments ({out}: a folder).
SCRIPTS = {
    "posture_for_your_targets.py": [],
    "learn_on_a_seed.py": ["{out}/learn", "--seed", "1"],
    "steer_with_saved_body_image.py": ["{out}/learn", "{out}/steer", "--seed", "1"],
    "read_a_trace.py": ["{out}/steer/trace.csv"],
}


def test_every_example_is_covered():
    files = {p.name for p in EXAMPLES.iterdir() if p.is_file()}
    assert files == set(JSON_EXAMPLES) | set(SCRIPTS)


@pytest.mark.parametrize("name", sorted(JSON_EXAMPLES))
def test_json_example_validates(name):
    validate(json.loads((EXAMPLES / name).read_text()), JSON_EXAMPLES[name], name)


def test_scripts_run_in_order(tmp_path, request):
    env = {
        **os.environ,
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
        "BODYIMAGE_TINY": "1",
        "BODYIMAGE_CACHE": str(cache_dir(request)),
        "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]),
    }
    outputs = {}
    for script, args in SCRIPTS.items():
        argv = [a.format(out=tmp_path) for a in args]
        done = subprocess.run(
            [sys.executable, str(EXAMPLES / script), *argv],
            capture_output=True,
            text=True,
            env=env,
            timeout=600,
        )
        assert done.returncode == 0, f"{script}:\n{done.stdout}\n{done.stderr}"
        outputs[script] = done.stdout
    assert "target 2: not reached (out_of_reach)" in outputs["posture_for_your_targets.py"]
    assert "hand error" in outputs["learn_on_a_seed.py"]
    assert (tmp_path / "learn" / "body_image.pt").is_file()
    metrics = json.loads((tmp_path / "steer" / "metrics.json").read_text())
    validate(metrics, "steer_metrics")
    assert metrics["body_image"] == "../learn" and metrics["body_image_learned_on"]["seed"] == 1
    assert re.search(r"highest tension: [\d.]+ N", outputs["read_a_trace.py"])
    assert "wheel angle minus target" in outputs["read_a_trace.py"]


def test_readme_python_example_runs():
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, flags=re.S)
    assert blocks, "the README has a Python example"
    for block in blocks:
        done = subprocess.run(
            [sys.executable, "-c", block],
            capture_output=True,
            text=True,
            timeout=120,
            env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
        )
        assert done.returncode == 0, done.stderr
        assert "True" in done.stdout
