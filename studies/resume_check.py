"""Exact resume after kill -9 (issue 12's floor): 5 of 5 resumed runs equal the uninterrupted one.

One uninterrupted ``bodyimage learn`` run is the reference. Each trial starts the same run in a
new folder, kills it with SIGKILL at a random moment (the first trial: while a checkpoint is
being written, caught by watching the folder), then runs it with ``--resume`` to the end and
compares every output file and every file of the committed checkpoint with the reference, byte
for byte.

    python studies/resume_check.py                      # seed 7, 120 postures, 5 trials
    python studies/resume_check.py --postures 30 --per-round 10 --trials 3   # smaller

Writes ``benchmarks/results/resume_check.json``.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from common import write_result

ROOT = Path(__file__).resolve().parents[1]


def learn_command(args, output: Path, resume: bool) -> list[str]:
    cmd = [sys.executable, "-m", "bodyimage", "learn", "--seed", str(args.seed)]
    cmd += ["--postures", str(args.postures), "--per-round", str(args.per_round), "-o", str(output)]
    # A pretraining cache of its own: the body image's provenance (the pretraining report, with
    # its timings) comes from the cache entry, which another program could rewrite meanwhile.
    cmd += ["--cache", str(args.cache)]
    return cmd + (["--resume"] if resume else [])


def environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("MUJOCO_GL", "egl")
    return env


def run_to_end(args, output: Path, resume: bool) -> float:
    start = time.perf_counter()
    done = subprocess.run(
        learn_command(args, output, resume),
        env=environment(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    if done.returncode != 0:
        raise SystemExit(f"learn failed ({done.returncode}) in {output}: {done.stderr[-2000:]}")
    return time.perf_counter() - start


def writing_a_checkpoint(output: Path) -> bool:
    """A checkpoint folder newer than the committed one exists: one is being written."""
    link = output / "checkpoint"
    try:
        names = [p.name for p in (output / ".checkpoints").iterdir()]
        current = Path(os.readlink(link)).name if link.is_symlink() else ""
    except OSError:
        return False
    return any(name > current for name in names)


def kill_at(args, output: Path, after_s: float | None) -> dict:
    """Start the run; SIGKILL it after ``after_s`` s (None: while its second checkpoint is being
    written)."""
    proc = subprocess.Popen(
        learn_command(args, output, False),
        env=environment(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    start = time.perf_counter()
    while proc.poll() is None:
        now = time.perf_counter() - start
        if after_s is not None and now >= after_s:
            break
        if (
            after_s is None
            and (output / "checkpoint").is_symlink()
            and writing_a_checkpoint(output)
        ):
            break
        time.sleep(0.001)
    killed_at = time.perf_counter() - start
    finished = proc.poll() is not None
    if not finished:
        os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    mid_write = writing_a_checkpoint(output)
    return {"killed_at_s": killed_at, "finished_before_kill": finished, "mid_write": mid_write}


def files_of(folder: Path) -> dict[str, bytes]:
    out = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    link = folder / "checkpoint"
    out.update({f"checkpoint/{p.name}": p.read_bytes() for p in link.iterdir()})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--postures", type=int, default=120)
    parser.add_argument("--per-round", type=int, default=50)
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--work", type=Path, default=Path("/tmp/bodyimage_resume_check"))
    parser.add_argument(
        "--cache", type=Path, default=None, help="Pretraining cache (default: in --work)."
    )
    args = parser.parse_args()
    import shutil

    shutil.rmtree(args.work, ignore_errors=True)
    args.work.mkdir(parents=True)
    args.cache = args.cache or args.work / "cache"
    # Pretrain first, so that the reference's time (from which the kill moments are drawn) is
    # the run's own and not the pretraining's.
    warm = argparse.Namespace(**{**vars(args), "postures": 1, "per_round": 1})
    run_to_end(warm, args.work / "warm_up", resume=False)
    reference = args.work / "reference"
    ref_s = run_to_end(args, reference, resume=False)
    want = files_of(reference)
    print(f"reference: {ref_s:.1f} s, {len(want)} files", flush=True)
    rng = np.random.default_rng(args.seed)
    trials = []
    for k in range(args.trials):
        out = args.work / f"trial{k}"
        after = None if k == 0 else float(rng.uniform(0.03, 0.97) * ref_s)
        trial = kill_at(args, out, after)
        while trial["finished_before_kill"]:  # too late a moment (a faster run): draw again
            shutil.rmtree(out)
            after = float(rng.uniform(0.03, 0.5) * ref_s)
            trial = kill_at(args, out, after)
        link = out / "checkpoint"
        trial["checkpoint_at_kill"] = os.readlink(link) if link.is_symlink() else None
        trial["resume_s"] = run_to_end(args, out, resume=True)
        got = files_of(out)
        trial["differing_files"] = sorted(
            n for n in set(want) | set(got) if want.get(n) != got.get(n)
        )
        trial["identical"] = not trial["differing_files"]
        trials.append(trial)
        print(
            f"trial {k}: killed at {trial['killed_at_s']:.1f} s"
            f"{' during a checkpoint write' if trial['mid_write'] else ''} "
            f"(checkpoint {trial['checkpoint_at_kill']}), resumed in {trial['resume_s']:.1f} s: "
            + ("identical" if trial["identical"] else f"DIFFERENT {trial['differing_files']}"),
            flush=True,
        )
    identical = sum(t["identical"] for t in trials)
    result = {
        "seed": args.seed,
        "postures": args.postures,
        "per_round": args.per_round,
        "reference_s": ref_s,
        "files_compared": sorted(want),
        "trials": trials,
        "identical": identical,
        "of": len(trials),
    }
    path = write_result("resume_check", result)
    print(f"{identical}/{len(trials)} identical; wrote {path}")


if __name__ == "__main__":
    main()
