"""Benchmark: head-camera render time and marker detection + pose time per frame.

Floors (issue 5) at 640x480: <= 50 ms render, <= 5 ms detection plus pose. Also measured at the
resolution the experiments use (960x720). Writes benchmarks/results/vision.json; with --accuracy
it also runs the accuracy experiment over seeds 0-4 (>= 200 hand samples) into
benchmarks/results/vision_accuracy.json.
"""

from __future__ import annotations

import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from common import pin_one_core, write_result  # noqa: E402


def time_resolution(plant, robot, width: int, height: int, frames: int = 60) -> dict:
    from bodyimage.vision.estimator import JointAngleEstimator, MarkerLayout

    est = JointAngleEstimator(robot, MarkerLayout.nominal(robot), width, height)
    plant.camera_image(width, height)  # the renderer is created once and reused
    render, detect, seen = [], [], []
    for _ in range(frames):
        plant.step(0.02)
        t0 = time.perf_counter()
        img = plant.camera_image(width, height)
        t1 = time.perf_counter()
        det = est.detector.detect(img)
        t2 = time.perf_counter()
        render.append(t1 - t0)
        detect.append(t2 - t1)
        seen.append(len(det.observations))
    return {
        "width": width,
        "height": height,
        "render_ms_median": 1000 * float(np.median(render)),
        "detection_and_pose_ms_median": 1000 * float(np.median(detect)),
        "markers_posed_mean": float(np.mean(seen)),
    }


def main() -> dict:
    pin_one_core()
    from bodyimage.robot.model import RobotModel
    from bodyimage.sim.plant import Plant

    robot = RobotModel()
    plant = Plant(0, wheel="removed")
    plant.initial_posture()
    rows = [time_resolution(plant, robot, 640, 480), time_resolution(plant, robot, 960, 720)]
    plant.close()
    base = rows[0]
    result = {
        "frames": rows,
        "floors_640x480": {"render_ms": 50, "detection_and_pose_ms": 5},
        "meets_floors": base["render_ms_median"] <= 50
        and base["detection_and_pose_ms_median"] <= 5,
    }
    print(write_result("vision", result))
    for r in rows:
        print(
            f"{r['width']}x{r['height']}: render {r['render_ms_median']:.1f} ms, "
            f"detect+pose {r['detection_and_pose_ms_median']:.2f} ms"
        )
    if "--accuracy" in sys.argv:
        from bodyimage.experiments.vision_accuracy import run

        acc = run(postures_per_seed=40)
        print(write_result("vision_accuracy", acc))
        print(acc)
    return result


if __name__ == "__main__":
    main()
