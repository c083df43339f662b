"""Steer the wheel (paper §V) with a body image saved by a learning run.

    python examples/steer_with_saved_body_image.py BODY_IMAGE_DIR OUTPUT_DIR [--seed 1]

Writes OUTPUT_DIR/metrics.json, trace.csv and wheel_angle.png. Use the seed the body image was
learned on (the same robot). BODYIMAGE_TINY=1 runs a short protocol (for the tests).
"""

import argparse
import os
from dataclasses import replace
from pathlib import Path

from bodyimage.experiments import SteeringConfig, steer_and_record
from bodyimage.robot import RobotModel
from bodyimage.selfimage import BodyImage

parser = argparse.ArgumentParser()
parser.add_argument("body_image")
parser.add_argument("output")
parser.add_argument("--seed", type=int, default=1)
parser.add_argument("--amplitude-deg", type=float, default=10.0)
args = parser.parse_args()

config = SteeringConfig(amplitude_deg=args.amplitude_deg)
if os.environ.get("BODYIMAGE_TINY") == "1":
    config = replace(config, ramp_s=0.3, hold_s=0.1, width=640, height=480)
image = BodyImage.load(Path(args.body_image), RobotModel())
result, _ = steer_and_record(args.seed, image, args.body_image, config, Path(args.output), None)
print(
    f"hand came off: {result.grip_lost is not None}; wheel {result.wheel_angle_min_deg:+.1f} to "
    f"{result.wheel_angle_max_deg:+.1f} deg; trace in {Path(args.output) / result.trace}"
)
