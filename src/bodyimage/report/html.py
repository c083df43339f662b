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


#: Human names and units of the metrics, by key (nested keys joined with dots). Keys not
#: listed get a name made from the key (:func:`label`).
LABELS: dict[str, tuple[str, str]] = {
    "seed": ("simulated robot (seed)", ""),
    "severity": ("severity (0 ideal, 1 default)", ""),
    "body_image": ("body image", ""),
    "amplitude_deg": ("protocol amplitude", "deg"),
    "cycles": ("protocol cycles", ""),
    "grip_lost": ("a hand came off the wheel", ""),
    "grip_lost_at_s": ("when it came off (from the start)", "s"),
    "grip_lost_side": ("which hand came off", ""),
    "wheel_angle_max_deg": ("wheel angle reached, largest", "deg"),
    "wheel_angle_min_deg": ("wheel angle reached, smallest", "deg"),
    "tracking_rms_deg": ("wheel angle minus target, RMS (both hands on)", "deg"),
    "marker_wheel_angle_rms_error_deg": ("hub-marker wheel angle error, RMS", "deg"),
    "hand_rim_distance_mm.left.mean": ("left hand's distance from the rim, mean", "mm"),
    "hand_rim_distance_mm.left.max": ("left hand's distance from the rim, largest", "mm"),
    "hand_rim_distance_mm.right.mean": ("right hand's distance from the rim, mean", "mm"),
    "hand_rim_distance_mm.right.max": ("right hand's distance from the rim, largest", "mm"),
    "tension_min_N": ("lowest muscle tension (after the first second)", "N"),
    "tension_max_N": ("highest muscle tension", "N"),
    "tension_saturated": ("a muscle hit its tension limit", ""),
    "grip_peak_force_N.left": ("left hand's peak grip force", "N"),
    "grip_peak_force_N.right": ("right hand's peak grip force", "N"),
    "grip_from_vision.left": ("left hand's hold seen by the camera", ""),
    "grip_from_vision.right": ("right hand's hold seen by the camera", ""),
    "calibration_error_deg": ("calibration error, RMS over the joints", "deg"),
    "hand_error_mm_median": ("hand error: target to reached hand, median", "mm"),
    "joint_error_deg_rms": ("joint error: true minus target angle, RMS", "deg"),
    "arm_joint_error_moving_hand_deg_rms": (
        "…the arms' part of it that moves the hand, RMS",
        "deg",
    ),
    "arm_joint_error_null_space_deg_rms": (
        "…the arms' part in the hand's null space (the teacher cannot see it), RMS",
        "deg",
    ),
    "grip_peak_opening_pull_N.left": ("left hand's peak pull along its opening direction", "N"),
    "grip_peak_opening_pull_N.right": ("right hand's peak pull along its opening direction", "N"),
    "grip_squeeze_N": ("the fingers' squeeze on the rim (--grip-squeeze)", "N"),
    "postures": ("postures collected", ""),
    "postures_seen": ("postures collected", ""),
    "accepted": ("teacher samples accepted (both arms)", ""),
    "relative_to": ("hand pose estimated relative to", ""),
}
#: Keys never shown in a metrics table (bookkeeping, file names, per-round lists).
HIDDEN = {"format_version", "trace", "rounds", "body_image_learned_on", "final", "geometric"}
_UNITS = {"deg": "deg", "rad": "rad", "mm": "mm", "m": "m", "s": "s", "N": "N", "Nm": "N m"}


def label(key: str) -> tuple[str, str]:
    """(human name, unit) of a metric key such as ``hand_rim_distance_mm.left.mean``."""
    if key in LABELS:
        return LABELS[key]
    parts = key.split(".")
    words, unit = parts[0].split("_"), ""
    for i, w in enumerate(words):  # the unit is the key's word that names one: ..._mm_...
        if w in _UNITS and i > 0:
            unit = _UNITS[w]
            words = words[:i] + words[i + 1 :]
            break
    name = " ".join(words)
    return (", ".join([name, *parts[1:]]), unit)


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    if isinstance(value, Mapping):
        return ", ".join(f"{html.escape(str(k))}: {_fmt(v)}" for k, v in value.items())
    return html.escape(str(value))


