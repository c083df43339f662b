"""The demo's HTML report: metrics side by side, wheel-angle plots, learning curve, Table I."""

from __future__ import annotations

import html
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bodyimage.io import atomic_write_bytes

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.2em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 0.6em 0; }
td, th { border: 1px solid #bbb; padding: 4px 10px; text-align: right; }
th { background: #f0f0f0; } td.name { text-align: left; }
.bad { color: #b00; font-weight: bold; } .good { color: #070; font-weight: bold; }
img { max-width: 100%; border: 1px solid #ddd; } .pair { display: flex; gap: 1em; }
.pair > div { flex: 1; } video { max-width: 100%; } p.note { color: #555; font-size: 0.9em; }
"""


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    if isinstance(value, Mapping):
        return ", ".join(f"{k}: {_fmt(v)}" for k, v in value.items())
    return html.escape(str(value))


def _flatten(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and all(not isinstance(v, Mapping) for v in value.values()):
            if len(value) <= 3:
                for k, v in value.items():
                    out[f"{name}.{k}"] = v
                continue
        if isinstance(value, Mapping):
            out.update(_flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def metrics_table(columns: Mapping[str, Mapping[str, Any]]) -> str:
    """An HTML table with one row per metric and one column per run."""
    flat = {name: _flatten(m) for name, m in columns.items()}
    keys: list[str] = []
    for m in flat.values():
        keys += [k for k in m if k not in keys]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    rows = [f"<tr><th>metric</th>{head}</tr>"]
    for k in keys:
        cells = "".join(f"<td>{_fmt(flat[c].get(k))}</td>" for c in columns)
        rows.append(f"<tr><td class='name'>{html.escape(k)}</td>{cells}</tr>")
    return "<table>" + "".join(rows) + "</table>"


def table1_html(table1: Mapping[str, Any]) -> str:
    """Table I (degrees) from the ``bodyimage table1`` JSON (radians)."""
    import math

    rows = table1.get("rows", [])
    if not rows:
        return "<p>Table I not available.</p>"
    cols = [k for k in rows[0] if k not in ("label", "hand_error_m")]
    head = "".join(f"<th>{html.escape(c)} [deg]</th>" for c in cols)
    body = []
    for r in rows:
        cells = "".join(f"<td>{math.degrees(r[c]):.1f}</td>" for c in cols)
        err = r.get("hand_error_m")
        err_cell = "–" if err is None else f"{err * 1000:.3f}"
        body.append(
            f"<tr><td class='name'>{html.escape(r['label'])}</td>{cells}<td>{err_cell}</td></tr>"
        )
    return f"<table><tr><th></th>{head}<th>hand error [mm]</th></tr>{''.join(body)}</table>"


def write_report(
    path: Path,
    title: str,
    summary: str,
    metrics: Mapping[str, Mapping[str, Any]],
    figures: Mapping[str, str],
    table1: Mapping[str, Any] | None = None,
    videos: Mapping[str, str] | None = None,
    notes: str = "",
) -> Path:
    """Write a self-contained HTML report next to its figures (paths relative to ``path``).

    Args:
        path: the report file (``report.html``).
        title: page title.
        summary: one paragraph saying what happened (plain text).
        metrics: run name -> metrics dict, shown side by side.
        figures: caption -> PNG path relative to the report.
        table1: the Table I JSON, if any.
        videos: caption -> MP4 path relative to the report.
        notes: plain-text notes shown at the end.
    """
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1><p>{html.escape(summary)}</p>",
        "<h2>Metrics</h2>",
        metrics_table(metrics),
    ]
    for caption, fig in figures.items():
        parts.append(f"<h2>{html.escape(caption)}</h2><img src='{html.escape(fig)}'>")
    if table1 is not None:
        parts += [
            "<h2>Table I: the same hand target without and with the scapula</h2>",
            table1_html(table1),
        ]
    for caption, vid in (videos or {}).items():
        parts.append(
            f"<h2>{html.escape(caption)}</h2>"
            f"<video controls src='{html.escape(vid)}'></video>"
            f"<p class='note'><a href='{html.escape(vid)}'>{html.escape(vid)}</a></p>"
        )
    if notes:
        parts.append(f"<h2>Notes</h2><p class='note'>{html.escape(notes)}</p>")
    parts.append("</body></html>\n")
    return atomic_write_bytes(Path(path), "".join(parts).encode())
