"""Rendering, plots, HTML report, video and Rerun recordings."""

from typing import TYPE_CHECKING

from bodyimage.lazy import lazy_names

if TYPE_CHECKING:  # what static tools (type checkers, the API reference) read
    from bodyimage.report.html import write_report
    from bodyimage.report.plots import plot_hand_tracking, plot_learning_curve, plot_wheel_angle
    from bodyimage.report.render import render_camera, save_png, select_offscreen_gl
    from bodyimage.report.rerun import RecordingFile, view_recording
    from bodyimage.report.sweep import write_sweep_page
    from bodyimage.report.video import VideoRecorder

__all__ = [
    "RecordingFile",
    "VideoRecorder",
    "plot_hand_tracking",
    "plot_learning_curve",
    "plot_wheel_angle",
    "render_camera",
    "save_png",
    "select_offscreen_gl",
    "view_recording",
    "write_report",
    "write_sweep_page",
]
#: Where each name lives. They load on first use, so that ``bodyimage.report.render`` can choose
#: MuJoCo's GL backend before MuJoCo is imported.
_HOME = {
    "write_report": "bodyimage.report.html",
    "plot_learning_curve": "bodyimage.report.plots",
    "plot_hand_tracking": "bodyimage.report.plots",
    "plot_wheel_angle": "bodyimage.report.plots",
    "render_camera": "bodyimage.report.render",
    "save_png": "bodyimage.report.render",
    "select_offscreen_gl": "bodyimage.report.render",
    "write_sweep_page": "bodyimage.report.sweep",
    "VideoRecorder": "bodyimage.report.video",
    "RecordingFile": "bodyimage.report.rerun",
    "view_recording": "bodyimage.report.rerun",
}


__getattr__ = lazy_names(__name__, _HOME)
