"""A sweep's figures and its offline HTML page, from its summary and table rows (plain data)."""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bodyimage.io import atomic_write_bytes  # noqa: E402
from bodyimage.report.plots import save_figure  # noqa: E402


def plot_lost_shares(summary: Mapping[str, Any], path: Path) -> Path:
    """Share of robots that lose the wheel against severity, before (geometric body image) and
    after learning, per condition, with Wilson 95 % intervals as error bars."""
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    drew_before = False
    for cond, per_sev in summary["conditions"].items():
        sev = [float(s) for s, v in per_sev.items() if v.get("robots")]
        if not sev:
            continue
        vals = [per_sev[f"{s:g}"] for s in sev]
        if not drew_before:  # the geometric runs are the same for every condition
            before = [v["lost_before"] for v in vals]
            ax.errorbar(
                sev,
                [100 * b["share"] for b in before],
                yerr=_bars(before),
                fmt="o--",
                color="0.3",
                capsize=3,
                label="geometric body image",
            )
            drew_before = True
        after = [v["lost_after"] for v in vals]
        ax.errorbar(
            sev,
            [100 * a["share"] for a in after],
            yerr=_bars(after),
            fmt="s-",
            capsize=3,
            label=f"learned: {cond}",
        )
    ax.set_xlabel("severity (0 = ideal robot, 1 = default)")
    ax.set_ylabel("robots that lose the wheel (%)")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("A hand comes off the rim after the start (Wilson 95 % intervals)")
    return save_figure(fig, path)


def _bars(shares: Sequence[Mapping[str, float]]) -> list[list[float]]:
    return [
        [max(0.0, 100 * (s["share"] - s["low"])) for s in shares],
        [max(0.0, 100 * (s["high"] - s["share"])) for s in shares],
    ]


def plot_hand_errors(rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """Hand error of the geometric and of the learned body image per condition (one point per
    robot; all severities pooled, marked by colour)."""
    conds = list(dict.fromkeys(r["condition"] for r in rows))
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    sevs = sorted({r["severity"] for r in rows})
    cmap = plt.get_cmap("viridis", max(2, len(sevs)))
    for i, cond in enumerate(conds):
        for j, sev in enumerate(sevs):
            rs = [
                r
                for r in rows
                if r["condition"] == cond
                and r["severity"] == sev
                and r["learned_hand_error_mm"] is not None
            ]
            if not rs:
                continue
            ax.scatter(
                [i - 0.15] * len(rs),
                [r["geometric_hand_error_mm"] for r in rs],
                marker="x",
                color=cmap(j),
            )
            ax.scatter(
                [i + 0.15] * len(rs),
                [r["learned_hand_error_mm"] for r in rs],
                marker="o",
                color=cmap(j),
                label=f"severity {sev:g}" if i == 0 else None,
            )
    ax.set_xticks(range(len(conds)), [f"{c}\n(x geometric, o learned)" for c in conds], fontsize=8)
    ax.set_ylabel("hand error, median per robot (mm)")
    ax.grid(alpha=0.3, axis="y")
    if sevs:
        ax.legend(fontsize=8)
    ax.set_title("Hand error before and after learning, per robot")
    return save_figure(fig, path)


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
td, th { border: 1px solid #bbb; padding: 3px 8px; text-align: right; }
th { background: #f0f0f0; } img { max-width: 100%; } p.note { color: #555; }
"""


def _ci(v: Mapping[str, Any] | None, unit: str = "") -> str:
    if not v:
        return "–"
    if "share" in v:
        return (
            f"{v['lost']}/{v['robots']} ({100 * v['share']:.0f} %; "
            f"{100 * v['low']:.0f}–{100 * v['high']:.0f} %)"
        )
    return f"{v['median']:.2f}{unit} ({v['low']:.2f}–{v['high']:.2f})"


def write_sweep_page(
    folder: Path, settings: Mapping[str, Any], summary: Mapping[str, Any], figures: Sequence[str]
) -> Path:
    """``report.html`` in ``folder``: the settings, the statistics per condition and severity,
    the paired comparisons, the figures (relative paths) and links to the table."""
    e = html.escape
    parts = [
        f"<!doctype html><meta charset='utf-8'><title>bodyimage sweep</title><style>{_STYLE}"
        "</style><h1>bodyimage sweep</h1>"
    ]
    parts.append(
        "<p>"
        + ", ".join(f"{e(str(k))}: {e(str(v))}" for k, v in settings.items() if k != "key")
        + "</p>"
    )
    head = (
        "condition",
        "severity",
        "robots",
        "lost, geometric",
        "lost, learned",
        "hand error geometric (mm)",
        "hand error learned (mm)",
        "joint error learned (°)",
        "tracking RMS learned (°)",
    )
    parts.append("<h2>Per condition and severity</h2><table><tr>")
    parts.append("".join(f"<th>{e(h)}</th>" for h in head) + "</tr>")
    for cond, per_sev in summary["conditions"].items():
        for sev, v in per_sev.items():
            cells = [
                cond,
                sev,
                v.get("robots", 0),
                _ci(v.get("lost_before")),
                _ci(v.get("lost_after")),
                _ci(v.get("geometric_hand_error_mm")),
                _ci(v.get("learned_hand_error_mm")),
                _ci(v.get("learned_joint_error_deg")),
                _ci(v.get("after_tracking_rms_deg")),
            ]
            parts.append("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in cells) + "</tr>")
    parts.append(
        "</table><p class='note'>Shares with Wilson 95 % intervals; medians with percentile-"
        "bootstrap 95 % intervals. A hand lost during the initial posture is not counted.</p>"
    )
    effects = {
        cond: {sev: v["learning_effect"] for sev, v in per_sev.items() if "learning_effect" in v}
        for cond, per_sev in summary["conditions"].items()
    }
    if any(effects.values()):
        parts.append("<h2>What learning changed, robot by robot (learned − geometric)</h2>")
        parts.append(_paired_table("condition", effects))
        parts.append(
            "<p class='note'>Joint error split into what moves the hand and what lies in the "
            "shoulder complex's null space (postures that leave the hand where it is).</p>"
        )
    if summary.get("paired"):
        parts.append("<h2>Paired against the reference, on the same robots</h2>")
        parts.append(_paired_table("comparison", summary["paired"]))
    for fig in figures:
        parts.append(f"<p><img src='{e(fig)}' alt='{e(fig)}'></p>")
    parts.append(
        "<p><a href='table.csv'>table.csv</a> · <a href='table.parquet'>table.parquet</a>"
        " · <a href='summary.json'>summary.json</a></p>"
    )
    return atomic_write_bytes(folder / "report.html", "\n".join(parts).encode())


def _paired_table(what: str, paired: dict) -> str:
    """An HTML table of paired differences: ``{name: {severity: {quantity: difference}}}``."""
    e = html.escape
    rows = [
        f"<table><tr><th>{e(what)}</th><th>severity</th><th>quantity</th><th>pairs</th>"
        "<th>median difference (95 %)</th><th>Wilcoxon p</th></tr>"
    ]
    for name, per_sev in paired.items():
        for sev, quantities in per_sev.items():
            for q, d in quantities.items():
                diff = (
                    "–"
                    if d["median_difference"] is None
                    else f"{d['median_difference']:+.2f} ({d['low']:+.2f}…{d['high']:+.2f})"
                )
                p = "–" if d["p_value"] is None else f"{d['p_value']:.3g}"
                cells = [name, sev, q, d["pairs"], diff, p]
                rows.append("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in cells) + "</tr>")
    rows.append("</table>")
    return "".join(rows)
