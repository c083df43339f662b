"""Runs you can look at in 3-D: a learning or steering run logged into a Rerun recording.

:class:`RerunRecorder` is a :class:`~bodyimage.experiments.learning.LearningObserver` and a
:class:`~bodyimage.experiments.steering.SteeringObserver`: it logs, on the simulator's clock
(timeline ``sim_time``, s), the robot's bones and muscles (line strips coloured by tension), the
wheel and the markers, the head camera's frames with the detected marker corners, the
commanded, believed and true hand poses, time series (wheel angle, tensions, hand error, grip
pulls) and the learning's events (estimates accepted or rejected, updates). What comes from the
simulator's truth is logged under ``truth/`` only (docs/architecture.md, "The truth boundary";
the entity paths: docs/formats.md, "Recordings"). All 3-D data are in the body frame (the
chest: x forward, y left, z up; m): the software's in the nominal model's, the truth's in the
true torso's.

It reads nothing the run would not read otherwise and draws no random numbers, so a recorded
run ends bit for bit like one without a recording. Rerun is imported only when a recorder is
made (``bodyimage.report.rerun``).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from bodyimage.experiments.learning import LearningObserver, ScreenEvent
from bodyimage.experiments.steering import SteeringObserver, SteeringTick
from bodyimage.report.rerun import TIMELINE, RecordingFile, rerun_module
from bodyimage.robot.model import RobotModel
from bodyimage.selfimage.body_image import BodyImage
from bodyimage.selfimage.learning import UpdateReport
from bodyimage.sim.oracle import Oracle
from bodyimage.sim.plant import Plant
from bodyimage.vision.estimator import Estimate

#: Tensions (N) mapped to the ends of the muscles' colour scale (blue: slack, red: taut; above
#: the range, red): from the lowest tension kept in normal use (docs/architecture.md, "The
#: robot") to where few muscles of a steering run go (most stay below 100 N).
TENSION_COLOUR_RANGE_N = (10.0, 200.0)
#: Colours of the hand poses' kinds (RGB).
HAND_COLOURS = {
    "commanded": (80, 160, 255),
    "believed": (255, 170, 40),
    "seen": (180, 80, 255),
    "true": (60, 200, 90),
}
#: Length of a hand pose's drawn axes, m.
AXIS_LENGTH = 0.05
#: JPEG quality of the logged head-camera frames (a 960×720 frame: about 60 kB).
JPEG_QUALITY = 80
#: Where the 3-D view looks from at first (body frame, m): in front of the robot, to its
#: left and above, at the arms and the wheel.
EYE = {"position": (0.65, 0.4, 0.12), "look_target": (0.2, 0.0, -0.1), "eye_up": (0.0, 0.0, 1.0)}
#: Samples of a time series kept before they are sent as columns.
SERIES_BATCH = 50

#: The entities of a learning run's recording (under its prefix): docs/formats.md, "Recordings".
LEARNING_ENTITIES = (
    "truth/robot/bones",
    "truth/robot/muscles",
    "truth/markers",
    "truth/hands/{side}",
    "truth/hand_error_mm/{side}",
    "robot/hands/{side}/commanded",
    "robot/hands/{side}/believed",
    "robot/hands/{side}/seen",
    "robot/camera/image",
    "robot/camera/image/markers",
    "robot/camera/image/corners",
    "robot/tension_N",
    "robot/learning/accepted/{side}",
    "robot/learning/training_rms_deg/{group}",
    "events",
)
#: The entities of a steering run's recording (``truth/events`` only once a hand came off).
STEERING_ENTITIES = (
    "truth/robot/bones",
    "truth/robot/muscles",
    "truth/wheel",
    "truth/markers",
    "truth/hands/{side}",
    "truth/hand_error_mm/{side}",
    "truth/wheel_angle_deg",
    "truth/grip_opening_pull_N/{side}",
    "robot/hands/{side}/commanded",
    "robot/hands/{side}/believed",
    "robot/camera/image",
    "robot/camera/image/markers",
    "robot/camera/image/corners",
    "robot/tension_N",
    "robot/wheel_angle_deg/target",
    "robot/wheel_angle_deg/measured",
)


def entity_paths(kind: str, robot: RobotModel, prefix: str = "") -> set[str]:
    """The entity paths (``/``-rooted) a ``learning`` or ``steering`` run's recording holds
    under ``prefix``, for ``robot``'s arms and muscle groups."""
    names = LEARNING_ENTITIES if kind == "learning" else STEERING_ENTITIES
    out = set()
    for name in names:
        for side in robot.arms if "{side}" in name else ("",):
            groups = robot.groups if "{group}" in name else ("",)
            out.update("/" + prefix + name.format(side=side, group=g) for g in groups)
    return out


