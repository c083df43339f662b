"""Benchmark: `bodyimage ik` on 10^3 ... 10^6 targets: targets per second and peak memory.

Each run is the command itself in a child process (`python -m bodyimage ik`), timed from start
to exit, its peak resident memory read from the kernel (the largest of the command's processes:
``ru_maxrss`` of the children). Runs: JSON Lines in and out with ``--workers 1`` and ``2``, and
today's one-document JSON in and out with one worker as the baseline (up to 10^5 targets: it
holds every target and result, about 14 kB each); 10^6 targets with two workers only (one worker
would take ten minutes more to show the same rate). Targets are 10^4 reachable FK targets, half
with an orientation, repeated to the size (each target is solved from the initial posture, so a
repeat costs what a new one does).

Run: python benchmarks/bench_ik_stream.py [--sizes 1000 10000 100000 1000000] [--keep]
Writes benchmarks/results/ik_stream.json; the files live in a temporary folder (removed unless
--keep).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from common import write_result

UNIQUE = 10_000
#: Largest size run with the one-document JSON baseline, and with one worker.
DOCUMENT_MAX = 100_000
SINGLE_MAX = 100_000


def target_pool() -> list[dict]:
    from bodyimage.posture.target import fk_targets
    from bodyimage.robot.model import RobotModel

    targets, _ = fk_targets(RobotModel(), UNIQUE, seed=11)
    out = []
    for i, t in enumerate(targets):
        entry = {"arm": t.side, "position": t.position.tolist()}
        if i % 2 == 0:
            entry["quaternion"] = t.quaternion.tolist()
        out.append(entry)
    return out


def write_inputs(folder: Path, pool: list[dict], n: int) -> tuple[Path, Path | None]:
    lines = folder / f"targets_{n}.jsonl"
    with open(lines, "w") as f:
        for i in range(n):
            f.write(json.dumps(pool[i % len(pool)]) + "\n")
    document = None
    if n <= DOCUMENT_MAX:
        document = folder / f"targets_{n}.json"
        document.write_text(json.dumps({"targets": [pool[i % len(pool)] for i in range(n)]}))
    return lines, document


def run(inp: Path, out: Path, workers: int) -> dict:
    """One command in a fresh child process (its own peak memory)."""
    code = (
        "import resource, subprocess, sys, time; t0 = time.perf_counter(); "
        "r = subprocess.run(sys.argv[1:]); t = time.perf_counter() - t0; "
        "print(r.returncode, t, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    cmd = [sys.executable, "-m", "bodyimage", "ik", "--input", str(inp), "-o", str(out)]
    cmd += ["--workers", str(workers)]
    probe = subprocess.run(
        [sys.executable, "-c", code, *cmd], capture_output=True, text=True, check=True
    )
    code_, wall, rss_kb = probe.stdout.split()[-3:]
    if int(code_) != 0:
        raise RuntimeError(f"ik failed: {probe.stderr[-2000:]}")
    return {
        "wall_s": float(wall),
        "peak_rss_mb": int(rss_kb) / 1024.0,
        "out_bytes": out.stat().st_size,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1_000, 10_000, 100_000, 1_000_000])
    ap.add_argument("--keep", action="store_true")
    args = ap.parse_args()
    pool = target_pool()
    rows = []
    folder = Path(tempfile.mkdtemp(prefix="ik_stream_"))
    try:
        for n in args.sizes:
            lines, document = write_inputs(folder, pool, n)
            cases = [("jsonl", lines, 2)]
            if n <= SINGLE_MAX:
                cases.insert(0, ("jsonl", lines, 1))
            if document is not None:
                cases.insert(0, ("json", document, 1))
            for fmt, inp, workers in cases:
                out = folder / f"result_{n}_{workers}.{fmt}"
                row = {"targets": n, "format": fmt, "workers": workers, **run(inp, out, workers)}
                row["targets_per_s"] = n / row["wall_s"]
                rows.append(row)
                print(json.dumps(row), flush=True)
                out.unlink()
            for path in (lines, document):
                if path is not None and not args.keep:
                    path.unlink()
    finally:
        if not args.keep:
            for p in folder.iterdir():
                p.unlink()
            folder.rmdir()
    write_result(
        "ik_stream",
        {
            "unique_targets": UNIQUE,
            "cpu_count": os.cpu_count(),
            "rows": rows,
            "note": "wall time includes the command's start-up (imports, building the solver: "
            "about 1-2 s, and a worker process's own start-up per worker)",
        },
    )


if __name__ == "__main__":
    main()
