"""The README's picture of a recording (docs/recording.png): a run's Rerun recording in Rerun's
bundled web viewer, captured by headless Chromium (Debian's ``chromium``; software WebGL).

    bodyimage steer --seed 0 -o out/steer0 --record out/steer0.rrd
    python studies/recording_screenshot.py out/steer0.rrd docs/recording.png

It serves the recording as the tests do (``tests/browser.py``: ``RerunWebViewer``, the page
script that waits until the viewer holds the whole recording) and writes the page's screenshot.
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

_PATH = Path(__file__).resolve().parents[1] / "tests" / "browser.py"
_SPEC = importlib.util.spec_from_file_location("tests_browser", _PATH)
browser = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(browser)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path, help="a .rrd file (from --record)")
    parser.add_argument("png", type=Path, help="the screenshot to write")
    parser.add_argument("--size", default="1600x900", help="the window, px (WIDTHxHEIGHT)")
    parser.add_argument("--wait-ms", type=int, default=8000, help="drawing time after loading")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    with browser.RerunWebViewer(args.recording) as viewer:
        seen = browser.run_in_page(
            viewer.url,
            browser.rerun_viewer_state(args.wait_ms),
            timeout=300,
            flags=browser.SOFTWARE_WEBGL,
            screenshot=args.png,
            size=(width, height),
        )
    if not seen["started"] or seen["panicked"]:
        raise SystemExit(f"the viewer did not show the recording: {seen.get('panic')}")
    print(f"wrote {args.png} ({args.png.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
