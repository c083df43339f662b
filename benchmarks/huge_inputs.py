"""Benchmark: peak memory of every command on a 1 GiB input of each kind it reads (issue 30).

Each input (tests/huge_inputs.py) is a sparse file of 1 GiB (a valid-looking start, then NUL
bytes) or a FIFO fed a valid-looking start and then spaces up to 1 GiB: ``ik --input`` JSON and
JSON Lines, a robot description (``--robot``), a body image's ``body_image.json`` and
``body_image.pt`` (``steer --body-image``), a checkpoint's ``learning_state.json``
(``learn --resume``; the manifest updated as an attacker would, or as it was). Each runs as
``python -m bodyimage ...`` in a child process whose peak resident memory is read from the kernel
(``wait4``'s ``ru_maxrss``), beside the same command refused on a small input of the same kind
(what it costs before it reads anything: its imports, the robot). The floor is 300 MB.

Run: python benchmarks/huge_inputs.py [--learning FOLDER] [--cache FOLDER]
(``--learning``: a learning folder with its checkpoint; by default one is made with
``bodyimage learn --seed 1 --postures 1``, ~10 s with the pretraining cached in ``--cache``).
Writes benchmarks/results/huge_inputs.json.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import write_result

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from fuzz_helpers import run_watched  # noqa: E402
from huge_inputs import huge_inputs, run_huge  # noqa: E402

FLOOR_MB = 300


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--learning", type=Path, default=None)
    tests_cache = ROOT / ".pytest_cache" / "d" / "bodyimage_pretrain"
    parser.add_argument("--cache", type=Path, default=tests_cache if tests_cache.is_dir() else None)
    args = parser.parse_args()
    env = {**os.environ, "MUJOCO_GL": "egl"}
    with tempfile.TemporaryDirectory(prefix="bodyimage-huge-") as tmp:
        tmp = Path(tmp)
        cache = args.cache or tmp / "cache"
        learning = args.learning
        if learning is None:
            learning = tmp / "learning"
            argv = ["learn", "--seed", "1", "--postures", "1", "--cache", str(cache)]
            subprocess.run(
                [sys.executable, "-m", "bodyimage", *argv, "-o", str(learning)],
                check=True,
                env=env,
                stdout=subprocess.DEVNULL,
            )
        work = tmp / "work"
        work.mkdir()
        cases = huge_inputs(work, learning, cache)
        baselines: dict[tuple[str, ...], float] = {}
        rows = []
        for case in cases.values():
            key = tuple(case.baseline)
            if key not in baselines:
                _, _, peak, _ = run_watched(case.baseline, work)
                baselines[key] = peak / 1e6
            start = time.perf_counter()
            status, err, peak, killed = run_huge(case, work)
            lines = [line for line in err.splitlines() if line.strip()]
            row = {
                "input": case.name,
                "command": " ".join(["bodyimage", *case.argv]).replace(str(tmp), "TMP"),
                "exit_status": status,
                "refusal": (lines[0] if len(lines) == 1 else err).replace(str(tmp), "TMP"),
                "one_line": len(lines) == 1,
                "names_the_input": all(w in err for w in case.expected),
                "peak_mb": round(peak / 1e6, 1),
                "baseline_mb": round(baselines[key], 1),
                "grew_mb": round(peak / 1e6 - baselines[key], 1),
                "under_floor": peak / 1e6 < FLOOR_MB,
                "seconds": round(time.perf_counter() - start, 2),
                "killed": killed,
            }
            rows.append(row)
            print(
                f"{case.name:52s} exit {status}  peak {row['peak_mb']:6.1f} MB "
                f"(baseline {row['baseline_mb']:6.1f}, grew {row['grew_mb']:+6.1f})  "
                f"{row['refusal'][:90]}"
            )
    path = write_result(
        "huge_inputs", {"floor_mb": FLOOR_MB, "input_bytes": 1 << 30, "inputs": rows}
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
