"""Joint-angle estimation from the head camera (paper §IV-A).

image → marker poses in the camera frame → hand pose *relative to the object*
(T_obj←hand = T_cam←obj⁻¹ · T_cam←hand) → hand pose in the body frame with the object's known
pose (T_body←hand = T_body←obj · T_obj←hand) → the same rhythm IK as posture generation →
estimated joint angles. The camera's own pose never enters, so neck and spine compliance and the
camera's mounting error do not bias the estimate. The camera-relative estimate
(T_body←cam,nominal · T_cam←hand) is computed beside it as the ablation the paper argues against.

Every pose here is a 4×4 homogeneous transform; frames: body = ``torso``, camera = OpenCV's
(x right, y down, z forward), marker frames as in :mod:`bodyimage.vision.detection`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np

from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.posture.ik import HandIK
from bodyimage.posture.rhythm import RhythmIK
from bodyimage.posture.target import HandTarget
from bodyimage.robot.model import RobotModel
from bodyimage.transforms import intrinsics_from_fovy, invert, transform
from bodyimage.vision.detection import Detections, MarkerDetector

# MuJoCo cameras look along −z with y up; OpenCV's along +z with y down.
MUJOCO_TO_OPENCV_CAMERA = np.diag([1.0, -1.0, -1.0])


def nominal_camera_in_body(robot: RobotModel) -> np.ndarray:
    """T_body←camera (OpenCV camera frame) of the nominal model's head camera."""
    cam = mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_CAMERA, robot.head_camera)
    data = mujoco.MjData(robot.model)
    data.qpos[:] = robot.keyframe("initial")
    mujoco.mj_fwdPosition(robot.model, data)  # camera poses come from mj_camlight
    pos, rot = robot.in_body_frame(
        data, data.cam_xpos[cam], data.cam_xmat[cam].reshape(3, 3) @ MUJOCO_TO_OPENCV_CAMERA
    )
    return transform(rot, pos)


@dataclass(frozen=True)
class MarkerLayout:
    """Where the markers are, as the robot's software knows it (nominal geometry).

    Attributes:
        hand_marker_id: ArUco id of the marker on the back of each hand.
        object_marker_id: ArUco id of the object marker (wheel hub or its stand).
        sizes: printed side length (m) per marker id.
        grip_from_hand_marker: T_marker←grip per side: the grip site in the hand marker's frame.
        object_in_body: T_body←obj: the object marker's known pose in the body frame.
    """

    hand_marker_id: Mapping[str, int]
    object_marker_id: int
    sizes: Mapping[int, float]
    grip_from_hand_marker: Mapping[str, np.ndarray]
    object_in_body: np.ndarray

    @classmethod
    def nominal(cls, robot: RobotModel, task: str = "wheel") -> MarkerLayout:
        """The markers of ``task`` (``robot.reach.TASKS``) on the nominal robot.

        ``wheel``: Kengoro's markers (on its hands, the wheel's hub; Kengoro only, docs/robot.md,
        "What needs Kengoro"); the object marker is the hub marker at wheel angle 0, which is
        also where the stand puts it when the wheel is removed. ``reach``: any robot's hand
        markers and the marker board of :mod:`bodyimage.robot.reach`.
        """
        from bodyimage.robot import markers, reach

        if reach.check_task(task) == "reach":
            ids = {s: reach.hand_marker_id(robot, s) for s in robot.arms}
            grips = {s: reach.grip_in_task_hand_marker(robot, s) for s in robot.arms}
            obj, obj_size = reach.board_in_body(robot), reach.board_marker().size
        else:
            robot.require_kengoro("The wheel task's marker layout")
            ids = dict(markers.HAND_MARKER_IDS)
            grips = {s: markers.grip_in_hand_marker(robot.model, s) for s in robot.arms}
            obj, obj_size = markers.object_marker_in_body(0.0), markers.HUB_MARKER_SIZE
        sizes = {markers.OBJECT_MARKER_ID: obj_size}
        sizes.update({i: markers.HAND_MARKER_SIZE for i in ids.values()})
        return cls(
            hand_marker_id=ids,
            object_marker_id=markers.OBJECT_MARKER_ID,
            sizes=sizes,
            grip_from_hand_marker=grips,
            object_in_body=obj,
        )


@dataclass(frozen=True)
class HandEstimate:
    """Estimate for one arm, or why there is none.

    Attributes:
        side: the arm.
        hand_in_body: T_body←grip from the object-relative path (None if markers missing).
        hand_in_body_camera_relative: T_body←grip from the nominal camera pose (ablation).
        joints: estimated {joint: rad} of the arm's 10 joints, None without an estimate.
        reason: why ``joints`` is None (None when there is an estimate).
        ik_position_error: residual of the rhythm IK (m).
    """

    side: str
    hand_in_body: np.ndarray | None
    hand_in_body_camera_relative: np.ndarray | None
    joints: dict[str, float] | None
    reason: str | None
    ik_position_error: float | None = None