def tension_colours(tensions: np.ndarray) -> np.ndarray:
    """RGB colours (n, 3) of muscles pulling ``tensions`` (N): blue at the low end of
    :data:`TENSION_COLOUR_RANGE_N`, red at the high end."""
    lo, hi = TENSION_COLOUR_RANGE_N
    x = np.clip((np.asarray(tensions, float) - lo) / (hi - lo), 0.0, 1.0)[:, None]
    low, high = np.array([40.0, 90.0, 255.0]), np.array([255.0, 40.0, 40.0])
    return np.round(low + x * (high - low)).astype(np.uint8)


class RerunRecorder(LearningObserver, SteeringObserver):
    """Logs a learning run (as its observer) or a steering run (as its observer) into
    ``recording``.

    A learning run is logged once a posture is held; a steering run's time series at every
    control tick (50 Hz) and its scene, hand poses and camera frame at every camera tick
    (10 Hz, as the video has them). Time series are kept and sent in columns (Rerun's
    ``send_columns``), every :data:`SERIES_BATCH` samples (a second of steering: a viewer that
    reads the file as it goes has them with the scene) and when the recording closes.

    Args:
        recording: an open :class:`~bodyimage.report.rerun.RecordingFile`.
        robot: the nominal robot (names, the nominal model's forward kinematics).
        prefix: entity path prefix of this run (``""``: the run is the recording; the demo
            records its three runs under ``steering_geometric/``, ``learning/`` and
            ``steering_learned/``).
    """

    def __init__(self, recording: RecordingFile, robot: RobotModel, prefix: str = ""):
        self.rr = rerun_module()
        self.recording = recording
        self.stream = recording.stream
        self.robot = robot
        self.prefix = prefix
        self._data = mujoco.MjData(robot.model)  # the nominal model's kinematics, scratch
        self._oracles: dict[int, Oracle] = {}
        self._framed: int | None = None  # the posture whose first frame was logged
        self._time = 0.0
        self._gripping: dict[str, bool] = {}
        self._series: dict[str, tuple[list[float], list]] = {}
        recording.on_close.append(self.flush)
        self._log_static()

    # ------------------------------------------------------------------ helpers
    def path(self, *parts: str) -> str:
        """The entity path of ``parts`` under this run's prefix."""
        return self.prefix + "/".join(parts)

    def _at(self, seconds: float) -> None:
        self._time = float(seconds)
        self.recording.set_time(self._time)

    def _log(self, parts: str, *archetypes, static: bool = False) -> None:
        self.stream.log(self.path(parts), *archetypes, static=static)

    def _log_static(self) -> None:
        """The series' names, and the body frame's axes (static): x forward, y left, z up."""
        rr = self.rr
        for space in ("truth", "robot/hands"):  # not the root: the camera's images are 2-D
            self._log(space, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        names = list(self.robot.muscle_names)
        self._log("robot/tension_N", rr.SeriesLines(names=names), static=True)
        self._log("truth/wheel_angle_deg", rr.SeriesLines(names=["true"]), static=True)

    def scalar(self, parts: str, value) -> None:
        """A sample (a number, or one a series: a muscle's tension) of the time series
        ``parts`` at the current time, kept until :meth:`flush`."""
        times, values = self._series.setdefault(parts, ([], []))
        times.append(self._time)
        values.append(np.asarray(value, float))
        if len(times) >= SERIES_BATCH:
            self._send(parts)

    def _send(self, parts: str) -> None:
        rr = self.rr
        times, values = self._series.pop(parts)
        self.stream.send_columns(
            self.path(parts),
            indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(times))],
            columns=rr.Scalars.columns(scalars=np.stack(values)),
        )

    def flush(self) -> None:
        """Send the time series kept so far."""
        for parts in list(self._series):
            self._send(parts)

    def hand_poses(self, qpos: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Each hand site's pose at ``qpos`` (full nominal qpos, rad) on the nominal model:
        (position m, rotation body ← hand), body frame."""
        robot, data = self.robot, self._data
        data.qpos[:] = qpos
        mujoco.mj_kinematics(robot.model, data)
        out = {}
        for side in robot.arms:
            site = robot.site_id(robot.hand_site(side))
            out[side] = robot.in_body_frame(
                data, data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()
            )
        return out

    def _log_hand(self, where: str, kind: str, pose: tuple[np.ndarray, np.ndarray]) -> None:
        """A hand pose as a frame with axes and a dot coloured by its kind, at the frame."""
        rr = self.rr
        pos, rot = pose
        self._log(
            where,
            rr.Transform3D(translation=pos, mat3x3=rot),
            rr.TransformAxes3D(AXIS_LENGTH),
            rr.Points3D([[0.0, 0.0, 0.0]], colors=[HAND_COLOURS[kind]], radii=0.008),
        )

    def _oracle(self, plant: Plant) -> Oracle:
        oracle = self._oracles.get(id(plant))
        if oracle is None or oracle.plant is not plant:
            oracle = self._oracles[id(plant)] = Oracle(plant)
        return oracle

    # ------------------------------------------------------------------ what is logged
    def log_scene(self, oracle: Oracle) -> None:
        """The simulator's scene (truth): bones, muscles coloured by their true tension, the
        rim, the markers and the true hand poses."""
        rr = self.rr
        bones = rr.LineStrips3D(oracle.bones(), radii=0.005, colors=[(190, 190, 190)])
        self._log("truth/robot/bones", bones)
        colours = tension_colours(oracle.true_tensions())
        muscles = rr.LineStrips3D(oracle.muscle_paths(), radii=0.002, colors=colours)
        self._log("truth/robot/muscles", muscles)
        rim = oracle.rim()
        if rim is not None:
            self._log("truth/wheel", rr.LineStrips3D([rim], radii=0.015, colors=[(90, 90, 90)]))
        names = oracle.marker_names()
        squares = [np.vstack([c, c[:1]]) for c in map(oracle.marker_corners, names)]
        outlines = rr.LineStrips3D(squares, radii=0.002, labels=list(names), colors=[(0, 0, 0)])
        self._log("truth/markers", outlines)
        for side in self.robot.arms:
            self._log_hand(f"truth/hands/{side}", "true", oracle.hand_pose(side))

    def log_camera(self, image: np.ndarray, detections) -> None:
        """A head-camera frame (RGB) as JPEG, with its detected markers' corners (px)."""
        frame = self.rr.Image(image).compress(jpeg_quality=JPEG_QUALITY)
        self._log("robot/camera/image", frame)
        self.log_detections(detections)

    def log_detections(self, detections) -> None:
        """The markers' corners (px) of a frame's detections, as outlines and points."""
        rr = self.rr
        seen = [] if detections is None else list(detections.observations.values())
        corners = [np.asarray(o.corners, float) for o in seen]
        labels = [f"marker {o.marker_id}" for o in seen]
        squares = [np.vstack([c, c[:1]]) for c in corners]
        outlines = rr.LineStrips2D(squares, labels=labels, colors=[(255, 230, 0)])
        self._log("robot/camera/image/markers", outlines)
        points = np.concatenate(corners) if corners else np.zeros((0, 2))
        dots = rr.Points2D(points, radii=2.0, colors=[(255, 0, 0)])
        self._log("robot/camera/image/corners", dots)

    def hand_errors(self, commanded: dict, oracle: Oracle) -> None:
        """Each hand's true distance from its commanded pose (mm, truth), a sample each."""
        for side, (pos, _) in commanded.items():
            error = 1000.0 * float(np.linalg.norm(oracle.hand_pose(side)[0] - pos))
            self.scalar(f"truth/hand_error_mm/{side}", error)

    def log_hand_poses(self, commanded: dict, believed: np.ndarray) -> None:
        """The commanded hand poses (of θ*) and the believed ones (of the body image's joint
        angles from the sensors, full qpos, rad), on the nominal model."""
        for side, pose in commanded.items():
            self._log_hand(f"robot/hands/{side}/commanded", "commanded", pose)
        for side, pose in self.hand_poses(believed).items():
            self._log_hand(f"robot/hands/{side}/believed", "believed", pose)

    def log_event(self, text: str, level: str = "INFO") -> None:
        """A line of the run's event log."""
        self._log("events", self.rr.TextLog(text, level=level))

    # ------------------------------------------------------------------ learning's hooks
    def before_look(self, plant: Plant, posture: int) -> None:
        """The scene at the posture the robot holds."""
        self._at(plant.time)
        self.log_scene(self._oracle(plant))

    def frame_seen(self, image: np.ndarray, posture: int) -> None:
        """The first frame of each posture."""
        if self._framed != posture:
            self._framed = posture
            frame = self.rr.Image(image).compress(jpeg_quality=JPEG_QUALITY)
            self._log("robot/camera/image", frame)

    def after_look(self, estimate: Estimate, posture: int) -> Estimate:
        """The first frame's detections and the hand poses vision saw."""
        self.log_detections(estimate.detections)
        for side, hand in estimate.hands.items():
            if hand.hand_in_body is not None:
                pose = (hand.hand_in_body[:3, 3], hand.hand_in_body[:3, :3])
                self._log_hand(f"robot/hands/{side}/seen", "seen", pose)
            else:
                self._log(f"robot/hands/{side}/seen", self.rr.Clear(recursive=False))
        return estimate

    def screened(self, event: ScreenEvent) -> None:
        """The arm's estimate accepted or rejected; with the posture's first arm, the hands'
        poses, their errors and the tensions."""
        if event.side == self.robot.arms[0]:
            sensors = event.sensors
            image = event.screen.body_image
            believed = image.joint_angles_qpos(sensors.lengths, sensors.tensions, base=event.theta)
            commanded = self.hand_poses(event.theta)
            self.log_hand_poses(commanded, believed)
            self.hand_errors(commanded, event.oracle)
            self.scalar("robot/tension_N", sensors.tensions)
        if event.accepted:
            text, level = "accepted", "INFO"
        else:
            text = "rejected by the screening" if event.estimated else "rejected: no estimate"
            level = "WARN"
        self.log_event(f"posture {event.posture}, {event.side} arm: estimate {text}", level)
        self.scalar(f"robot/learning/accepted/{event.side}", float(event.accepted))

    def after_update(self, image: BodyImage, report: UpdateReport) -> None:
        """An update: its training error per group (RMS, deg) and a line of the log."""
        if not report.new_samples:
            return
        for group, rms in report.rms_after_deg.items():
            self.scalar(f"robot/learning/training_rms_deg/{group}", float(rms))
        groups = ", ".join(
            f"{g} {report.rms_before_deg[g]:.2f} -> {report.rms_after_deg[g]:.2f} deg"
            for g in report.rms_after_deg
        )
        self.log_event(f"update on {sum(report.new_samples.values())} new samples: {groups}")

    # ------------------------------------------------------------------ steering's hook
    def tick(self, event: SteeringTick) -> None:
        """One control tick: the wheel angles, tensions, hand errors and grip pulls; at a
        camera tick also the scene, the hand poses and the frame."""
        self._at(event.time_s)
        oracle = event.oracle
        commanded = self.hand_poses(event.theta)
        self.hand_errors(commanded, oracle)
        self.scalar("robot/tension_N", event.sensors.tensions)
        self.scalar("robot/wheel_angle_deg/target", np.degrees(event.target_angle))
        if event.measured_angle is not None:
            self.scalar("robot/wheel_angle_deg/measured", np.degrees(event.measured_angle))
        self.scalar("truth/wheel_angle_deg", np.degrees(oracle.wheel_angle()))
        for side, grip in oracle.grip_state().items():
            self.scalar(f"truth/grip_opening_pull_N/{side}", grip["opening_pull_N"])
            if self._gripping.get(side, False) and not grip["gripping"]:
                text = self.rr.TextLog(f"the {side} hand came off", level="WARN")
                self._log("truth/events", text)
            self._gripping[side] = bool(grip["gripping"])
        if event.image is not None:
            sensors = event.sensors
            believed = event.body_image.joint_angles_qpos(
                sensors.lengths, sensors.tensions, base=event.theta
            )
            self.log_scene(oracle)
            self.log_hand_poses(commanded, believed)
            self.log_camera(event.image, event.detections)


def layout(parts: Sequence[tuple[str, str, str]]):
    """The recording's default layout in Rerun's viewer (a blueprint), one tab a run: its 3-D
    scene (the truth's and the software's poses together, body frame), the head camera, the
    time series and the event log.

    Args:
        parts: per run, (its entity path prefix, ``learning`` or ``steering``, its title).
    """
    import rerun.blueprint as rrb

    tabs = []
    for prefix, kind, title in parts:
        root = "/" + prefix
        series = rrb.TimeSeriesView
        views = [
            series(name="muscle tensions, N", origin=f"{root}robot/tension_N"),
            series(name="hand error, mm (truth)", origin=f"{root}truth/hand_error_mm"),
        ]
        if kind == "steering":
            angles = [f"+ {root}robot/wheel_angle_deg/**", f"+ {root}truth/wheel_angle_deg"]
            views.insert(0, series(name="wheel angle, deg", contents=angles))
            pulls = f"{root}truth/grip_opening_pull_N"
            views.append(series(name="grip opening pull, N (truth)", origin=pulls))
        else:
            views.append(series(name="learning", origin=f"{root}robot/learning"))
        events = [f"+ {root}events", f"+ {root}truth/events"]
        views.append(rrb.TextLogView(name="events", contents=events))
        scene = rrb.Spatial3DView(
            name="robot, body frame (truth: bones, muscles, wheel, markers)",
            origin=root,
            contents=["+ $origin/truth/**", "+ $origin/robot/hands/**"],
            eye_controls=rrb.EyeControls3D(**EYE),
        )
        camera = rrb.Spatial2DView(name="head camera", origin=f"{root}robot/camera/image")
        left = rrb.Vertical(scene, camera, row_shares=[3, 2])
        tabs.append(rrb.Horizontal(left, rrb.Vertical(*views), column_shares=[3, 2], name=title))
    return rrb.Blueprint(rrb.Tabs(*tabs), collapse_panels=True)


def recorders(
    recording: RecordingFile, robot: RobotModel, parts: Sequence[tuple[str, str, str]]
) -> list[RerunRecorder]:
    """One recorder a run of ``parts`` (entity path prefix, ``learning`` or ``steering``,
    title) into ``recording``, whose default layout is sent first (:func:`layout`)."""
    recording.stream.send_blueprint(layout(parts))
    return [RerunRecorder(recording, robot, prefix) for prefix, _, _ in parts]
