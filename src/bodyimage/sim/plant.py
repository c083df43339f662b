"""Plant: the actual robot as its software sees it — commands in, sensors out.

Commands: muscle lengths (length control) or tensions (tension control) for the 34 muscle
units, and angles for the 6 forearm and wrist servos. Sensors: measured muscle lengths (encoder),
tensions (load cells), saturation, and the head-camera image. Nothing else: the truth (joint
angles, hand poses, wheel angle, grip) is read only through :class:`bodyimage.sim.oracle.Oracle`.

The plant is built from any robot description (``sim/deform.py``): the generic deformations for
every robot, Kengoro's own for Kengoro. The task is Kengoro's wheel or, for any robot, the reach
task's marker board (``robot.reach``; docs/architecture.md, "Tasks").

Physics rate: each 2 ms step computes the wire tensions from MuJoCo's tendon path lengths and the
motors' states (``actuator.MuscleUnits``) between ``mj_step1`` and ``mj_step2``, so the tension
uses the positions of the same step, and applies them through the tendon motors' controls.
"""

from __future__ import annotations

import mujoco
import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.loop.interface import MuscleSensors
from bodyimage.robot.model import RobotModel, robot_or_default
from bodyimage.robot.muscles import GeometricMuscleModel
from bodyimage.sim.actuator import INITIAL_TENSION, MuscleUnits
from bodyimage.sim.deform import (
    DEFAULT_SEVERITY,
    DeformationReport,
    build_plant_spec,
    check_severity,
)
from bodyimage.sim.placement import placement_posture
from bodyimage.sim.routes import CompliantGuides
from bodyimage.sim.squeeze import FINGER_SQUEEZE, check_squeeze
from bodyimage.sim.wheel import Grips, remove_wheel
from bodyimage.transforms import intrinsics_from_fovy

#: Durations of the initial-posture procedure (s): with 39.2 N on every muscle the robot settles
#: against the person's hands (the slowest mode, the arm on its wires, decays within ~1 s); after
#: the calibration the person lets go and the robot settles freely in length control.
TENSION_SETTLE = 2.0
RELEASE_SETTLE = 2.0
#: The operator's software brings the tensions on in a ramp (1 s, in 25 steps of 40 ms) rather
#: than at once: a step of 39.2 N on all 34 muscles would jerk the arms in the person's hands.
TENSION_RAMP = 1.0
TENSION_RAMP_STEPS = 25
#: The person's hold while the tensions come on: a person steadying a robot arm with both hands
#: holds it like a spring, not a vice. Human arm end-point stiffness when holding a posture is
#: 300-1000 N/m (Mussa-Ivaldi, Hogan & Bizzi 1985, J. Neurosci. 5:2732); applied ~0.25 m from the
#: joint that is 20-60 N m/rad at the joint: 40 N m/rad per muscle-driven joint, with a damping
#: ratio of about 0.5 for the arm (2 N m s/rad). Equal 39.2 N tensions are not in balance at the
#: placed posture (their moment arms differ), so the robot leans into the person's hands by a few
#: degrees before the encoders are calibrated: part of the calibration error, from the physics.
#: The hold's compliance scales with the severity like every other compliance (severity 0, the
#: ideal set-up: a hold PERSON_STIFFNESS_MAX_SCALE times stiffer, the same damping ratio).
PERSON_STIFFNESS = 40.0  # N m/rad
PERSON_DAMPING = 2.0  # N m s/rad
PERSON_STIFFNESS_MAX_SCALE = 100.0
#: Physics steps between refreshes of the muscle units' targets and linearisation and between
#: grip checks: 8 ms (125 Hz); the motor loops themselves run continuously in MuJoCo. Against a
#: refresh at every step this moves the hands by <= 2.5 mm during fast moves, <= 0.3 mm at rest.
REFRESH_STEPS = 4
#: Forearm and wrist servos: the nominal position actuators (10 N m/rad) plus the integral action
#: of a Dynamixel-class servo's PID, which removes the steady sag under the hand's weight.
SERVO_INTEGRAL_TIME = 0.2  # s
SERVO_REFRESHES = 4  # the integral updates every 4th refresh (32 ms; it acts over 0.2 s)
SERVO_INTEGRAL_LIMIT = 0.05  # rad of target offset: at most 0.5 N m more (anti-windup)
#: Multisamples of the head camera's renderer (the model's ``offsamples`` is 4): none. A camera
#: integrates light over each pixel, which multisampling imitates, but the markers' corners are
#: found to a fraction of a pixel either way (docs/architecture.md, "Rendering the head camera"),
#: and a frame costs half as much.
SENSOR_OFFSAMPLES = 0


