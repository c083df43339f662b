"""The README's claims table, generated from a sweep's summary.json instead of typed.

Reads the ``summary.json`` that ``bodyimage sweep`` writes (default: the 20-robot sweep with the
fixed body-image inverse, ``benchmarks/results/sweep_inverse/summary.json``) and prints a Markdown
table. Per severity: the reference condition's figures with the geometric and with the learned
body image (medians with bootstrap 95 % intervals, shares of robots with Wilson 95 % intervals),
what learning changed on each robot (the median paired difference learned − geometric, its
interval and the Wilcoxon signed-rank p), and each other condition's learned figures against the
reference on the same robots. Numbers are taken from the file as they are, only rounded.

With ``--write FILE`` the text between the lines ``<!-- claims-table:start -->`` and
``<!-- claims-table:end -->`` of FILE is replaced by the table (through a temporary file and a
rename); a file without exactly one pair of markers is an error, not a silent no-op. With
``--marker NAME`` the block is ``<!-- NAME:start -->`` … ``<!-- NAME:end -->`` (a second table).

Run: python studies/claims_table.py [SUMMARY] [--write README.md] [--marker NAME]
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import sys
from pathlib import Path
from typing import Any

from common import RESULTS

DEFAULT_SUMMARY = RESULTS / "sweep_inverse" / "summary.json"
#: The name of the README's marked block (``--marker`` names another, e.g. a second table).
MARKER = "claims-table"


def markers(name: str = MARKER) -> tuple[str, str]:
    """The start and end lines of the block called ``name``."""
    return f"<!-- {name}:start -->", f"<!-- {name}:end -->"


START, END = markers()
MINUS = "\u2212"

#: The reference condition's figures with a geometric and a learned median: (label, key after
#: ``geometric_``/``learned_``, its ``learning_effect`` key, unit).
MEDIAN_ROWS = (
    ("hand error, median (the paper: learning from vision corrects the body image)",
     "hand_error_mm", "hand_error_mm", "mm"),
    ("true joint error, RMS, median", "joint_error_deg", "joint_error_deg", "°"),
    ("…its part that moves the hand", "joint_error_moving_hand_deg",
     "joint_error_moving_hand_deg", "°"),
    ("…its part in the hand's null space, which the teacher cannot see",
     "joint_error_null_space_deg", "joint_error_null_space_deg", "°"),
)  # fmt: skip
LOST_ROW = (
    "robots that lost the wheel, steering ±10° (the paper: with the geometric image the hands "
    "come off, with the learned one they stay)"
)
#: Figures of the learned body image alone: (label, summary key, unit).
LEARNED_ROWS = (
    ("tracking RMS after learning, median", "after_tracking_rms_deg", "°"),
    ("the teacher's own hand error, median", "teacher_hand_error_mm", "mm"),
    ("learned hand error over the teacher's, per robot, median",
     "learned_over_teacher_hand_error", ""),
)  # fmt: skip
#: The paired figures of another condition against the reference: (label, key, unit).
PAIRED_ROWS = (
    ("learned hand error, median", "learned_hand_error_mm", "mm"),
    ("learned joint error, RMS, median", "learned_joint_error_deg", "°"),
)
#: What another condition changes, and the paper's claim it tests (``bodyimage sweep
#: --list-conditions`` has the full descriptions).
CONDITION_CLAIMS = {
    "camera-relative": "teacher poses relative to the camera (the paper: relative to the object)",
    "plain-ik": "estimation with a plain IK (the paper: the IK that generates the postures)",
    "scapula-fixed": "estimation with the scapula fixed (the paper: the rhythm IK)",
    "length-only": "body image l → θ (the paper: (l, t) → θ, the tension input)",
    "closed-loop": "refinements closed on the image's own estimate (beyond the paper)",
    "anchored": "the teacher's IK anchored on the image's prediction (beyond the paper)",
    "averaged": "weights averaged over the last updates (beyond the paper)",
    "no-servo-offsets": "servo offsets not learned (`paper` learns them)",
}


def _decimals(value: float) -> int:
    """Digits after the point: about three significant digits, at most two decimals."""
    size = abs(value)
    return 2 if size < 10 else 1 if size < 100 else 0


def _number(value: float, decimals: int, signed: bool = False) -> str:
    text = f"{abs(value):.{decimals}f}"
    if float(text) == 0:
        return text
    if value < 0:
        return MINUS + text
    return ("+" + text) if signed else text


def _unit(unit: str) -> str:
    return "" if not unit else unit if unit == "°" else f" {unit}"


def median_cell(entry: dict[str, Any] | None, unit: str) -> str:
    """``3.76 mm (3.33–4.12)`` from ``{"median", "low", "high"}``; ``—`` when absent."""
    if not entry or entry.get("median") is None:
        return "—"
    d = _decimals(entry["median"])
    low, high = entry.get("low"), entry.get("high")
    text = _number(entry["median"], d) + _unit(unit)
    if low is None or high is None:
        return text
    sep = " to " if low < 0 else "–"
    return f"{text} ({_number(low, d)}{sep}{_number(high, d)})"


def paired_cell(entry: dict[str, Any] | None, unit: str, against: str = "") -> str:
    """``−21.9 mm (−26.5 to −19.2), p = 2e-6`` from a paired difference; ``—`` when absent."""
    if not entry or entry.get("median_difference") is None:
        return "—"
    d = _decimals(entry["median_difference"])
    text = _number(entry["median_difference"], d, signed=True) + _unit(unit)
    if entry.get("low") is not None and entry.get("high") is not None:
        low, high = _number(entry["low"], d, signed=True), _number(entry["high"], d, signed=True)
        text += f" ({low} to {high})"
    if against:
        text += f" against `{against}`"
    if entry.get("p_value") is not None:
        text += f", p = {p_value(entry['p_value'])}"
    return text


def p_value(p: float) -> str:
    """Two significant digits, or one digit and the exponent below 0.001 (``2e-6``)."""
    if p < 1e-3:
        mantissa, exponent = f"{p:.0e}".split("e")
        return f"{mantissa}e{int(exponent)}"
    return f"{p:.2g}"


def share_cell(entry: dict[str, Any] | None) -> str:
    """``1 of 20 (1–24 %)`` from a share of robots with its Wilson interval."""
    if not entry or not entry.get("robots"):
        return "—"
    low, high = round(100 * entry["low"]), round(100 * entry["high"])
    return f"{entry['lost']} of {entry['robots']} ({low}–{high} %)"


def _robots(*entries: dict[str, Any] | None) -> str:
    for entry in entries:
        if entry:
            for key in ("n", "pairs", "robots"):
                if entry.get(key) is not None:
                    return str(entry[key])
    return "—"


def _severities(per_severity: dict[str, Any]) -> list[str]:
    return sorted(
        (s for s, cell in per_severity.items() if cell.get("robots")), key=lambda s: float(s)
    )


def rows(summary: dict[str, Any]) -> list[list[str]]:
    """The table's rows: [figure, geometric, learned, paired, robots] as Markdown cells."""
    reference = summary.get("reference", "paper")
    conditions = summary.get("conditions") or {}
    if reference not in conditions:
        raise ValueError(f"the summary has no results of its reference condition {reference!r}")
    severities = _severities(conditions[reference])
    if not severities:
        raise ValueError(f"the summary's reference condition {reference!r} has no finished robot")
    several = len(severities) > 1
    out: list[list[str]] = []
    for sev in severities:
        prefix = f"severity {sev}: " if several else ""
        cell = conditions[reference][sev]
        effect = cell.get("learning_effect") or {}
        for label, key, effect_key, unit in MEDIAN_ROWS:
            geometric, learned = cell.get(f"geometric_{key}"), cell.get(f"learned_{key}")
            if geometric is None and learned is None:
                continue
            out.append(
                [
                    prefix + label,
                    median_cell(geometric, unit),
                    median_cell(learned, unit),
                    paired_cell(effect.get(effect_key), unit),
                    _robots(learned, geometric),
                ]
            )
        out.append(
            [
                prefix + LOST_ROW,
                share_cell(cell.get("lost_before")),
                share_cell(cell.get("lost_after")),
                "—",
                _robots(cell.get("lost_after")),
            ]
        )
        for label, key, unit in LEARNED_ROWS:
            if cell.get(key) is None:
                continue
            out.append(
                [
                    prefix + label,
                    "—",
                    median_cell(cell[key], unit),
                    "—",
                    _robots(cell[key]),
                ]
            )
        for name, per_severity in conditions.items():
            if name == reference or not per_severity.get(sev, {}).get("robots"):
                continue
            paired = (summary.get("paired") or {}).get(f"{name} - {reference}", {}).get(sev, {})
            what = f"`{name}`" + (f", {CONDITION_CLAIMS[name]}" if name in CONDITION_CLAIMS else "")
            for i, (label, key, unit) in enumerate(PAIRED_ROWS):
                entry = paired.get(key)
                out.append(
                    [
                        f"{prefix}{what}: {label}" if i == 0 else f"…{label}",
                        "—",
                        median_cell(per_severity[sev].get(key), unit),
                        paired_cell(entry, unit, against=reference),
                        _robots(entry, per_severity[sev].get(key)),
                    ]
                )
            out.append(
                [
                    "…robots that lost the wheel after learning",
                    "—",
                    share_cell(per_severity[sev].get("lost_after")),
                    "—",
                    _robots(per_severity[sev].get("lost_after")),
                ]
            )
    return out


