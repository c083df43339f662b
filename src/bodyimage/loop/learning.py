"""Learning the body image online, as the robot's own software does it (paper §IV-B): keep each
arm's estimate as teacher data once it passes the screening, and update the networks with it.

With :func:`~bodyimage.loop.motion.move_to` and :func:`~bodyimage.loop.looking.look` this is the
whole cycle of a robot learning its body: move to θ*, look, :class:`TeacherCollector` screens and
keeps, :class:`OnlineUpdater` trains. All of it runs against what a robot senses; the experiments
wrap it with the truth's metrics, checkpoints and traces (``experiments/learning.py``;
docs/architecture.md, "The robot's software and its interface").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from bodyimage.loop.interface import MuscleSensors
from bodyimage.robot.model import RobotModel
from bodyimage.selfimage.averaging import average_into, averaging_weight
from bodyimage.selfimage.body_image import BodyImage
from bodyimage.selfimage.learning import Replay, TeacherData, UpdateConfig, UpdateReport, update
from bodyimage.selfimage.screening import TeacherScreen
from bodyimage.selfimage.servo import ServoCalibration
from bodyimage.vision.estimator import Estimate

#: Called once per arm after its screening: (side, whether vision gave joint angles, whether the
#: sample is used, the estimated qpos, θ*, the sensors, each check's threshold before it (rad;
#: empty unless asked for)).
ScreenedHook = Callable[
    [str, bool, bool, np.ndarray, np.ndarray, MuscleSensors, dict[str, float]], None
]


@dataclass
class TeacherCollector:
    """One posture's estimate → each arm screened → teacher data (and the servo offsets' data).

    Attributes:
        robot: the nominal robot.
        teacher: the teacher data it appends to.
        screen: the screening of each estimate against the body image and θ*.
        servo: the servo calibration, which learns from the samples used.
        screening: screen the estimates (False: the ablation, every estimate is used).
        servo_calibration: let the servo calibration learn.
    """

    robot: RobotModel
    teacher: TeacherData
    screen: TeacherScreen
    servo: ServoCalibration
    screening: bool = True
    servo_calibration: bool = True

    def keep(
        self,
        estimate: Estimate,
        theta: np.ndarray,
        sensors: MuscleSensors,
        round_index: int,
        on_screened: ScreenedHook | None = None,
    ) -> tuple[np.ndarray, dict[str, bool]]:
        """Screen each arm of ``estimate`` at θ* and the sensors, append the posture's sample;
        returns (the estimated qpos, keyframe ``initial`` where an arm has none; per arm whether
        its estimate is used)."""
        q_est = self.robot.keyframe("initial")
        valid, usable = {}, {}
        for side in self.robot.arms:
            hand = estimate.hands[side]
            if hand.joints is not None:
                q_est = self.robot.as_qpos(hand.joints, q_est)
            before = self.limits() if on_screened is not None else {}
            usable[side] = self._screen(side, hand.joints is not None, q_est, theta, sensors)
            if on_screened is not None:
                on_screened(
                    side, hand.joints is not None, usable[side], q_est, theta, sensors, before
                )
            for group in self.robot.groups.values():
                if group.side == side:
                    valid[group.name] = usable[side]
        self.teacher.append(sensors.lengths, sensors.tensions, q_est, valid, round_index)
        return q_est, usable

    def limits(self) -> dict[str, float]:
        """Each screening check's threshold now, rad."""
        return {check: t.limit() for check, t in self.screen.thresholds.items()}

    def _screen(self, side: str, estimated: bool, q_est, theta, sensors: MuscleSensors) -> bool:
        """Whether one arm's estimate is used (screened when there is one; the servo offsets
        learn from the ones that are)."""
        ok = estimated
        if ok and self.screening:
            ok = self.screen.check(side, q_est, theta, sensors.lengths, sensors.tensions) is None
        elif not ok:
            self.screen.check(side, None, theta, sensors.lengths, sensors.tensions)
        if ok and self.servo_calibration:
            self.servo.observe(side, q_est, theta)
        return ok


@dataclass
class OnlineUpdater:
    """The online updates of a body image: Adam on the new teacher samples and the replay, a
    decaying learning rate, optionally the robot using the trained weights' running average.

    Attributes:
        image: the body image the robot uses.
        replay: the replay of the pretraining samples.
        config: each update's settings; its ``lr`` decays as lr / (1 + updates / ``lr_decay``).
        lr_decay: updates over which the learning rate halves.
        adam: Adam's state per group, carried from update to update.
        updates: the updates so far that trained something.
        fast: the trained weights when the robot uses their average (``image``), else None.
        average_window: about how many updates the average spans (0: no average).
    """

    image: BodyImage
    replay: Replay
    config: UpdateConfig
    lr_decay: float
    adam: dict = field(default_factory=dict)
    updates: int = 0
    fast: BodyImage | None = None
    average_window: int = 0

    def update(self, teacher: TeacherData, new: np.ndarray) -> UpdateReport:
        """One update on the teacher samples ``new`` (a mask over ``teacher``)."""
        lr = self.config.lr / (1.0 + self.updates / self.lr_decay)
        trained = self.image if self.fast is None else self.fast
        report = update(
            trained,
            teacher,
            self.replay,
            replace(self.config, lr=lr),
            new=new,
            optimizer_state=self.adam,
        )
        if report.new_samples:  # the schedule advances only when something trained
            self.updates += 1
            if self.fast is not None:
                average_into(
                    self.image, self.fast, averaging_weight(self.updates, self.average_window)
                )
        return report