@dataclass
class Estimate:
    """What one image (or a run of frames, ``vision.consensus``) gave for both arms.

    Attributes:
        hands: per side, the estimate or why there is none.
        detections: the (first) image's marker detections.
        frames: per side, the indices of the frames whose hand poses agreed: the first
            agreeing pair, whose first frame gives the estimate's pose, and every other frame
            taken that agrees with that pose (one taken for the other arm); an arm without
            agreeing frames is missing; empty for a single image.
        frames_taken: images looked at.
    """

    hands: dict[str, HandEstimate] = field(default_factory=dict)
    detections: Detections | None = None
    frames: dict[str, tuple[int, ...]] = field(default_factory=dict)
    frames_taken: int = 1


@dataclass(frozen=True)
class HandPose:
    """One hand's pose in the body frame as one image shows it (T_body←grip, 4×4).

    Attributes:
        side: the arm.
        pose: the pose the estimate uses (``object_relative`` or ``camera_relative``, as asked),
            None if the markers it needs were not seen.
        object_relative, camera_relative: the two paths' poses (None where markers are missing).
        reason: why ``pose`` is None.
    """

    side: str
    pose: np.ndarray | None
    object_relative: np.ndarray | None
    camera_relative: np.ndarray | None
    reason: str | None = None


@dataclass
class Observation:
    """The hand poses one image gives, before the IK."""

    hands: dict[str, HandPose] = field(default_factory=dict)
    detections: Detections | None = None


#: The IKs an estimator can use (see :class:`JointAngleEstimator`).
ESTIMATION_SOLVERS = (
    "rhythm", "coupled-rhythm", "scapula-fixed", "plain", "anchored", "anchored-arm"
)  # fmt: skip
#: The solvers that need an anchor posture.
ANCHORED_SOLVERS = ("anchored", "anchored-arm")


