"""Learn the self-body image of one simulated robot online from vision (paper §IV-B).

    python examples/learn_on_a_seed.py OUTPUT_DIR [--seed 1] [--postures 300]

Writes OUTPUT_DIR/body_image.pt (+ .json), metrics.json, trace.csv, learning_curve.png; the
folder is what `bodyimage steer --body-image` and examples/steer_with_saved_body_image.py load.
BODYIMAGE_TINY=1 runs a tiny version (2 postures, small images: seconds, for the tests).
Rendering is offscreen: set MUJOCO_GL=egl on a machine without a display.
"""

import argparse
import os
from dataclasses import replace

from bodyimage.cli import default_cache_dir
from bodyimage.experiments import LearningConfig, LearningRun

parser = argparse.ArgumentParser()
parser.add_argument("output")
parser.add_argument("--seed", type=int, default=1)
parser.add_argument("--postures", type=int, default=300)
args = parser.parse_args()

config = LearningConfig(postures=args.postures)
if os.environ.get("BODYIMAGE_TINY") == "1":
    config = replace(
        config,
        postures=2,
        postures_per_round=2,
        update_every=2,
        eval_postures=1,
        settle_s=0.4,
        refinements=1,
        width=640,
        height=480,
    )
result = LearningRun(args.seed, args.output, config, cache_dir=default_cache_dir()).run()
before, after = result.geometric, result.final
print(
    f"seed {args.seed}: hand error {before.hand_error_mm_median:.1f} mm -> "
    f"{after.hand_error_mm_median:.1f} mm (median) after {config.postures} postures"
)
