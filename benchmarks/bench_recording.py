"""What `--record` costs: a short steering run and a short learning run, each with and without
a Rerun recording (docs/architecture.md, "Recordings"), alternated, their wall-clock and CPU
times (the process's, Rerun's encoding threads included) and the recording's size.

    python benchmarks/bench_recording.py [--repeats 3]   # -> benchmarks/results/recording.json

The runs with and without a recording end bit for bit alike (tests/test_rerun_recording.py).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from common import write_result


def timed(run) -> tuple[float, float]:
    """(wall-clock s, CPU s of the process) of ``run()``."""
    wall, cpu = time.perf_counter(), time.process_time()
    run()
    return time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    from bodyimage.caches import pretraining_cache_dir
    from bodyimage.experiments.demo import demo_configs
    from bodyimage.experiments.learning import LearningConfig, LearningRun
    from bodyimage.experiments.rerun_recording import recorders
    from bodyimage.experiments.steering import run_steering
    from bodyimage.report.rerun import RecordingFile
    from bodyimage.robot.model import RobotModel
    from bodyimage.selfimage.pretrain import PretrainConfig, pretrain

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    robot, cache = RobotModel(), pretraining_cache_dir()
    image, _ = pretrain(robot, PretrainConfig.for_robot(robot), cache)
    steering = replace(demo_configs(quick=True)[1], width=960, height=720)  # 4.9 s of protocol
    learning = LearningConfig(postures=6, postures_per_round=6, eval_postures=2)
    work = Path(tempfile.mkdtemp())

    def steer(record: Path | None):
        if record is None:
            return lambda: run_steering(0, image, steering)

        def run():
            with RecordingFile(record) as recording:
                watch = recorders(recording, robot, [("", "steering", "steering")])
                run_steering(0, image, steering, observers=watch)

        return run

    def learn(record: Path | None, k: int):
        def run():
            out = work / f"learn{k}{'r' if record else ''}"
            if record is None:
                return LearningRun(0, out, learning, cache_dir=cache, robot=robot).run()
            with RecordingFile(record) as recording:
                watch = recorders(recording, robot, [("", "learning", "learning")])
                LearningRun(0, out, learning, cache_dir=cache, robot=robot, observers=watch).run()

        return run

    steer(None)()  # compiles and warms up, as does a first learning run
    learn(None, -1)()
    result: dict = {
        "steering": {"protocol_s": steering.duration, "frames": "960x720"},
        "learning": {"postures": learning.postures},
    }
    for kind, make in (("steering", lambda r, k: steer(r)), ("learning", learn)):
        plain, recorded = [], []
        for k in range(args.repeats):
            plain.append(timed(make(None, k)))
            recorded.append(timed(make(work / f"{kind}.rrd", k)))
        for name, times in (("without", plain), ("with", recorded)):
            result[kind][f"wall_s_{name}"] = statistics.median(t[0] for t in times)
            result[kind][f"cpu_s_{name}"] = statistics.median(t[1] for t in times)
        r = result[kind]
        r["wall_overhead"] = r["wall_s_with"] / r["wall_s_without"] - 1.0
        r["cpu_overhead"] = r["cpu_s_with"] / r["cpu_s_without"] - 1.0
        r["recording_MB"] = (work / f"{kind}.rrd").stat().st_size / 1e6
        print(kind, {k: round(v, 3) if isinstance(v, float) else v for k, v in r.items()})
    print(f"wrote {write_result('recording', result)}")


if __name__ == "__main__":
    main()
