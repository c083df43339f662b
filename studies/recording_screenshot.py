"""The README's picture of a recording (docs/recording.png): a steering run's Rerun recording in
Rerun's bundled web viewer, captured by headless Chromium (Debian's ``chromium``; software
WebGL).

    python studies/recording_screenshot.py docs/recording.png [--recording FILE.rrd]

Without ``--recording`` it records the demo's quick steering protocol (±10°, 0.6 s ramps) on
robot 0 with the geometric body image, as ``bodyimage steer --record`` records the full one.
It serves the recording as the tests do (``tests/browser.py``: ``RerunWebViewer``, and the page
script that waits until the viewer holds the recording) and writes the page's screenshot.
"""

from __future__ import annotations

import argparse
import importlib.util
import tempfile
from pathlib import Path

_PATH = Path(__file__).resolve().parents[1] / "tests" / "browser.py"
_SPEC = importlib.util.spec_from_file_location("tests_browser", _PATH)
browser = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(browser)


def record_steering(path: Path) -> None:
    """The demo's quick steering run of robot 0, geometric body image, recorded to ``path``."""
    from bodyimage.caches import pretraining_cache_dir
    from bodyimage.experiments.demo import demo_configs
    from bodyimage.experiments.rerun_recording import recorders
    from bodyimage.experiments.steering import run_steering
    from bodyimage.report.rerun import RecordingFile
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    robot = RobotModel()
    image, _ = pretrain(robot, PretrainConfig.for_robot(robot), pretraining_cache_dir())
    title = "steering, seed 0, geometric body image"
    with RecordingFile(path, title) as recording:
        watch = recorders(recording, robot, [("", "steering", title)])
        run_steering(0, image, demo_configs(quick=True)[1], observers=watch)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("png", type=Path, help="the screenshot to write")
    parser.add_argument("--recording", type=Path, help="a .rrd file (default: record one)")
    parser.add_argument("--size", default="1600x900", help="the window, px (WIDTHxHEIGHT)")
    parser.add_argument("--wait-ms", type=int, default=10000, help="drawing time after loading")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    with tempfile.TemporaryDirectory() as work:
        recording = args.recording
        if recording is None:
            recording = Path(work) / "steering.rrd"
            record_steering(recording)
        with browser.RerunWebViewer(recording) as viewer:
            seen = browser.run_in_page(
                viewer.url,
                browser.rerun_viewer_state(args.wait_ms),
                timeout=400,
                flags=browser.SOFTWARE_WEBGL,
                screenshot=args.png,
                size=(width, height),
            )
    if not seen["started"] or seen["panicked"]:
        raise SystemExit(f"the viewer did not show the recording: {seen.get('panic')}")
    print(f"wrote {args.png} ({args.png.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