def _flatten(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Metrics as ``{dotted key: value}``: nested dicts opened, a calibration-error dict (one
    value a joint) summarised as its RMS, hidden keys left out."""
    import math

    out: dict[str, Any] = {}
    for key, value in metrics.items():
        if key in HIDDEN:
            continue
        name = f"{prefix}{key}"
        if key == "calibration_error_deg" and isinstance(value, Mapping) and value:
            out[name] = math.sqrt(sum(v * v for v in value.values()) / len(value))
        elif isinstance(value, Mapping):
            out.update(_flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def metrics_table(columns: Mapping[str, Mapping[str, Any]]) -> str:
    """An HTML table with one row per metric (human name and unit) and one column per run."""
    flat = {name: _flatten(m) for name, m in columns.items()}
    keys: list[str] = []
    for m in flat.values():
        keys += [k for k in m if k not in keys]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    rows = [f"<tr><th>metric</th><th>unit</th>{head}</tr>"]
    for k in keys:
        name, unit = label(k)
        cells = "".join(f"<td>{_fmt(flat[c].get(k))}</td>" for c in columns)
        rows.append(
            f"<tr><td class='name'>{html.escape(name)}</td>"
            f"<td class='name'>{html.escape(unit)}</td>{cells}</tr>"
        )
    return "<table>" + "".join(rows) + "</table>"


def table1_html(table1: Mapping[str, Any]) -> str:
    """Table I (degrees) from the ``bodyimage table1`` JSON (schema ``table1``; a file of format
    0, without ``format_version``, has each column's radians in its rows): its ``columns`` (a
    file without them, Kengoro's)."""
    import math

    from bodyimage.posture.table1 import TABLE1_JOINTS

    rows = table1.get("rows", [])
    if not rows:
        return "<p>Table I not available.</p>"
    angles = [r.get("angles_rad", r) for r in rows]
    cols = [c for c in table1.get("columns", TABLE1_JOINTS) if c in angles[0]]
    head = "".join(f"<th>{html.escape(c.replace('_', ' '))} (deg)</th>" for c in cols)
    body = []
    for r, a in zip(rows, angles, strict=True):
        cells = "".join(f"<td>{math.degrees(a[c]):.1f}</td>" for c in cols)
        err = r.get("hand_error_m")
        err_cell = "–" if err is None else f"{err * 1000:.3f}"
        body.append(
            f"<tr><td class='name'>{html.escape(r['label'])}</td>{cells}<td>{err_cell}</td></tr>"
        )
    return f"<table><tr><th></th>{head}<th>hand error (mm)</th></tr>{''.join(body)}</table>"


def write_report(
    path: Path,
    title: str,
    summary: str,
    metrics: Mapping[str, Mapping[str, Any]],
    figures: Mapping[str, str | tuple[str, str]],
    table1: Mapping[str, Any] | None = None,
    videos: Mapping[str, str] | None = None,
    notes: str = "",
    tables: Mapping[str, tuple[Mapping[str, Mapping[str, Any]], str]] | None = None,
    links: Mapping[str, tuple[str, str]] | None = None,
) -> Path:
    """Write a self-contained HTML report next to its figures (paths relative to ``path``).

    Args:
        path: the report file (``report.html``).
        title: page title.
        summary: one paragraph saying what happened (plain text).
        metrics: run name -> metrics dict, shown side by side.
        figures: caption -> PNG path relative to the report, or (path, a sentence on what the
            figure shows).
        table1: the Table I JSON, if any.
        videos: caption -> MP4 path relative to the report.
        notes: plain-text notes shown at the end.
        tables: further metrics tables after the first: caption -> (columns as for
            ``metrics``, a sentence on what they mean).
        links: files beside the report to open with another program (a Rerun recording):
            caption -> (path relative to the report, a sentence on how to open it).
    """
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1><p>{html.escape(summary)}</p>",
        "<h2>Metrics</h2>",
        metrics_table(metrics),
    ]
    for caption, (columns, text) in (tables or {}).items():
        parts += [f"<h2>{html.escape(caption)}</h2>", metrics_table(columns)]
        if text:
            parts.append(f"<p class='note'>{html.escape(text)}</p>")
    for caption, fig in figures.items():
        src, text = (fig, "") if isinstance(fig, str) else fig
        parts.append(
            f"<h2>{html.escape(caption)}</h2><img src='{html.escape(src)}' "
            f"alt='{html.escape(caption)}'>"
        )
        if text:
            parts.append(f"<p class='note'>{html.escape(text)}</p>")
    if table1 is not None:
        parts += [
            "<h2>Table I: the same hand target without and with the scapula</h2>",
            table1_html(table1),
        ]
    for caption, vid in (videos or {}).items():
        parts.append(
            f"<h2>{html.escape(caption)}</h2>"
            f"<video controls preload='metadata' src='{html.escape(vid)}'></video>"
            f"<p class='note'><a href='{html.escape(vid)}'>{html.escape(vid)}</a> (H.264)</p>"
        )
    for caption, (href, text) in (links or {}).items():
        parts.append(
            f"<h2>{html.escape(caption)}</h2><p><a href='{html.escape(href)}'>"
            f"{html.escape(href)}</a></p><p class='note'>{html.escape(text)}</p>"
        )
    if notes:
        parts.append(f"<h2>Notes</h2><p class='note'>{html.escape(notes)}</p>")
    parts.append("</body></html>\n")
    return atomic_write_bytes(Path(path), "".join(parts).encode())
