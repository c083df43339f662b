"""Hand-pose inverse kinematics for one arm on the nominal model's MuJoCo kinematics.

:class:`HandIK` is the front of the solver: it checks its inputs, turns body-frame targets into
the world frame and runs the attempt schedule (:mod:`bodyimage.posture.schedule`) of the
damped-least-squares iteration (:mod:`bodyimage.posture.dls`) on the arm's chain
(:mod:`bodyimage.posture.chain`), one target at a time or vectorised over many
(:mod:`bodyimage.posture.batch`). Its constants are an :class:`IKConfig`. Targets and results are
in the body frame (the robot description's ``body_frame``, Kengoro's ``torso``); angles in rad,
positions in m, quaternions ``[w, x, y, z]``.

An arm with joints coupled by the model's joint equalities (docs/robot.md, "Coupled joints")
is solved in reduced coordinates instead (:mod:`bodyimage.posture.reduced`): the independent
joints move, each coupled joint follows its partner exactly; a frozen coupled joint is held
where the start has it. Arms without couplings (Kengoro's) take the compiled path.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import replace

import mujoco
import numpy as np

from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.posture.batch import solve_group
from bodyimage.posture.chain import ArmChain
from bodyimage.posture.config import IKConfig
from bodyimage.posture.dls import Workspace
from bodyimage.posture.reduced import ReducedArm, ReducedSolver
from bodyimage.posture.schedule import AttemptSchedule, IKResult, out_of_reach, solve_one
from bodyimage.posture.target import HandTarget
from bodyimage.robot.model import RobotModel, robot_or_default

__all__ = ["HandIK", "IKConfig", "IKResult"]


class HandIK:
    """Damped least-squares hand-pose IK with joint limits, frozen joints and a posture term.

    The solver iterates on the robot's kinematic skeleton (:attr:`RobotModel.kinematic_skeleton`,
    the same kinematics without muscles and geoms) and owns one ``MjData`` of it that it reuses;
    an instance is not thread-safe.

    The keywords ``orientation_weight``, ``position_tolerance``, ``orientation_tolerance``,
    ``posture_tolerance``, ``posture_gain``, ``max_iterations``, ``max_step``, ``damping`` and
    ``min_damping`` are the same-named settings of :class:`IKConfig`, which override those of
    ``config``.

    Args:
        robot: the robot model (default: Kengoro, the packaged nominal model).
        reference: reference posture for the redundancy, a full qpos or a keyframe name
            (default keyframe ``initial``).
        config: the solver's constants (default :class:`IKConfig`'s).
    """

    def __init__(
        self,
        robot: RobotModel | None = None,
        *,
        reference: np.ndarray | str = "initial",
        config: IKConfig | None = None,
        orientation_weight: float | None = None,
        position_tolerance: float | None = None,
        orientation_tolerance: float | None = None,
        posture_tolerance: float | None = None,
        posture_gain: float | None = None,
        max_iterations: int | None = None,
        max_step: float | None = None,
        damping: float | None = None,
        min_damping: float | None = None,
    ):
        settings = {
            "orientation_weight": orientation_weight,
            "position_tolerance": position_tolerance,
            "orientation_tolerance": orientation_tolerance,
            "posture_tolerance": posture_tolerance,
            "posture_gain": posture_gain,
            "max_iterations": max_iterations,
            "max_step": max_step,
            "damping": damping,
            "min_damping": min_damping,
        }
        given = {k: v for k, v in settings.items() if v is not None}
        self.config = replace(config if config is not None else IKConfig(), **given)
        self.robot = robot_or_default(robot)
        self.model = self.robot.kinematic_skeleton
        self.data = mujoco.MjData(self.model)
        self._initial = self.robot.keyframe("initial")
        self.reference = self.as_qpos(reference, "reference")
        self._torso = self.robot.body_id(self.robot.body_frame)
        # With every joint in the arms (Kengoro's nominal model), the body frame never moves.
        arm_joints = {j for side in self.robot.arms for j in self.robot.arm_joints(side)}
        self._torso_fixed = arm_joints == set(self.robot.joint_names)
        self.data.qpos[:] = self.reference
        mujoco.mj_kinematics(self.model, self.data)
        self._torso_pose = tuple(
            a[self._torso].copy() for a in (self.data.xpos, self.data.xmat, self.data.xquat)
        )
        self._chains = {
            side: ArmChain(self.robot, side, self.reference) for side in self.robot.arms
        }
        weight = self.config.orientation_weight
        self._ws = {s: Workspace(c, self.data, weight) for s, c in self._chains.items()}
        self._schedules = {s: AttemptSchedule(c, self.config) for s, c in self._chains.items()}
        self._coupled = {s: self.robot.couplings(s) for s in self.robot.arms}
        self._coupled = {s: c for s, c in self._coupled.items() if c}
        self._reduced: dict[tuple[str, tuple[str, ...]], ReducedArm] = {}
        self._reduced_solver = ReducedSolver(self.model, self.data, self.config)

    # ------------------------------------------------------------------------ settings
    @property
    def orientation_weight(self) -> float:
        """Length (m) that one radian of orientation error counts as (see :class:`IKConfig`)."""
        return self.config.orientation_weight

    @property
    def position_tolerance(self) -> float:
        """Convergence threshold on the position error (m)."""
        return self.config.position_tolerance

    @property
    def orientation_tolerance(self) -> float:
        """Convergence threshold on the orientation error (rad)."""
        return self.config.orientation_tolerance

    @property
    def posture_tolerance(self) -> float:
        """Largest joint step (rad) at which the posture term counts as settled."""
        return self.config.posture_tolerance

    @property
    def posture_gain(self) -> float:
        """Gain of the posture term."""
        return self.config.posture_gain

    @property
    def max_iterations(self) -> int:
        """Iteration budget of one attempt."""
        return self.config.max_iterations

    # ------------------------------------------------------------------------ inputs
    def chain(self, side: str) -> ArmChain:
        """The arm chain of ``side`` (joints, limits, hand site, reach geometry)."""
        chain = self._chains.get(side)
        if chain is None:
            raise UnknownNameError("side", side, self._chains)
        return chain

    def as_qpos(self, q: np.ndarray | str | None, what: str = "q0") -> np.ndarray:
        """A full qpos (nq,) in rad from a qpos, a keyframe name or None (keyframe ``initial``).

        Raises:
            InvalidInputError: ``q`` is no finite vector of length nq (the message names
                ``what``).
        """
        if q is None:
            return self._initial
        if isinstance(q, str):
            return self.robot.keyframe(q)
        arr = np.asarray(q, dtype=float)
        if arr.shape != (self.model.nq,) or not np.all(np.isfinite(arr)):
            raise InvalidInputError(
                f"{what} must be a finite qpos of shape ({self.model.nq},); got shape {arr.shape}."
            )
        return arr.copy()

    def free_mask(self, side: str, frozen: Iterable[str] = ()) -> np.ndarray:
        """1.0 for each of ``side``'s arm joints that may move, 0.0 for frozen ones."""
        return self.chain(side).free_mask(frozen)

    def _starts(self, q0: np.ndarray | str | None, n: int) -> np.ndarray:
        if q0 is None or isinstance(q0, str):
            return np.tile(self.as_qpos(q0, "q0"), (n, 1))
        arr = np.asarray(q0, dtype=float)
        if arr.ndim == 1:
            return np.tile(self.as_qpos(arr, "q0"), (n, 1))
        if arr.shape != (n, self.model.nq) or not np.all(np.isfinite(arr)):
            raise InvalidInputError(
                f"q0 must be a qpos ({self.model.nq},) or ({n}, {self.model.nq}); got {arr.shape}."
            )
        return arr

    def _to_world(
        self, target: HandTarget, start: np.ndarray, pos: np.ndarray, quat: np.ndarray
    ) -> None:
        """Write ``target``'s world-frame pose into ``pos`` and ``quat`` (body pose at ``start``).

        ``quat`` is left alone for a position-only target.
        """
        if self._torso_fixed:
            xpos, xmat, xquat = self._torso_pose
        else:
            self.data.qpos[:] = start
            mujoco.mj_kinematics(self.model, self.data)
            torso = self._torso
            xpos, xmat, xquat = self.data.xpos[torso], self.data.xmat[torso], self.data.xquat[torso]
        if target.quaternion is not None:
            mujoco.mju_mulPose(pos, quat, xpos, xquat, target.position, target.quaternion)
        else:
            mujoco.mju_mulMatVec3(pos, xmat, target.position)
            mujoco.mju_addTo3(pos, xpos)

    def world_target(
        self, target: HandTarget, start: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """``target``'s pose in the world frame with the body frame where ``start`` (a full
        qpos, rad; not checked) puts it: position (3,) in m and quaternion ``[w, x, y, z]`` (4,),
        None for a position-only target."""
        pos, quat = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
        self._to_world(target, start, pos, quat)
        return pos, (quat if target.quaternion is not None else None)

    def _set_target(self, target: HandTarget, start: np.ndarray) -> Workspace:
        """The workspace of ``target``'s arm with the target set in the world frame."""
        ws = self._ws[target.side]
        self._to_world(target, start, *ws.target_buffers(target.quaternion is not None))
        return ws

    # ------------------------------------------------------------------------ solving
    def solve(
        self,
        target: HandTarget,
        q0: np.ndarray | str | None = None,
        *,
        frozen: Iterable[str] = (),
        reference: np.ndarray | str | None = None,
    ) -> IKResult:
        """Solve for ``target`` (body frame) starting from ``q0``.

        Args:
            target: hand target of one arm, body frame.
            q0: start posture, a full qpos (rad) or keyframe name; default keyframe ``initial``.
                Joints outside the target's arm and frozen joints keep their ``q0`` values.
            frozen: names of joints of the target's arm that must not move.
            reference: posture the redundancy is pulled toward (default: the solver's).

        Returns:
            The result; if no attempt converged, the attempt with the smallest error.
        """
        if not isinstance(target, HandTarget):
            raise InvalidInputError(f"target must be a HandTarget; got {type(target).__name__}.")
        start = self.as_qpos(q0, "q0")
        ref = self.reference if reference is None else self.as_qpos(reference, "reference")
        mask = self.chain(target.side).free_mask(frozen)
        if target.side in self._coupled:
            arm = self.reduced_arm(target.side, frozen)
            world = self.world_target(target, start)
            return self._reduced_solver.solve(arm, world, start, ref)
        ws = self._set_target(target, start)
        return solve_one(ws, self.config, self._schedules[target.side], start, ref, mask)

    def reduced_arm(self, side: str, frozen: Iterable[str] = ()) -> ReducedArm:
        """The reduced coordinates of ``side``'s arm with its model couplings and ``frozen``
        held (cached); for an arm the model couples (:attr:`coupled_sides`)."""
        key = (side, tuple(frozen))
        arm = self._reduced.get(key)
        if arm is None:
            self.chain(side).free_mask(key[1])  # checks the names
            arm = ReducedArm(self.chain(side), self._coupled.get(side, ()), key[1])
            self._reduced[key] = arm
        return arm

    @property
    def coupled_sides(self) -> tuple[str, ...]:
        """The arms with joints coupled by the model's joint equalities."""
        return tuple(self._coupled)

    def solve_many(
        self,
        targets: Sequence[HandTarget],
        q0: np.ndarray | str | None = None,
        *,
        frozen: Iterable[str] = (),
        reference: np.ndarray | str | None = None,
        vectorized: bool = True,
    ) -> list[IKResult]:
        """Solve a batch of targets (body frame), in order.

        Args:
            targets: hand targets, either arm.
            q0: one start for all (full qpos or keyframe name) or an (N, nq) array of starts.
            frozen: joints that must not move; each target uses the names of its own arm.
            reference: posture the redundancy is pulled toward (default: the solver's).
            vectorized: iterate all targets together (NumPy across the batch); targets that do
                not converge so are solved again one by one with the fallback starts. False
                solves every target with :meth:`solve`, whose compiled iteration is now the
                faster of the two (about 0.05 against 0.18 ms a target,
                ``benchmarks/bench_posture.py``); the results differ by rounding (the same
                target can stop one iteration apart).
        """
        frozen = tuple(frozen)
        for i, target in enumerate(targets):
            if not isinstance(target, HandTarget):
                raise InvalidInputError(f"target {i} is not a HandTarget.")
            if target.side not in self._chains:
                raise UnknownNameError("side", target.side, self._chains)
        starts = self._starts(q0, len(targets))
        ref = self.reference if reference is None else self.as_qpos(reference, "reference")
        unknown = [j for j in frozen if j not in self.robot.joint_names]
        if unknown:
            raise UnknownNameError("joint", unknown[0], self.robot.joint_names)
        masks = {}
        for side, chain in self._chains.items():
            masks[side] = chain.free_mask(tuple(j for j in frozen if j in chain.names))
        cfg = self.config
        if self._coupled:  # reduced coordinates: target by target
            own = {s: tuple(j for j in frozen if j in c.names) for s, c in self._chains.items()}
            pairs = zip(starts, targets, strict=True)
            return [self.solve(t, s, frozen=own[t.side], reference=ref) for s, t in pairs]
        if not vectorized:
            out = []
            for start, t in zip(starts, targets, strict=True):
                ws = self._set_target(t, start)
                out.append(solve_one(ws, cfg, self._schedules[t.side], start, ref, masks[t.side]))
            return out
        results: list[IKResult | None] = [None] * len(targets)
        for side in self._chains:
            for has_ori in (True, False):
                group = [
                    i
                    for i, t in enumerate(targets)
                    if t.side == side and (t.quaternion is not None) == has_ori
                ]
                if group:
                    done = self._solve_group(targets, group, starts[group], ref, masks[side])
                    for i, res in zip(group, done, strict=True):
                        results[i] = res
        return results  # type: ignore[return-value]

    def _solve_group(
        self,
        targets: Sequence[HandTarget],
        group: list[int],
        starts: np.ndarray,
        ref: np.ndarray,
        mask: np.ndarray,
    ) -> list[IKResult]:
        """Targets of one arm and one kind (with or without orientation), vectorised."""
        side = targets[group[0]].side
        pos_w = np.zeros((len(group), 3))
        quat_w = np.zeros((len(group), 4))
        for k, i in enumerate(group):
            self._to_world(targets[i], starts[k], pos_w[k], quat_w[k])
        has_ori = targets[group[0]].quaternion is not None
        world = (pos_w, quat_w if has_ori else None)
        ws, schedule = self._ws[side], self._schedules[side]
        return solve_group(ws, self.config, schedule, world, starts, ref, mask)

    def out_of_reach(
        self, target: HandTarget, q0: np.ndarray | str | None = None, *, frozen: Iterable[str] = ()
    ) -> bool:
        """Whether no posture that moves only the non-frozen joints from ``q0`` reaches
        ``target``, by the exact chain geometry (see :meth:`ArmChain.out_of_reach`); cheap (one
        kinematics pass). False means possibly reachable, not certainly."""
        return self.beyond_reach(
            target, self.as_qpos(q0, "q0"), self.free_mask(target.side, frozen)
        )

    def beyond_reach(self, target: HandTarget, qpos: np.ndarray, mask: np.ndarray) -> bool:
        """:meth:`out_of_reach` without the input checks, for a loop that tests many postures.

        Args:
            target: hand target, body frame.
            qpos: a finite full qpos (nq,) in rad (not checked).
            mask: the free-joint mask of ``target``'s arm, from :meth:`free_mask`.
        """
        ws = self._set_target(target, qpos)
        return out_of_reach(ws, self.config, qpos, mask)