class JointAngleEstimator:
    """Object-relative hand pose and joint-angle estimation from head-camera images.

    Args:
        robot: the nominal robot model (its head camera gives the nominal camera pose and the
            field of view for the intrinsics).
        layout: marker ids, sizes and known poses.
        width: image width (px).
        height: image height (px).
        posture: the rhythm IK shared with posture generation (default: a new one on
            ``robot``).
        ik_tolerance: largest IK position residual accepted as an estimate (m).
        solver: which IK turns the hand pose into joint angles: ``rhythm`` (the paper: the same
            four-step rhythm IK as posture generation), ``coupled-rhythm`` (the coupled rhythm
            procedure, the rhythm held on the final posture: ``posture`` must be a
            ``RhythmIK(procedure="coupled")``, the one posture generation uses; default one on
            ``robot``), ``scapula-fixed`` (its steps 1-2 only:
            the scapula stays at the initial posture) or ``plain`` (one solve with the scapula
            free and no rhythm: the redundancy goes to the IK's posture term). The last two are
            ablations (docs/architecture.md, "Sweeps"). ``anchored``: one solve with the scapula
            free, started from and pulled toward an anchor posture the caller gives (the robot's
            belief, from its body image): of the postures that put the hand where vision sees
            it, the one nearest the anchor; ``anchored-arm``: the same with the servo joints
            (forearm, wrist) held at the anchor, whose encoders the robot trusts (both
            candidates that did not pay: docs/architecture.md, "Sweeps").
    """

    def __init__(
        self,
        robot: RobotModel,
        layout: MarkerLayout,
        width: int,
        height: int,
        posture: RhythmIK | None = None,
        ik_tolerance: float = 1e-4,
        solver: str = "rhythm",
    ):
        if solver not in ESTIMATION_SOLVERS:
            raise UnknownNameError("estimation IK", solver, ESTIMATION_SOLVERS)
        self.solver = solver

        self.robot = robot
        self.layout = layout
        cam = mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_CAMERA, robot.head_camera)
        self.intrinsics = intrinsics_from_fovy(np.radians(robot.model.cam_fovy[cam]), width, height)
        self.detector = MarkerDetector(self.intrinsics, layout.sizes)
        procedure = "coupled" if solver == "coupled-rhythm" else "paper"
        if posture is None:
            posture = RhythmIK(HandIK(robot), procedure=procedure)
        elif solver in ("rhythm", "coupled-rhythm") and posture.procedure != procedure:
            raise InvalidInputError(
                f"The {solver} estimation IK needs the {procedure} rhythm procedure; the posture "
                f"IK given runs the {posture.procedure} one."
            )
        self.posture = posture
        self.ik_tolerance = ik_tolerance
        self.camera_in_body_nominal = nominal_camera_in_body(robot)

    def estimate(
        self,
        image: np.ndarray,
        sides: tuple[str, ...] | None = None,
        relative_to: str = "object",
        anchor: np.ndarray | None = None,
    ) -> Estimate:
        """Estimate the joint angles of ``sides`` from one head-camera image.

        Args:
            image: RGB head-camera image.
            sides: arms to estimate (default: every arm of the robot).
            relative_to: ``"object"`` (the method) or ``"camera"`` (the ablation: the hand pose
                from the nominal camera pose goes to the IK instead).
            anchor: full qpos (rad) the ``anchored`` IK starts from and is pulled toward.
        """
        seen = self.observe(image, sides, relative_to)
        return Estimate(
            hands={side: self.solve(hand, anchor) for side, hand in seen.hands.items()},
            detections=seen.detections,
        )

    def observe(
        self, image: np.ndarray, sides: tuple[str, ...] | None = None, relative_to: str = "object"
    ) -> Observation:
        """The hand poses in the body frame that one image gives (no IK yet; ``sides``: default
        every arm of the robot)."""
        if relative_to not in ("object", "camera"):
            raise InvalidInputError(
                f"relative_to must be 'object' or 'camera'; got {relative_to!r}."
            )
        sides = self.robot.arms if sides is None else sides
        lay = self.layout
        cam_to_obj_nominal = invert(self.camera_in_body_nominal) @ lay.object_in_body
        det = self.detector.detect(image, priors={lay.object_marker_id: cam_to_obj_nominal[:3, :3]})
        out = Observation(detections=det)
        obj = det.observations.get(lay.object_marker_id)
        for side in sides:
            hand = det.observations.get(lay.hand_marker_id[side])
            rel = cam = None
            if hand is not None:
                marker_to_grip = lay.grip_from_hand_marker[side]
                cam = self.camera_in_body_nominal @ hand.transform() @ marker_to_grip
                if obj is not None:
                    obj_to_hand = invert(obj.transform()) @ hand.transform()
                    rel = lay.object_in_body @ obj_to_hand @ marker_to_grip
            pose = rel if relative_to == "object" else cam
            reason = None
            if pose is None:
                missing = lay.hand_marker_id[side] if hand is None else lay.object_marker_id
                reason = det.reason(missing)
            out.hands[side] = HandPose(side, pose, rel, cam, reason)
        return out

    def solve(self, seen: HandPose, anchor: np.ndarray | None = None) -> HandEstimate:
        """The joint angles of one seen hand pose, by the estimation IK (or why there are none).

        ``anchor``: the full qpos (rad) the ``anchored`` IK starts from and is pulled toward
        (required by it, ignored by the others).
        """
        side, rel, cam = seen.side, seen.object_relative, seen.camera_relative
        if self.solver in ANCHORED_SOLVERS and anchor is None:
            raise InvalidInputError(
                "The anchored estimation IK needs an anchor posture (the robot's belief from its "
                "body image); none was given."
            )
        if seen.pose is None:
            return HandEstimate(side, rel, cam, None, seen.reason)
        target = HandTarget.from_pose(side, seen.pose[:3, 3], seen.pose[:3, :3])
        qpos, converged, err = self._solve(target, anchor)
        if not converged or err > self.ik_tolerance:
            reason = (
                f"IK did not reach the {side} hand pose (residual {err * 1000:.2f} mm): "
                "outside the arm's reach or an inconsistent marker pose"
            )
            return HandEstimate(side, rel, cam, None, reason, err)
        joints = self.robot.as_dict(qpos, self.robot.arm_joints(side))
        return HandEstimate(side, rel, cam, joints, None, err)

    def _solve(
        self, target: HandTarget, anchor: np.ndarray | None
    ) -> tuple[np.ndarray, bool, float]:
        """(qpos, converged, position residual m) of the chosen estimation IK."""
        if self.solver == "plain":
            result = self.posture.ik.solve(target, self.posture.initial)
            return result.qpos, result.converged, result.position_error
        if self.solver in ANCHORED_SOLVERS:
            frozen = self.robot.servo_joints(target.side) if self.solver == "anchored-arm" else ()
            result = self.posture.ik.solve(target, anchor, reference=anchor, frozen=frozen)
            return result.qpos, result.converged, result.position_error
        rhythm = self.posture.solve(target, scapula=self.solver != "scapula-fixed")
        return rhythm.qpos, rhythm.converged, rhythm.final.position_error
