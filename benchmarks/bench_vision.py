"""Benchmark: head-camera render time and marker detection + pose time per frame.

Floors (issue 5) at 640x480: <= 50 ms render, <= 5 ms detection plus pose; issue 16: <= 2 ms
detection plus pose with the same results. Detection is timed with tracking (the detector's
default) and, on the same frames, searching the whole image (the baseline). Also measured at the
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
    """Render and detection times per frame; detection both with tracking (the default: only
    windows around the last frame's markers) and searching the whole image every time, on the
    same frames, with whether the two found the same corners and poses bit for bit.

    The two take turns at running first after the render: the first detection after a render
    runs on caches the renderer has flushed (the loop's case, ``..._ms_median``), the second on
    warm ones (``..._warm_ms_median``).
    """
    from bodyimage.vision.detection import MarkerDetector
    from bodyimage.vision.estimator import JointAngleEstimator, MarkerLayout

    est = JointAngleEstimator(robot, MarkerLayout.nominal(robot), width, height)
    detectors = {
        "tracked": est.detector,
        "whole": MarkerDetector(est.intrinsics, est.layout.sizes, track=False),
    }
    plant.camera_image(width, height)  # the renderer is created once and reused
    render, seen, same = [], [], []
    times = {(name, when): [] for name in detectors for when in ("cold", "warm")}
    for k in range(frames):
        plant.step(0.02)
        t0 = time.perf_counter()
        img = plant.camera_image(width, height)
        render.append(time.perf_counter() - t0)
        order = ("tracked", "whole") if k % 2 == 0 else ("whole", "tracked")
        found = {}
        for name, when in zip(order, ("cold", "warm"), strict=True):
            t0 = time.perf_counter()
            found[name] = detectors[name].detect(img)
            times[name, when].append(time.perf_counter() - t0)
        seen.append(len(found["tracked"].observations))
        same.append(_same(found["tracked"], found["whole"]))

    def ms(name, when):
        return 1000 * float(np.median(times[name, when]))

    return {
        "width": width,
        "height": height,
        "render_ms_median": 1000 * float(np.median(render)),
        "detection_and_pose_ms_median": ms("tracked", "cold"),
        "detection_and_pose_warm_ms_median": ms("tracked", "warm"),
        "detection_and_pose_whole_image_ms_median": ms("whole", "cold"),
        "detection_and_pose_whole_image_warm_ms_median": ms("whole", "warm"),
        "searches": dict(detectors["tracked"].searches),
        "tracked_identical_to_whole_image": all(same),
        "markers_posed_mean": float(np.mean(seen)),
    }  # fmt: skip


def _same(a, b) -> bool:
    """Whether two detections of one image found the same markers with identical poses."""
    return set(a.observations) == set(b.observations) and all(
        np.array_equal(a.observations[m].corners, b.observations[m].corners)
        and np.array_equal(a.observations[m].transform(), b.observations[m].transform())
        for m in a.observations
    )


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
        "floors_640x480": {
            "render_ms": 50,
            "detection_and_pose_ms": 5,
            "detection_and_pose_ms_issue_16": 2,
        },
        "meets_floors": base["render_ms_median"] <= 50
        and base["detection_and_pose_ms_median"] <= 5,
        "meets_issue_16_floor": base["detection_and_pose_ms_median"] <= 2
        and base["tracked_identical_to_whole_image"],
    }
    print(write_result("vision", result))
    for r in rows:
        print(
            f"{r['width']}x{r['height']}: render {r['render_ms_median']:.1f} ms, "
            f"detect+pose tracked {r['detection_and_pose_ms_median']:.2f} ms (warm "
            f"{r['detection_and_pose_warm_ms_median']:.2f}; {r['searches']}), whole image "
            f"{r['detection_and_pose_whole_image_ms_median']:.2f} ms (warm "
            f"{r['detection_and_pose_whole_image_warm_ms_median']:.2f}); identical: "
            f"{r['tracked_identical_to_whole_image']}"
        )
    if "--accuracy" in sys.argv:
        from bodyimage.experiments.vision_accuracy import run

        acc = run(postures_per_seed=40)
        print(write_result("vision_accuracy", acc))
        print(acc)
    return result


if __name__ == "__main__":
    main()
