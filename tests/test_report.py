"""Report building blocks: plots, video and the HTML page."""

import cv2
import numpy as np
import pytest

from bodyimage.exceptions import BodyImageError
from bodyimage.report.html import label, metrics_table, write_report
from bodyimage.report.plots import plot_learning_curve, plot_wheel_angle
from bodyimage.report.video import VideoRecorder, draw_caption
from browser import CHECK_MEDIA, run_in_page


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
    fourcc = int(cap.get(cv2.CAP_PROP_FOURCC))
    assert fourcc.to_bytes(4, "little") in (b"avc1", b"h264", b"H264")  # what browsers play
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
    # Human names and units, never the raw keys.
    assert (
        "left hand&#x27;s distance from the rim, mean" in table and "<td class='name'>mm<" in table
    )
    assert "hand_rim_distance_mm" not in table and "grip_lost" not in table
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


def test_metric_names_say_the_unit_without_the_key():
    assert label("tracking_rms_deg") == ("wheel angle minus target, RMS (both hands on)", "deg")
    assert label("some_force_N.left") == ("some force, left", "N")
    assert label("hand_orientation_error_rad") == ("hand orientation error", "rad")


def test_caption_is_drawn_on_the_frame():
    frame = np.zeros((48, 320, 3), np.uint8)
    out = draw_caption(frame, "seed 0, t = 1.0 s")
    assert out[:26].max() == 255 and out[30:].max() == 0 and frame.max() == 0


def test_report_plays_in_chromium(tmp_path):
    """The page loads in Chromium, its image decodes, its video has a duration and plays to
    the end."""
    t = np.linspace(0, 4, 50)
    plot_wheel_angle(t, 10 * np.sin(t), 9 * np.sin(t), list(9 * np.sin(t)), tmp_path / "w.png")
    with VideoRecorder(tmp_path / "run.mp4", fps=10, size=(320, 240)) as video:
        for i in range(20):
            frame = np.full((240, 320, 3), 60, np.uint8)
            frame[:, 10 * i : 10 * i + 20] = 250
            video.add(frame, f"frame {i}")
    page = write_report(
        tmp_path / "report.html",
        "Browser check",
        "summary",
        {"run": {"grip_lost": False}},
        {"Wheel": "w.png"},
        videos={"Run": "run.mp4"},
    )
    seen = run_in_page(page.as_uri(), CHECK_MEDIA)
    assert seen["title"] == "Browser check"
    assert seen["images"] == [
        {"src": "w.png", "decoded": True, "width": seen["images"][0]["width"]}
    ]
    assert seen["images"][0]["width"] > 100
    (video,) = seen["videos"]
    assert video["error"] is None and video["played"] is True, video
    assert video["duration"] == pytest.approx(2.0, abs=0.15) and video["width"] == 320
    assert video["ended"] and video["currentTime"] == pytest.approx(video["duration"], abs=0.05)
