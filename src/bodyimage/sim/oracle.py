"""Ground truth of a plant, for tests and experiment metrics only.

Nothing in posture, vision, control or learning may import this module (a test reads every
import in the package to make sure). Poses are in the body frame (the true ``torso``) unless
said otherwise; rotations are matrices (frame ← object).
"""

from __future__ import annotations

import mujoco
import numpy as np

from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.markers import MarkerSpec, object_marker
from bodyimage.robot.reach import board_marker
from bodyimage.sim.deform import mounted_hand_marker
from bodyimage.sim.plant import Plant
from bodyimage.sim.wheel import WHEEL_BODY, WHEEL_JOINT


class Oracle:
    """Read-only truth of ``plant``'s current state.

    Args:
        plant: the plant to observe.
    """

    def __init__(self, plant: Plant):
        self.plant = plant
        self.robot = robot = plant.robot
        m, self._data = plant.physics
        self._m = m
        self._qadr, self._vadr = plant.nominal_addresses
        self._torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, robot.body_frame)
        self._cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, robot.head_camera)
        self._wheel_jnt = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, WHEEL_JOINT)
        self._wheel_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, WHEEL_BODY)

    @property
    def _d(self) -> mujoco.MjData:
        return self._data

    # ------------------------------------------------------------------ joints
    def joint_angles(self) -> dict[str, float]:
        """Every joint of the plant (nominal joints, spine, neck, steering), rad."""
        m, d = self._m, self._d
        return {
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j): float(d.qpos[m.jnt_qposadr[j]])
            for j in range(m.njnt)
        }

    def qpos_nominal_order(self) -> np.ndarray:
        """The 20 nominal joints' true angles in the nominal model's qpos order, rad."""
        return self._d.qpos[self._qadr].copy()

    def calibration_state(self) -> dict[str, np.ndarray | float]:
        """The truth at the encoders' calibration: ``qpos`` (nominal joints, rad), ``speed``
        (fastest nominal joint, rad/s) and ``tensions`` (true, N)."""
        truth = self.plant.calibration_truth
        if truth is None:
            raise InvalidInputError("The initial-posture procedure has not run on this plant.")
        return dict(truth)

    def calibration_error(self) -> dict[str, float]:
        """Where the robot settled in the initial-posture procedure minus the posture the software
        assumes there (keyframe ``initial``), per nominal joint, rad."""
        q = self.calibration_state()["qpos"]
        robot = self.plant.robot
        return dict(zip(robot.joint_names, (q - robot.keyframe("initial")).tolist(), strict=True))

    def joint_velocities_nominal_order(self) -> np.ndarray:
        """The 20 nominal joints' true velocities, rad/s."""
        return self._d.qvel[self._vadr].copy()

    # ------------------------------------------------------------------ frames
    def _in_torso(self, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = self._d
        r_wb = d.xmat[self._torso].reshape(3, 3)
        return r_wb.T @ (pos - d.xpos[self._torso]), r_wb.T @ rot

    def hand_pose(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """Pose of ``side``'s hand site in the body frame: (position m, rotation torso ← hand)."""
        site = self.robot.hand_site(side)
        d = self._d
        sid = mujoco.mj_name2id(self._m, mujoco.mjtObj.mjOBJ_SITE, site)
        return self._in_torso(d.site_xpos[sid].copy(), d.site_xmat[sid].reshape(3, 3).copy())

    def camera_pose(self, frame: str = "torso") -> tuple[np.ndarray, np.ndarray]:
        """True head-camera pose (MuJoCo camera frame: x right, y up, looking along −z).

        Args:
            frame: ``torso`` (body frame) or ``world``.
        """
        d = self._d
        pos, rot = d.cam_xpos[self._cam].copy(), d.cam_xmat[self._cam].reshape(3, 3).copy()
        if frame == "world":
            return pos, rot
        if frame != "torso":
            raise InvalidInputError(f"Camera pose frame must be 'torso' or 'world'; got {frame!r}.")
        return self._in_torso(pos, rot)

    def marker_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """True marker-frame pose, body frame (``object``, or ``{side}_hand`` for an arm)."""
        marker = self._marker(name)
        d = self._d
        b = mujoco.mj_name2id(self._m, mujoco.mjtObj.mjOBJ_BODY, marker.body)
        r = d.xmat[b].reshape(3, 3)
        return self._in_torso(d.xpos[b] + r @ marker.pos, r @ marker.rotation)

    def _marker(self, name: str) -> MarkerSpec:
        """Marker ``name`` as this plant carries it (a hand's with its mounting error)."""
        hands = [f"{side}_hand" for side in self.plant.robot.arms]
        if name == "object":
            if self.plant.task == "reach":
                return board_marker()
            if self.plant.wheel == "none":
                raise InvalidInputError("This plant has no object marker (wheel='none').")
            return object_marker(self.plant.wheel)
        if name in hands:
            side = name.removesuffix("_hand")
            return mounted_hand_marker(self.plant.deformation, side, self.plant.robot)
        known = ", ".join(repr(n) for n in ["object", *hands])
        raise InvalidInputError(f"Unknown marker {name!r}; known: {known}.")

    # ------------------------------------------------------------------ wheel and grip
    def wheel_angle(self) -> float:
        """Steering angle, rad (+ = counterclockwise as the driver sees it); 0 without a wheel."""
        if self._wheel_jnt < 0:
            return 0.0
        return float(self._d.qpos[self._m.jnt_qposadr[self._wheel_jnt]])

    def grip_state(self) -> dict[str, dict[str, float | bool | None]]:
        """{side: {"gripping", "lost_at_s", "force_N", "torque_Nm", "peak_force_N", ...}}: the
        fields of :class:`bodyimage.sim.wheel.GripState`, in SI units (``slip_m``: along the rim
        from where the hand took hold; ``rim_distance_m``: grip site to the rim's centre circle;
        ``contacts``: hand–rim contacts)."""
        grips = self.plant.grips
        out: dict[str, dict[str, float | bool | None]] = {}
        for side in self.robot.arms:
            if grips is None:
                out[side] = {
                    "gripping": False,
                    "lost_at_s": None,
                    "force_N": 0.0,
                    "torque_Nm": 0.0,
                    "peak_force_N": 0.0,
                    "peak_torque_Nm": 0.0,
                    "opening_pull_N": 0.0,
                    "peak_opening_pull_N": 0.0,
                    "slip_m": 0.0,
                    "rim_distance_m": 0.0,
                    "contacts": 0,
                }
                continue
            st = grips.state[side]
            out[side] = {
                "gripping": st.gripping,
                "lost_at_s": st.lost_at_s,
                "force_N": st.force,
                "torque_Nm": st.torque,
                "peak_force_N": st.peak_force,
                "peak_torque_Nm": st.peak_torque,
                "opening_pull_N": st.opening_pull,
                "peak_opening_pull_N": st.peak_opening_pull,
                "slip_m": st.slip,
                "rim_distance_m": st.distance,
                "contacts": st.contacts,
            }
        return out

    def hand_rim_distance(self, side: str) -> float:
        """Distance (m) from ``{side}_hand_grip`` to the rim's centre circle: ~0 for a hand
        seated on the rim (the rim's centre line runs through the grip site), growing as the
        hand comes off. A slide along the rim does not change it (``GripState.slip`` has that)."""
        from bodyimage.sim.wheel import rim_distance

        site = self.robot.hand_site(side)
        if self._wheel_body < 0:
            raise InvalidInputError("This plant has no steering wheel mounted.")
        m, d = self._m, self._d
        hs = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
        return rim_distance(m, d, d.site_xpos[hs])

    # ------------------------------------------------------------------ muscles
    def true_tensions(self) -> np.ndarray:
        """Wire tensions without sensor bias or noise, N, muscle order."""
        return self.plant.muscle_units.tension.copy()

    def path_lengths(self) -> np.ndarray:
        """MuJoCo path lengths of the muscles, m."""
        return self._d.ten_length.copy()

    # ------------------------------------------------------------------ the scene, drawn
    def bones(self) -> np.ndarray:
        """The skeleton as drawn: a segment (2, 3) from each body's parent origin to the body's
        origin, body frame, m; shape (n, 2, 3). Bodies whose parent is the world (the pelvis,
        the wheel) start no segment."""
        m, d = self._m, self._d
        r_wb, p_wb = d.xmat[self._torso].reshape(3, 3), d.xpos[self._torso]
        bodies = [b for b in range(1, m.nbody) if m.body_parentid[b] > 0]
        ends = np.stack([d.xpos[m.body_parentid[bodies]], d.xpos[bodies]], axis=1)
        return (ends - p_wb) @ r_wb

    def muscle_paths(self) -> list[np.ndarray]:
        """Each muscle's path as MuJoCo computed it at the last step (its via points, and the
        tangent points where it wraps), body frame, m; one (k, 3) array per muscle, muscle
        order."""
        m, d = self._m, self._d
        r_wb, p_wb = d.xmat[self._torso].reshape(3, 3), d.xpos[self._torso]
        points, objects = d.wrap_xpos.reshape(-1, 3), d.wrap_obj.reshape(-1)
        paths = []
        for i in range(m.ntendon):
            span = slice(d.ten_wrapadr[i], d.ten_wrapadr[i] + d.ten_wrapnum[i])
            path = points[span][objects[span] != -2]  # -2: a pulley's break, not a point
            paths.append((path - p_wb) @ r_wb)
        return paths

    def rim(self, points: int = 64) -> np.ndarray | None:
        """The wheel's rim (its tube's centre circle) as a closed line of ``points`` + 1 points,
        body frame, m, at the wheel's true angle; None where the wheel is not mounted."""
        from bodyimage.sim.wheel import rim_radius

        if self.plant.wheel != "mounted" or self._wheel_body < 0:
            return None
        d = self._d
        phi = np.linspace(0.0, 2.0 * np.pi, points + 1)
        local = rim_radius(self._m) * np.stack([np.cos(phi), np.sin(phi), 0.0 * phi], axis=1)
        r, p = d.xmat[self._wheel_body].reshape(3, 3), d.xpos[self._wheel_body]
        world = local @ r.T + p
        r_wb, p_wb = d.xmat[self._torso].reshape(3, 3), d.xpos[self._torso]
        return (world - p_wb) @ r_wb

    def marker_names(self) -> tuple[str, ...]:
        """The markers this plant carries (``marker_pose``'s names)."""
        hands = tuple(f"{side}_hand" for side in self.robot.arms)
        no_object = self.plant.task == "wheel" and self.plant.wheel == "none"
        return hands if no_object else ("object", *hands)

    def marker_corners(self, name: str) -> np.ndarray:
        """The true corners (4, 3) of marker ``name``'s black square, body frame, m, in OpenCV's
        order (top-left, top-right, bottom-right, bottom-left, seen from the front)."""
        pos, rot = self.marker_pose(name)
        return self._marker(name).corners() @ rot.T + pos