def table(summary: dict[str, Any]) -> str:
    """The Markdown table of :func:`rows`, with its header."""
    reference = summary.get("reference", "paper")
    header = [
        "figure",
        "geometric body image",
        "learned body image",
        f"paired difference (learned − geometric, or against `{reference}`)",
        "robots",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows(summary)]
    return "\n".join(lines)


def replace_between_markers(
    text: str, block: str, where: str = "the file", name: str = MARKER
) -> str:
    """``text`` with what lies between the start and end markers of ``name`` replaced by
    ``block``."""
    start, end = markers(name)
    starts, ends = text.count(start), text.count(end)
    if starts != 1 or ends != 1:
        raise ValueError(
            f"{where} must hold exactly one {start} and one {end} line "
            f"(found {starts} and {ends}); put them around the claims table"
        )
    head, rest = text.split(start)
    if end not in rest:
        raise ValueError(f"in {where}, {end} comes before {start}")
    _, tail = rest.split(end)
    return f"{head}{start}\n{block.strip()}\n{end}{tail}"


def write_between_markers(path: Path, block: str, name: str = MARKER) -> None:
    """Replace the marked block of ``path``: a temporary file beside it, then ``os.replace``."""
    path = Path(path)
    new = replace_between_markers(path.read_text(encoding="utf-8"), block, path.name, name)
    tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
    try:
        tmp.write_text(new, encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def load(path: Path) -> dict[str, Any]:
    summary = json.loads(Path(path).read_text(encoding="utf-8"))
    if not str(summary.get("schema", "")).startswith("bodyimage.sweep/"):
        raise ValueError(f"{path} is not a sweep's summary.json (schema {summary.get('schema')!r})")
    return summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("summary", type=Path, nargs="?", default=DEFAULT_SUMMARY)
    ap.add_argument("--write", type=Path, metavar="FILE", help="replace FILE's marked table")
    ap.add_argument(
        "--marker", default=MARKER, help=f"name of the marked block (default {MARKER})"
    )
    args = ap.parse_args()
    try:
        markdown = table(load(args.summary))
        if args.write is not None:
            write_between_markers(args.write, markdown, args.marker)
    except (OSError, ValueError) as exc:
        sys.exit(f"claims_table: {exc}")
    print(markdown)
    if args.write is not None:
        print(f"wrote the table into {args.write}")


if __name__ == "__main__":
    main()
