"""Two sweeps of the same robots compared, paired per robot: a change of the code measured.

Reads the task records (``cells/*.json``) of two ``bodyimage sweep`` folders run on the same
seeds and severity, for example one at the commit before a change (from a checkout of it) and one
after, and compares one condition of each (``--a-condition``, ``--b-condition``; default
``paper`` in both) on the robots both have: the learned hand error and joint error (medians with
bootstrap 95 % intervals, the median paired difference b − a with its interval and a Wilcoxon
signed-rank p), the share of robots that lost the wheel with the learned body image (Wilson 95 %
intervals) and the geometric runs' hand errors (which a change of control alone also moves).

Run: python studies/sweep_compare.py FOLDER_A FOLDER_B [--a-condition paper]
     [--b-condition paper] [--name sweep_compare]
Writes benchmarks/results/<name>.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from common import write_result


def records(folder: Path, condition: str) -> dict[int, dict]:
    """{seed: record} of the finished tasks of ``condition`` in a sweep folder."""
    out = {}
    for path in sorted((folder / "cells").glob(f"{condition}_severity*_seed*.json")):
        record = json.loads(path.read_text())
        if record.get("status") == "ok" and record.get("condition") == condition:
            out[int(record["seed"])] = record
    return out


def compare(a: dict[int, dict], b: dict[int, dict]) -> dict:
    from bodyimage.experiments.statistics import (
        bootstrap_median_interval,
        paired_difference,
        wilson_interval,
    )

    seeds = sorted(set(a) & set(b))
    out: dict = {"seeds": seeds}
    if not seeds:
        return out
    for key, path in (
        ("learned_hand_error_mm", ("learned", "hand_error_mm")),
        ("learned_joint_error_deg", ("learned", "joint_error_deg")),
        ("geometric_hand_error_mm", ("geometric", "hand_error_mm")),
        ("tracking_rms_deg", ("steering", "tracking_rms_deg")),
    ):
        va = [a[s][path[0]][path[1]] for s in seeds]
        vb = [b[s][path[0]][path[1]] for s in seeds]
        if any(v is None for v in va + vb):
            continue
        out[key] = {
            "a_median": bootstrap_median_interval(va),
            "b_median": bootstrap_median_interval(vb),
            "paired_b_minus_a": paired_difference(va, vb),
            "b_better_on": sum(y < x for x, y in zip(va, vb, strict=True)),
        }
    for name, recs in (("a", a), ("b", b)):
        lost = sum(bool(recs[s]["steering"]["lost"]) for s in seeds)
        out[f"{name}_lost_wheel"] = {"robots": lost, "of": len(seeds),
                                     "wilson_95": wilson_interval(lost, len(seeds))}  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    ap.add_argument("--a-condition", default="paper")
    ap.add_argument("--b-condition", default="paper")
    ap.add_argument("--name", default="sweep_compare")
    args = ap.parse_args()
    result = compare(records(args.a, args.a_condition), records(args.b, args.b_condition))
    result = {"a": f"{args.a} ({args.a_condition})", "b": f"{args.b} ({args.b_condition})",
              **result}  # fmt: skip
    print(json.dumps(result, indent=1))
    print(f"wrote {write_result(args.name, result)}")


if __name__ == "__main__":
    main()