def _actuator_of_tendon(m: mujoco.MjModel, tendon: int) -> int:
    """The actuator that pulls tendon ``tendon`` (its transmission), -1 where none does."""
    for a in range(m.nu):
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_TENDON and m.actuator_trnid[a, 0] == tendon:
            return a
    return -1


class Plant:
    """The actual robot for one seed; what its software reads and commands is
    :class:`~bodyimage.loop.interface.RobotInterface`.

    Args:
        seed: which deformed robot (and which person placed it).
        severity: how wrong the robot is against its geometric model (``deform.DEFAULT_SEVERITY``
            is the default robot, 0 the ideal one).
        ideal: the same as ``severity=0``: every deformation off and nearly inextensible wires
            (control-chain checks).
        wheel: ``mounted`` (steering wheel, the hands hold it from the initial posture on),
            ``removed`` (the initial posture is taken on the wheel, which is then removed and the
            object marker put on a stand at its centre of rotation: paper §IV-B) or ``none``.
        robot: the nominal robot the software believes in (its names and its geometric model);
            default Kengoro.
        task: ``wheel`` (Kengoro only) or ``reach`` (any robot; ``wheel`` must be ``none``: the
            person holds the arms at the initial posture, the marker board is the object).
        grip_squeeze: the hands' squeeze, N at the finger pad: the finger motor's current limit,
            an operator's setting (``sim.squeeze.GRIP_SQUEEZE_RANGE``; default ``FINGER_SQUEEZE``).

    After construction the arms are at keyframe ``initial`` with taut, unloaded wires; call
    :meth:`initial_posture` to run the paper's procedure before anything else.
    """

    def __init__(
        self,
        seed: int = 0,
        *,
        severity: float = DEFAULT_SEVERITY,
        ideal: bool = False,
        wheel: str = "mounted",
        robot: RobotModel | None = None,
        grip_squeeze: float = FINGER_SQUEEZE,
        task: str = "wheel",
    ):
        check_squeeze(grip_squeeze)  # in the finger motor's range
        self.grip_squeeze = float(grip_squeeze)
        self.seed = int(seed)
        self.severity = 0.0 if ideal else check_severity(severity)
        self.ideal = self.severity == 0.0
        self.wheel = wheel
        self.task = task
        self.robot = robot_or_default(robot)
        self.muscle_names: tuple[str, ...] = self.robot.muscle_names
        spec, report = build_plant_spec(
            self.seed, self.ideal, wheel, self.severity, robot=self.robot, task=task
        )
        self._report: DeformationReport = report
        self._model = spec.compile()
        self._data = mujoco.MjData(self._model)
        m = self._model
        if tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TENDON, i) for i in range(m.ntendon)) != (
            self.muscle_names
        ):
            raise InvalidInputError("The plant's tendons are not the nominal muscles in order.")
        self._n = len(self.muscle_names)
        self._qadr = np.array(
            [
                m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
                for j in self.robot.joint_names
            ]
        )
        self._vadr = np.array(
            [
                m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
                for j in self.robot.joint_names
            ]
        )
        self._set_up_servos()
        self._muscle_act = np.array([_actuator_of_tendon(m, t) for t in range(self._n)])
        if not np.array_equal(self._muscle_act, np.arange(self._n)):
            raise InvalidInputError("The muscle actuators must come first, in muscle order.")
        self._calibration_truth: dict[str, np.ndarray | float] | None = None
        self._units = MuscleUnits(report.muscle_units, m, self._data, REFRESH_STEPS)
        self._guides = (
            None
            if report.guides is None
            else CompliantGuides(report.guides, m, self._data, self._n)
        )
        # Every wheel plant takes its initial posture on the wheel (docs/architecture.md,
        # "Initial posture"); ``_grips`` is None once the wheel is removed, and for reaching.
        self._grips: Grips | None = (
            Grips(m, check_steps=REFRESH_STEPS, squeeze=grip_squeeze) if task == "wheel" else None
        )
        self._procedure_done = False
        self._sensor_rng = np.random.default_rng([self.seed, 100])
        self._geometric = GeometricMuscleModel(self.robot)
        self._renderers: dict[tuple[int, int, int | None], mujoco.Renderer] = {}
        self._place(self.robot.keyframe("initial"))

    def _set_up_servos(self) -> None:
        """The forearm and wrist servos in the compiled model: their actuators (contiguous, in
        servo order), qpos addresses, targets and integral action (rad); and the muscle-driven
        arm joints, the ones the person holds (:meth:`_person_holds`)."""
        m = self._model
        servo_names = list(self.robot.servo_joint_names)
        held = [
            j for s in self.robot.arms for j in self.robot.arm_joints(s) if j not in servo_names
        ]
        self._held_j = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in held])
        self._servo_act = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, j) for j in servo_names], dtype=int
        )
        self._servo_nominal = self.robot.qpos_index(servo_names)
        self._servo_q = self._qadr[self._servo_nominal]
        self._servo_target = np.zeros(len(servo_names))
        self._servo_integral = np.zeros(len(servo_names))
        self._servo_gain = SERVO_REFRESHES * REFRESH_STEPS * m.opt.timestep / SERVO_INTEGRAL_TIME
        self._refreshes = 0
        self._servo_err = np.zeros(len(servo_names))
        self._servo_limit = np.full(len(servo_names), SERVO_INTEGRAL_LIMIT)
        first = int(self._servo_act[0]) if servo_names else 0
        if not np.array_equal(self._servo_act, np.arange(first, first + len(servo_names))):
            raise InvalidInputError("The servo actuators must be contiguous, in servo order.")
        self._servo_ctrl = self._data.ctrl[first : first + len(servo_names)]

    # ------------------------------------------------------------------ properties
    @property
    def time(self) -> float:
        """Simulation time, s."""
        return float(self._data.time)

    @property
    def timestep(self) -> float:
        """Physics step, s."""
        return float(self._model.opt.timestep)

    @property
    def deformation(self) -> DeformationReport:
        """What this robot's deformations are (for reports; not for control or learning)."""
        return self._report

    # ------------------------------------------------------------------ the simulator's side
    # The truth, for the simulator's own modules only (the oracle, snapshots, the viewer and the
    # test rigs): the robot's software reads the sensors (docs/architecture.md, "The truth
    # boundary").
    @property
    def physics(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The simulator's MuJoCo model and data (simulator side only)."""
        return self._model, self._data

    @property
    def guides(self) -> CompliantGuides | None:
        """The wire guides that give under load (None on a robot without them; simulator side
        only)."""
        return self._guides

    @property
    def nominal_addresses(self) -> tuple[np.ndarray, np.ndarray]:
        """(qpos, dof) addresses in :attr:`physics` of the nominal joints, in the nominal
        model's qpos order (simulator side only)."""
        return self._qadr, self._vadr

    @property
    def calibration_truth(self) -> dict[str, np.ndarray | float] | None:
        """The truth at the encoders' calibration, None before the initial-posture procedure
        (simulator side only; ``Oracle.calibration_state``)."""
        return self._calibration_truth

    @property
    def grips(self) -> Grips | None:
        """The contact grips' monitor, None once the wheel is removed (simulator side only)."""
        return self._grips

    @property
    def muscle_units(self) -> MuscleUnits:
        """The muscle units: motors, wires and their true tensions (simulator side only)."""
        return self._units

    # ------------------------------------------------------------------ procedure
    def _place(self, qpos_nominal: np.ndarray) -> None:
        m, d = self._model, self._data
        mujoco.mj_resetData(m, d)
        if self._guides is not None:
            self._guides.reset()
        d.qpos[self._qadr] = qpos_nominal
        self._servo_target[:] = qpos_nominal[self._servo_nominal]
        self._servo_integral[:] = 0.0
        self._refreshes = 0
        d.ctrl[self._servo_act] = self._servo_target
        mujoco.mj_forward(m, d)
        self._units.reset()
        mujoco.mj_forward(m, d)
        if self._grips is not None:
            self._grips.reset(d)

    def initial_posture(self, rng_placement: bool = True) -> None:
        """The initial-posture procedure of paper §IV-A, as the physics gives it.

        1. A person places the arms near keyframe ``initial`` (the task's average posture) with
           the hands on the rim, with a person's errors if ``rng_placement`` (seeded by the
           plant's seed, scaled by its severity), and holds them like a spring
           (:data:`PERSON_STIFFNESS`; no kinematic hold); the hands close on the rim. For the
           reach task there is no rim: the person places the arms by eye and holds them.
        2. Every muscle goes to 39.2 N (4 kgf) in tension control "to prevent the muscles from
           slackening" and the robot settles under gravity, the wires, friction, the compliant
           spine and neck and the person's hands, the hands on the rim. The stable state is the
           initial posture.
        3. The encoders are calibrated there, so that the measured lengths equal the geometric
           model's lengths at ``initial``, the posture the software assumes. The calibration
           error (where the robot is minus ``initial``; ``Oracle.calibration_error``) is what the
           placement and the settling produced: nothing else is drawn.
        4. Length control starts, holding the calibrated lengths ("to fix the posture"), the
           person lets go and the robot settles freely. With the wheel ``removed`` the hands then
           open and the wheel is taken away, its marker put on a stand at its centre of rotation
           (paper §IV-B).

        Args:
            rng_placement: whether the person's placement errors apply.
        """
        if self.task == "wheel" and self._grips is None:
            raise InvalidInputError(
                "The initial-posture procedure runs once per plant, on the wheel, and this "
                "plant's wheel has been removed: build a new Plant."
            )
        if self.task == "reach" and self._procedure_done:
            raise InvalidInputError(
                "The initial-posture procedure runs once per plant, and this plant's has run: "
                "build a new Plant."
            )
        self._procedure_done = True
        rng = np.random.default_rng([self.seed, 200]) if rng_placement else None
        q_place = placement_posture(
            self.robot, rng, severity=self.severity, on_wheel=self._grips is not None
        )
        self._place(q_place)
        for side in self.robot.arms if self._grips is not None else ():
            self._grips.take_hold(self._data, side)
        self._person_holds(True)
        for k in range(1, TENSION_RAMP_STEPS + 1):  # the operator's software ramps the tensions
            self._units.command_tensions(np.full(self._n, INITIAL_TENSION * k / TENSION_RAMP_STEPS))
            self.step(TENSION_RAMP / TENSION_RAMP_STEPS)
        self.step(TENSION_SETTLE)
        self._calibration_truth = {
            "qpos": self._data.qpos[self._qadr].copy(),
            "speed": float(np.abs(self._data.qvel[self._vadr]).max()),
            "tensions": self._units.tension.copy(),
        }
        self._units.calibrate(self._geometric.lengths(self.robot.keyframe("initial")))
        self._units.command_lengths(self._units.rest + self._units.offset)
        self._person_holds(False)
        if self.task == "wheel" and self.wheel != "mounted":
            self._remove_wheel()
        self.step(RELEASE_SETTLE)
        self._units.saturated_latch[:] = False

    def _person_holds(self, holding: bool) -> None:
        """The person's compliant hold of the muscle-driven arm joints where they are now (or,
        ``holding`` False, letting go): a spring-damper on each joint (PERSON_STIFFNESS), in the
        model's passive forces."""
        m, j = self._model, self._held_j
        dof, adr = m.jnt_dofadr[j], m.jnt_qposadr[j]
        if not holding:
            m.jnt_stiffness[j] = 0.0
            m.dof_damping[dof] = self._nominal_damping
            return
        self._nominal_damping = m.dof_damping[dof].copy()
        scale = min(1.0 / max(self.severity, 1e-9), PERSON_STIFFNESS_MAX_SCALE)
        m.jnt_stiffness[j] = PERSON_STIFFNESS * scale
        m.dof_damping[dof] = self._nominal_damping + PERSON_DAMPING * np.sqrt(scale)
        m.qpos_spring[adr] = self._data.qpos[adr]

    def _remove_wheel(self) -> None:
        """Take the wheel away after the initial posture (wheel ``removed`` or ``none``): the
        hands open, the wheel goes, the stand with the object marker (``removed``) goes up."""
        for side in self.robot.arms:
            self._grips.release(self._data, side)
        remove_wheel(self._model, self.wheel)
        self._grips = None
        mujoco.mj_forward(self._model, self._data)

    # ------------------------------------------------------------------ commands
    def command_lengths(self, lengths: np.ndarray) -> None:
        """Length control of every muscle toward ``lengths`` (m, measured-length coordinates)."""
        self._units.command_lengths(self._check(lengths, "muscle lengths", (self._n,)))

    def command_tensions(self, tensions: np.ndarray) -> None:
        """Tension control of every muscle toward sensed ``tensions`` (N, clipped to 0..300)."""
        self._units.command_tensions(self._check(tensions, "muscle tensions", (self._n,)))

    def command_servos(self, angles: np.ndarray) -> None:
        """Servo targets (rad), in ``robot.servo_joint_names`` order (Kengoro: left forearm_yaw,
        wrist_roll, wrist_pitch, then the right's)."""
        self._servo_target[:] = self._check(angles, "servo angles", self._servo_target.shape)

    @staticmethod
    def _check(value: np.ndarray, what: str, shape: tuple[int, ...]) -> np.ndarray:
        a = np.asarray(value, dtype=float)
        if a.shape != shape:
            raise InvalidInputError(f"The {what} must have shape {shape}; got {a.shape}.")
        if not np.all(np.isfinite(a)):
            raise InvalidInputError(f"The {what} contain NaN or infinite values.")
        return a

    # ------------------------------------------------------------------ stepping
    def step(self, duration: float) -> None:
        """Advance the simulation by ``duration`` seconds (rounded to whole 2 ms steps)."""
        if not np.isfinite(duration) or duration < 0:
            raise InvalidInputError(
                f"Step duration must be a non-negative time in s; got {duration}."
            )
        m, d = self._model, self._data
        grips = self._grips
        n = int(round(duration / m.opt.timestep))
        full, rest = divmod(n, REFRESH_STEPS)
        for _ in range(full):
            self._refresh()
            mujoco.mj_step(m, d, REFRESH_STEPS)
            if grips is not None:
                grips.check(d)
        if rest:
            self._refresh()
            mujoco.mj_step(m, d, rest)
            if grips is not None:
                grips.check(d)
        if not np.all(np.isfinite(d.qpos)):
            raise InvalidInputError(
                "The simulation diverged (NaN joint angles); commands were outside what the "
                "robot can follow."
            )

    def _refresh(self) -> None:
        """Muscle units every refresh; the servos' integral action every few."""
        self._units.update()
        if self._guides is not None:
            self._guides.update()
        self._refreshes += 1
        if self._refreshes >= SERVO_REFRESHES:
            self._refreshes = 0
            self._servo_update()

    def _servo_update(self) -> None:
        """Integral action of the servos: shift each position target by the integrated error."""
        integral, err = self._servo_integral, self._servo_err
        np.take(self._data.qpos, self._servo_q, out=err)
        np.subtract(self._servo_target, err, out=err)
        err *= self._servo_gain
        integral += err
        np.minimum(integral, self._servo_limit, out=integral)
        np.maximum(integral, -self._servo_limit, out=integral)
        np.add(self._servo_target, integral, out=self._servo_ctrl)

    # ------------------------------------------------------------------ sensors
    def sensors(self) -> MuscleSensors:
        """Measured muscle lengths and tensions now; saturation since the previous reading."""
        u = self._units
        sat = u.saturated_latch.copy()
        u.saturated_latch[:] = False
        return MuscleSensors(
            time=self.time,
            lengths=u.measured_lengths(),
            tensions=u.sensed_tensions(self._sensor_rng),
            saturated=sat,
        )

    def camera_image(self, width: int = 640, height: int = 480) -> np.ndarray:
        """RGB image (height, width, 3), uint8, from the head camera as it really is mounted.

        Rendered without multisample anti-aliasing (:data:`SENSOR_OFFSAMPLES`): it halves the
        cost of a frame and the hand poses measured from it are as accurate (docs/architecture.md,
        "Rendering the head camera")."""
        return self._render(self.robot.head_camera, width, height, SENSOR_OFFSAMPLES)

    def observer_image(self, width: int = 640, height: int = 480) -> np.ndarray:
        """RGB image from the scene's ``outside`` camera: an observer's view for videos and
        reports, not a sensor of the robot (the model's own anti-aliasing)."""
        return self._render("outside", width, height, None)

    def _render(self, camera: str, width: int, height: int, samples: int | None) -> np.ndarray:
        key = (int(width), int(height), samples)
        r = self._renderers.get(key)
        if r is None:
            quality = self._model.vis.quality
            kept = int(quality.offsamples)
            if samples is not None:  # the renderer's framebuffer is sized when it is made
                quality.offsamples = samples
            try:
                r = mujoco.Renderer(self._model, height=key[1], width=key[0])
            finally:
                quality.offsamples = kept
            self._renderers[key] = r
        r.update_scene(self._data, camera=camera)
        for flag in (
            mujoco.mjtRndFlag.mjRND_SHADOW,
            mujoco.mjtRndFlag.mjRND_REFLECTION,
            mujoco.mjtRndFlag.mjRND_SKYBOX,
        ):
            r.scene.flags[flag] = 0
        return r.render().copy()

    def camera_intrinsics(self, width: int = 640, height: int = 480) -> np.ndarray:
        """3×3 pinhole intrinsics (OpenCV convention, px) from the NOMINAL camera's fovy."""

        m = self.robot.model
        cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, self.robot.head_camera)
        return intrinsics_from_fovy(np.radians(m.cam_fovy[cam]), width, height)

    def snapshot(self) -> dict[str, np.ndarray]:
        """The complete physical and internal state, to checkpoint (``sim.snapshot``)."""
        from bodyimage.sim.snapshot import capture

        return capture(self)

    def restore(self, snapshot: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`snapshot` of a plant built the same way (seed, severity, wheel,
        initial posture taken): bit for bit as the captured plant continues."""
        from bodyimage.sim.snapshot import restore

        restore(self, snapshot)

    def close(self) -> None:
        """Free the renderers."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
