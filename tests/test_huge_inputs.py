"""A 1 GiB input of each kind read whole is refused in one line, in under 300 MB (issue 30, round
two): a robot description (``--robot``, a sparse file and an endless FIFO), a body image's
``body_image.json`` and ``body_image.pt`` (``steer --body-image``), a checkpoint's
``learning_state.json`` (``learn --resume``, its manifest updated as an attacker would, or as it
was). Each command runs in a subprocess watched for its peak memory (killed past 1.5 GB); each
was read whole before (robot files to 2.2 GB; the others to the watchdog's 1.5 GB). The bounds
are ``bodyimage.io``'s; files are refused by their size before they are read, and the body
image's and the checkpoint's before the learning code (and torch, 275 MB) is loaded.

``ik``'s inputs are tested in tests/test_cli_ik_input_bounds.py; benchmarks/huge_inputs.py
measures every kind, ``ik``'s among them.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from huge_inputs import huge_inputs, run_huge
from selfimage_helpers import cache_dir

#: The most memory a command may take to refuse a huge input.
FLOOR = 300_000_000
CASES = [
    "robot TOML, 1 GiB file",
    "robot TOML, 1 GiB stream",
    "body_image.json, 1 GiB file",
    "body_image.pt, 1 GiB file",
    "learning_state.json, 1 GiB file (manifest updated)",
    "learning_state.json, 1 GiB file (manifest as it was)",
]

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/status").exists(), reason="needs /proc and FIFOs (Linux)"
)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, smallest_learning_run, request):
    work = tmp_path_factory.mktemp("huge")
    return work, huge_inputs(work, smallest_learning_run, cache_dir(request))


@pytest.mark.parametrize("name", CASES)
def test_a_huge_input_is_refused_in_bounded_memory(inputs, name):
    work, cases = inputs
    case = cases[name]
    status, err, peak, killed = run_huge(case, work)
    assert killed is None, (killed, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert status == 2 and len(lines) == 1, err
    assert all(word in lines[0] for word in case.expected), lines[0]
    assert not lines[0].startswith("error: unexpected")
    assert peak < FLOOR, (peak >> 20, "MiB")
