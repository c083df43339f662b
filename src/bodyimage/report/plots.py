"""Matplotlib figures of the experiments, written atomically as PNG."""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bodyimage.io import atomic_write_bytes  # noqa: E402


def save_figure(fig, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return atomic_write_bytes(Path(path), buf.getvalue())


def plot_wheel_angle(
    time_s: Sequence[float],
    target_deg: Sequence[float],
    true_deg: Sequence[float],
    measured_deg: Sequence[float | None],
    path: Path,
    title: str = "Steering wheel angle",
    grip_lost: Sequence[tuple[str, float]] = (),
) -> Path:
    """Target, marker-measured and true wheel angle over time (the paper's Fig. of §V).

    Args:
        time_s: sample times (s).
        target_deg: target wheel angle (deg) at each time.
        true_deg: ground-truth wheel angle (deg) at each time.
        measured_deg: wheel angle from the hub marker (deg), None where the marker gave none.
        path: PNG file to write.
        grip_lost: (side, time) of each hand that came off, drawn as vertical lines.
    """
    t = np.asarray(time_s, dtype=float)
    fig, ax = plt.subplots(figsize=(8, 3.6))
    ax.plot(t, target_deg, "k--", lw=1.2, label="target")
    ax.plot(t, true_deg, color="tab:blue", lw=1.6, label="true (simulator)")
    meas = np.array([np.nan if m is None else m for m in measured_deg], dtype=float)
    ax.plot(t, meas, ".", color="tab:orange", ms=3, label="AR marker")
    for side, when in grip_lost:
        ax.axvline(when, color="tab:red", lw=1)
        ax.annotate(
            f"{side} hand off",
            (when, ax.get_ylim()[1]),
            color="tab:red",
            ha="left",
            va="top",
            fontsize=8,
        )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("wheel angle [deg]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    return save_figure(fig, path)


def plot_hand_tracking(
    time_s: Sequence[float],
    target_mm: Mapping[str, Sequence[float]],
    true_mm: Mapping[str, Sequence[float]],
    error_mm: Mapping[str, Sequence[float]],
    measured_mm: Mapping[str, Sequence[float]] | None,
    path: Path,
    title: str = "Hand tracking",
) -> Path:
    """A hand tracking a moving target: above, the target's, the true hand's and the
    marker-measured hand's displacement (mm) per named series (e.g. ``right y``), the target
    dashed, the markers' as dots; below, each arm's hand error (mm, true hand to its target)
    over time (s).

    Args:
        time_s: sample times, s.
        target_mm: per series, the target's displacement at each time, mm.
        true_mm: per series (the same names), the true hand's displacement, mm.
        error_mm: per arm, the hand error at each time, mm.
        measured_mm: per series, the displacement the AR markers measured, mm, NaN where
            none (None: no markers).
        path: PNG file to write.
    """
    t = np.asarray(time_s, dtype=float)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5.6), sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (name, series) in enumerate(target_mm.items()):
        colour = colours[k % len(colours)]
        top.plot(t, series, "--", color=colour, lw=1.2, label=f"{name} target")
        top.plot(t, true_mm[name], color=colour, lw=1.4, label=f"{name} true (simulator)")
        if measured_mm is not None:
            top.plot(t, measured_mm[name], ".", color=colour, ms=2.5, label=f"{name} AR marker")
    top.set_ylabel("displacement [mm]")
    top.set_title(title)
    top.grid(alpha=0.3)
    top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    for side, series in error_mm.items():
        e = np.asarray(series, dtype=float)
        bottom.plot(t, e, lw=1.4, label=f"{side} hand, median {np.median(e):.1f} mm")
    bottom.set_xlabel("time [s]")
    bottom.set_ylabel("hand error [mm]")
    bottom.set_ylim(bottom=0.0)
    bottom.grid(alpha=0.3)
    bottom.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return save_figure(fig, path)


def plot_learning_curve(metrics: dict, path: Path) -> Path:
    """Hand and joint error against postures seen, from a learning ``metrics.json`` dict, with a
    legend naming both curves and their axes."""
    rounds = metrics["rounds"]
    seen = [0] + [r["postures_seen"] for r in rounds]
    hand = [metrics["geometric"]["hand_error_mm_median"]] + [
        r["hand_error_mm_median"] for r in rounds
    ]
    joint = [metrics["geometric"]["joint_error_deg_rms"]] + [
        r["joint_error_deg_rms"] for r in rounds
    ]
    fig, ax1 = plt.subplots(figsize=(6.5, 3.6))
    ax1.plot(seen, hand, "o-", color="tab:blue", label="hand error (median)")
    ax1.set_xlabel("postures seen")
    ax1.set_ylabel("hand error [mm]", color="tab:blue")
    ax1.set_ylim(bottom=0)
    ax2 = ax1.twinx()
    ax2.plot(seen, joint, "s--", color="tab:green", label="joint error (RMS)")
    ax2.set_ylabel("joint error [deg]", color="tab:green")
    ax2.set_ylim(bottom=0)
    ax1.set_title(f"Self-body image learning (seed {metrics.get('seed', '?')})")
    ax1.grid(alpha=0.3)
    lines = ax1.get_lines() + ax2.get_lines()
    ax1.legend(
        lines,
        [
            "hand error: target to reached hand, median [mm] (left axis)",
            "joint error: true minus target angle, RMS [deg] (right axis)",
        ],
        loc="lower left",
        fontsize=8,
    )
    return save_figure(fig, path)
