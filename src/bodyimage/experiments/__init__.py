"""Experiments: Table I, learning, steering, reaching, the demo and sweeps; each returns its
metrics."""

from typing import TYPE_CHECKING

from bodyimage.lazy import lazy_names

if TYPE_CHECKING:  # what static tools (type checkers, the API reference) read
    from bodyimage.experiments.demo import demo_configs, run_demo, steer_and_record
    from bodyimage.experiments.learning import (
        LearningConfig,
        LearningObserver,
        LearningRun,
        ScreenEvent,
        task_targets,
    )
    from bodyimage.experiments.reaching import ReachingConfig, run_reaching
    from bodyimage.experiments.rerun_recording import RerunRecorder
    from bodyimage.experiments.results import (
        DemoResult,
        Evaluation,
        GripLoss,
        LearningResult,
        ReachingResult,
        SteeringResult,
    )
    from bodyimage.experiments.statistics import (
        bootstrap_median_interval,
        paired_difference,
        wilson_interval,
    )
    from bodyimage.experiments.steering import (
        SteeringConfig,
        SteeringObserver,
        SteeringTick,
        run_steering,
    )
    from bodyimage.experiments.sweep import (
        CONDITIONS,
        Condition,
        SweepSettings,
        parse_seeds,
        run_sweep,
    )

__all__ = [
    "CONDITIONS",
    "Condition",
    "DemoResult",
    "Evaluation",
    "GripLoss",
    "LearningConfig",
    "LearningObserver",
    "LearningResult",
    "LearningRun",
    "ReachingConfig",
    "ReachingResult",
    "RerunRecorder",
    "ScreenEvent",
    "SteeringConfig",
    "SteeringObserver",
    "SteeringResult",
    "SteeringTick",
    "SweepSettings",
    "bootstrap_median_interval",
    "demo_configs",
    "paired_difference",
    "parse_seeds",
    "run_demo",
    "run_reaching",
    "run_steering",
    "run_sweep",
    "steer_and_record",
    "task_targets",
    "wilson_interval",
]
#: Where each name lives. They load on first use, so that ``bodyimage.experiments.statistics``
#: can be read without importing MuJoCo and PyTorch.
_HOME = {
    "demo_configs": "bodyimage.experiments.demo",
    "run_demo": "bodyimage.experiments.demo",
    "steer_and_record": "bodyimage.experiments.demo",
    "LearningConfig": "bodyimage.experiments.learning",
    "LearningRun": "bodyimage.experiments.learning",
    "LearningObserver": "bodyimage.experiments.learning",
    "ScreenEvent": "bodyimage.experiments.learning",
    "RerunRecorder": "bodyimage.experiments.rerun_recording",
    "task_targets": "bodyimage.experiments.learning",
    "DemoResult": "bodyimage.experiments.results",
    "Evaluation": "bodyimage.experiments.results",
    "GripLoss": "bodyimage.experiments.results",
    "LearningResult": "bodyimage.experiments.results",
    "ReachingResult": "bodyimage.experiments.results",
    "SteeringResult": "bodyimage.experiments.results",
    "ReachingConfig": "bodyimage.experiments.reaching",
    "run_reaching": "bodyimage.experiments.reaching",
    "bootstrap_median_interval": "bodyimage.experiments.statistics",
    "paired_difference": "bodyimage.experiments.statistics",
    "wilson_interval": "bodyimage.experiments.statistics",
    "SteeringConfig": "bodyimage.experiments.steering",
    "run_steering": "bodyimage.experiments.steering",
    "SteeringObserver": "bodyimage.experiments.steering",
    "SteeringTick": "bodyimage.experiments.steering",
    "CONDITIONS": "bodyimage.experiments.sweep",
    "Condition": "bodyimage.experiments.sweep",
    "SweepSettings": "bodyimage.experiments.sweep",
    "parse_seeds": "bodyimage.experiments.sweep",
    "run_sweep": "bodyimage.experiments.sweep",
}


__getattr__ = lazy_names(__name__, _HOME)
