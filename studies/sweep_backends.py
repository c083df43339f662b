"""The same sweep on the two backends: local worker processes and Ray (issue 14's floor).

Runs ``run_sweep`` on a fresh folder with ``--backend local --workers W`` and then with a local
Ray that the sweep starts itself (as ``bodyimage sweep --backend ray`` does with no address),
times both, and compares every cell: its record without ``elapsed_s`` and the learned body
image's files, byte for byte. The pretraining cache is filled before either is timed.

Run: python studies/sweep_backends.py [--seeds 0-19] [-c paper ...] [--workers 2]
     [--backends local ray] [--keep]
     python studies/sweep_backends.py --compare FOLDER_A FOLDER_B
The second form runs nothing: it compares the tasks two existing sweep folders share (e.g. a
``bodyimage sweep`` on the pool and the same with ``--backend ray``) and writes
benchmarks/results/sweep_compare.json.
Writes benchmarks/results/sweep_backends.json (wall time and cells per minute per backend, Ray's
overhead against the process pool, the cells that differ) and keeps each backend's sweep folder
in benchmarks/results/sweep_backends/<backend>/. Without --keep an existing folder is started
afresh, so that each wall time counts every cell.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import time
from pathlib import Path

from common import RESULTS, write_result

FOLDER = RESULTS / "sweep_backends"
CACHE = RESULTS / "cache"


def cell_digest(folder: Path, task: str) -> dict:
    """What must be equal between backends: the cell's record without its time, and the hash
    of every file the learned task wrote (none for a geometric task; the body image's metadata
    without the pretraining's wall-clock seconds, which a cache filled by another run holds)."""
    record = json.loads((folder / "cells" / f"{task}.json").read_text())
    record.pop("elapsed_s", None)
    files = {}
    learned = folder / "learning" / task
    for name in ("body_image.pt", "body_image.json", "teacher_data.npz"):
        path = learned / name
        if not path.exists():
            continue
        payload = path.read_bytes()
        if name.endswith(".json"):  # the pretraining's wall-clock seconds are not a result
            payload = json.dumps(_without_times(json.loads(payload)), sort_keys=True).encode()
        files[name] = hashlib.sha256(payload).hexdigest()
    return {"record": record, "files": files}


def _without_times(node):
    """``node`` without the wall-clock times it records (keys ``seconds``, ``elapsed_s``)."""
    if isinstance(node, dict):
        return {k: _without_times(v) for k, v in node.items() if k not in ("seconds", "elapsed_s")}
    if isinstance(node, list):
        return [_without_times(v) for v in node]
    return node


def compare(a: Path, b: Path) -> dict:
    """The tasks that two sweep folders both finished, compared as :func:`cell_digest` does."""
    names = [
        p.stem for p in sorted((a / "cells").glob("*.json")) if (b / "cells" / p.name).exists()
    ]
    differ = [t for t in names if cell_digest(a, t) != cell_digest(b, t)]
    return {
        "folders": [str(a), str(b)],
        "shared_cells": len(names),
        "identical_cells": len(names) - len(differ),
        "differing_cells": differ,
    }


def main() -> None:
    from bodyimage.experiments.sweep import SweepSettings, parse_seeds, run_sweep, tasks_of
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-19")
    ap.add_argument("-c", "--condition", action="append", dest="conditions")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--backends", nargs="+", default=["local", "ray"])
    ap.add_argument("--quick", action="store_true", help="the demo's reduced settings (trials)")
    ap.add_argument("--keep", action="store_true", help="keep finished cells (no timing)")
    ap.add_argument("--compare", nargs=2, type=Path, metavar="FOLDER", help="compare two sweeps")
    args = ap.parse_args()
    if args.compare:
        result = compare(*args.compare)
        print(json.dumps(result, indent=1))
        write_result("sweep_compare", result)
        return
    settings = SweepSettings(
        seeds=parse_seeds(args.seeds),
        conditions=tuple(args.conditions or ["paper"]),
        quick=args.quick,
    )
    robot = RobotModel()
    pretrain(robot, PretrainConfig.for_robot(robot), CACHE)  # neither backend pays for it
    tasks = [t.name for t in tasks_of(settings)]
    runs: dict[str, dict] = {}
    for backend in args.backends:
        folder = FOLDER / backend
        if folder.exists() and not args.keep:
            shutil.rmtree(folder)
        t0 = time.perf_counter()
        records = run_sweep(
            settings, folder, workers=args.workers, backend=backend, cache_dir=CACHE,
            progress=lambda s, b=backend: print(
                f"{b}: {s.done + s.kept}/{s.total} done, {s.failed} failed, "
                f"{s.running} running, {s.elapsed_s:.0f} s", flush=True
            ),
        )  # fmt: skip
        wall = time.perf_counter() - t0
        failed = [r["task"] for r in records if r["status"] != "ok"]
        runs[backend] = {
            "wall_s": wall,
            "cells": len(records),
            "cells_per_min": 60.0 * len(records) / wall,
            "task_seconds_sum": sum(float(r.get("elapsed_s", 0.0)) for r in records),
            "failed": failed,
            "folder": str(folder.relative_to(RESULTS)),
        }
        print(f"{backend}: {len(records)} cells in {wall:.0f} s", flush=True)
    result: dict = {
        "settings": {
            "seeds": list(settings.seeds),
            "conditions": list(settings.conditions),
            "severities": list(settings.severities),
            "quick": settings.quick,
            "workers": args.workers,
        },
        "runs": runs,
    }
    if {"local", "ray"} <= set(runs):
        local, ray = FOLDER / "local", FOLDER / "ray"
        differ = [t for t in tasks if cell_digest(local, t) != cell_digest(ray, t)]
        result["identical_cells"] = len(tasks) - len(differ)
        result["differing_cells"] = differ
        result["ray_overhead"] = runs["ray"]["wall_s"] / runs["local"]["wall_s"] - 1.0
        result["floor_overhead"] = 0.10
        result["meets_floor"] = not differ and result["ray_overhead"] <= 0.10
    print(json.dumps({k: v for k, v in result.items() if k != "settings"}, indent=1))
    write_result("sweep_backends", result)


if __name__ == "__main__":
    main()
