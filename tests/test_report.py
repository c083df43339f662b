"""Report building blocks: plots, video and the HTML page."""

import cv2
import numpy as np
import pytest

from bodyimage.exceptions import BodyImageError
from bodyimage.report.html import metrics_table, write_report
from bodyimage.report.plots import plot_learning_curve, plot_wheel_angle
from bodyimage.report.video import VideoRecorder


def test_wheel_angle_plot_is_a_png(tmp_path):
    t = np.linspace(0, 10, 200)
    target = 10 * np.sin(t)
    measured = [None if i % 17 == 0 else v + 0.2 for i, v in enumerate(target)]
    path = plot_wheel_angle(
        t, target, target * 0.95, measured, tmp_path / "w.png", grip_lost=[("left", 3.2)]
    )
    img = cv2.imread(str(path))
    assert img is not None and img.shape[0] > 200 and img.std() > 5


def test_learning_curve_plot(tmp_path):
    metrics = {
        "seed": 0,
        "geometric": {"hand_error_mm_median": 30.0, "joint_error_deg_rms": 3.0},
        "rounds": [
            {
                "postures_seen": 50 * (i + 1),
                "hand_error_mm_median": 30.0 / (i + 2),
                "joint_error_deg_rms": 3.0 / (i + 1.5),
            }
            for i in range(4)
        ],
    }
    assert cv2.imread(str(plot_learning_curve(metrics, tmp_path / "l.png"))) is not None


def test_video_is_complete_or_absent(tmp_path):
    path = tmp_path / "run.mp4"
    with VideoRecorder(path, fps=10, size=(64, 48)) as video:
        for i in range(12):
            video.add(np.full((48, 64, 3), 20 * i, np.uint8))
    cap = cv2.VideoCapture(str(path))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 12
    broken = tmp_path / "broken.mp4"
    with pytest.raises(BodyImageError, match="does not match"):
        with VideoRecorder(broken, fps=10, size=(64, 48)) as video:
            video.add(np.zeros((10, 10, 3), np.uint8))
    assert not broken.exists() and not list(tmp_path.glob(".broken*"))


def test_html_report_shows_metrics_side_by_side(tmp_path):
    before = {
        "grip_lost": True,
        "grip_lost_at_s": 1.25,
        "hand_rim_distance_mm": {"left": {"mean": 4.0}},
    }
    after = {
        "grip_lost": False,
        "grip_lost_at_s": None,
        "hand_rim_distance_mm": {"left": {"mean": 1.0}},
    }
    table = metrics_table({"before": before, "after": after})
    assert table.count("<tr>") == 4
    assert "1.25" in table and "–" in table
    page = write_report(
        tmp_path / "report.html",
        "Demo <seed 0>",
        "summary",
        {"before": before},
        {"Wheel": "w.png"},
        videos={"Run": "run.mp4"},
    )
    text = page.read_text()
    assert "Demo &lt;seed 0&gt;" in text and "src='w.png'" in text and "<video" in text
