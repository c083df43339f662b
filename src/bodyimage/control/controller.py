"""BodyImageController: target joint angles θ* to muscle-length, tension and servo commands.

Per muscle group: holding tensions t* from the nominal model's gravity (and the expected hand
load) on the geometric moment arms (a QP, ``tensions.py``), then lengths l* from the body-image
inverse (``inverse.py``) starting at the geometric lengths l_geo(θ*). Forearm and wrist joints go
to their position servos directly. One MuJoCo pass at θ* gives l_geo, the moment arms and the
gravity torques; the networks are evaluated with NumPy from their weights.

On a model whose joint equalities couple arm joints (docs/robot.md, "Coupled joints") a group's
holding tensions balance the torques of its independent coordinates (its uncoupled joints and
its coupled joints' partners), its coupled joints' torques carried onto their partners by the
chain rule (τ_u = Eᵀ τ, R_u = R E, E = ∂q/∂u at θ*): the equality's constraint force, not the
muscles, holds a coupled joint to its partner. A partner in another group has that group
balance its own torque; this group carries only its coupled joints' share.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from bodyimage.control.inverse import inverse_lengths
from bodyimage.control.tensions import HoldingTorques, TensionLimits, solve_tensions
from bodyimage.exceptions import InvalidInputError
from bodyimage.robot.model import RobotModel
from bodyimage.robot.muscles import tendon_jacobian_scatter
from bodyimage.selfimage.body_image import BodyImage


@dataclass(frozen=True)
class MuscleCommand:
    """Commands for one control step.

    Attributes:
        lengths: muscle-length targets l*, (n_muscles,) m, tendon order.
        tensions: holding tensions t*, (n_muscles,) N, tendon order.
        servo_angles: servo targets (Kengoro: forearm and wrist, (6,)) in rad, in
            ``servo_joints`` order: θ* plus the body image's servo offsets, within the joint
            ranges.
        servo_joints: names of the servo joints, arm after arm.
        feasible: every group's tensions hold the posture within the limits.
        torque_residual: ``{group: Rᵀ t* − τ}`` in N m (zero when feasible).
        angle_error: ``{group: θ* − f(l*, t*)}`` in rad.
    """

    lengths: np.ndarray
    tensions: np.ndarray
    servo_angles: np.ndarray
    servo_joints: tuple[str, ...]
    feasible: bool
    torque_residual: dict[str, np.ndarray]
    angle_error: dict[str, np.ndarray]


class BodyImageController:
    """Turns target joint angles into muscle commands through the body image.

    Args:
        body_image: the self-body image (its robot is the nominal model used for gravity and
            the geometric prior).
        robot: the nominal robot; defaults to ``body_image.robot``.
        limits: tension limits for the QP, N (default: the robot description's,
            :meth:`TensionLimits.for_robot`).
        reference: tension the QP stays closest to (scalar or (n_muscles,) N); the minimum
            tension if None.
        iterations: maximum Gauss–Newton iterations of the inverse.
    """

    def __init__(
        self,
        body_image: BodyImage,
        robot: RobotModel | None = None,
        limits: TensionLimits | None = None,
        reference: float | np.ndarray | None = None,
        iterations: int = 20,
    ):
        self.body_image = body_image
        self.robot = robot or body_image.robot
        self.limits = limits = limits or TensionLimits.for_robot(self.robot)
        self.iterations = iterations
        m = self.robot.model
        self.model, self.data = m, mujoco.MjData(m)
        self.holding = HoldingTorques(self.robot)
        ref = limits.minimum if reference is None else reference
        self.reference = np.broadcast_to(np.asarray(ref, dtype=float), (m.ntendon,)).copy()
        self.servo_joints = body_image.servo_joints  # the order of its servo offsets
        self._servo_idx = self.robot.qpos_index(self.servo_joints)
        self._limits = self.robot.joint_limits()
        self._groups = {}
        for name, g in self.robot.groups.items():
            mi, ji = self.robot.muscle_index(g.muscles), self.robot.qpos_index(g.joints)
            self._groups[name] = (mi, ji, np.ix_(mi, ji))
        self._jac_flat, self._jac_src = tendon_jacobian_scatter(m)
        self._coupled = self._coupled_groups() if self.robot.has_couplings else {}

    def _coupled_groups(self) -> dict[str, tuple[np.ndarray, tuple]]:
        """Per group with coupled joints: the qpos indices of its independent coordinates (its
        uncoupled joints and its coupled joints' partners, as the description's spanning check
        has them) and its couplings, ``(coupling, joint index, partner index, column)``."""
        robot = self.robot
        coupled = {c.joint: c for side in robot.arms for c in robot.couplings(side)}
        out = {}
        for name, g in robot.groups.items():
            mine = [coupled[j] for j in g.joints if j in coupled and coupled[j].partner]
            if not mine:
                continue
            own = [j for j in g.joints if j not in coupled]
            own += [c.partner for c in mine if c.partner not in own]
            links = tuple(
                (c, robot.qpos_index(c.joint)[0], robot.qpos_index(c.partner)[0],
                 own.index(c.partner))
                for c in mine
            )  # fmt: skip
            out[name] = (robot.qpos_index(own), links)
        return out

    def _reduced(self, name: str, q: np.ndarray, arms: np.ndarray, tau: np.ndarray):
        """A coupled group's (R_u (muscles, k) m, τ_u (k,) N m) on its independent coordinates
        at ``q`` (rad), from the full moment arms (muscles, nv) and torques (nv,); a partner of
        another group counts only its coupled joints' torques here."""
        own, links = self._coupled[name]
        mine = set(self.robot.qpos_index(self.robot.group(name).joints).tolist())
        emap = np.zeros((self.model.nv, own.size))
        for col, k in enumerate(own.tolist()):
            emap[k, col] = 1.0 if k in mine else 0.0
        for c, k, p, col in links:
            emap[k, col] = c.slope(q[p])
        return arms @ emap, emap.T @ tau

    def _qpos(self, theta_star: np.ndarray | dict[str, float]) -> np.ndarray:
        if isinstance(theta_star, dict):
            q = self.robot.as_qpos(theta_star)
        else:
            q = np.asarray(theta_star, dtype=float)
            if q.shape != (self.model.nq,):
                raise InvalidInputError(
                    f"θ* must be a full qpos of shape ({self.model.nq},) or a {{joint: rad}} dict; "
                    f"got shape {q.shape}."
                )
        if not np.all(np.isfinite(q)):
            raise InvalidInputError("θ* contains NaN or infinite values.")
        lo, hi = self._limits[:, 0], self._limits[:, 1]
        bad = np.flatnonzero((q < lo - 1e-6) | (q > hi + 1e-6))
        if len(bad):
            names = [self.robot.joint_names[i] for i in bad]
            raise InvalidInputError(f"θ* is outside the joint ranges of {names}; clip it first.")
        return q

    def geometry(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Geometric lengths (n_muscles,) m and moment arms (n_muscles, nv) m at ``qpos``."""
        m, d = self.model, self.data
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_tendon(m, d)
        jac = np.zeros(m.ntendon * m.nv)
        jac[self._jac_flat] = d.ten_J[self._jac_src]
        return d.ten_length.copy(), -jac.reshape(m.ntendon, m.nv)

    def own_residual(
        self, theta_star: np.ndarray, lengths: np.ndarray, tensions: np.ndarray
    ) -> np.ndarray:
        """θ* − θ̂ on the learned joints (0 elsewhere), full qpos shape, rad: how far the body
        image, read at the measured lengths (m) and tensions (N), says the robot still is from
        θ*. Sensors and the image only; no truth involved."""
        theta_star = np.asarray(theta_star, dtype=float)
        residual = np.zeros_like(theta_star)
        nets = self.body_image.numpy_networks()
        for name, (mi, ji, _) in self._groups.items():
            residual[ji] = theta_star[ji] - nets[name].angles(lengths[mi], tensions[mi])
        return residual

    def closed_loop_aim(
        self, aim: np.ndarray, residual: np.ndarray, gain: float = 1.0
    ) -> np.ndarray:
        """The next posture to command so that the body image's own estimate reaches θ*:
        ``aim + gain × residual`` (:meth:`own_residual`), clipped to the joint ranges.

        Under length control the robot does not end where the inverse planned: after each
        re-command the tensions move again, and the image's answer moves with them (a learned
        image depends on the tensions: the wires stretch). Moving the aim by what the image
        says is left is an integral action on the image's own estimate. Servo joints keep the
        aim's values (their residual is 0). ``aim`` and ``residual`` are full qpos, rad.
        """
        lim = self._limits
        return np.clip(np.asarray(aim, dtype=float) + gain * residual, lim[:, 0], lim[:, 1])

    def command(
        self,
        theta_star: np.ndarray | dict[str, float],
        load: dict[str, np.ndarray] | None = None,
        measured_tensions: np.ndarray | None = None,
    ) -> MuscleCommand:
        """Commands that hold and reach θ*.

        Args:
            theta_star: target posture: full qpos (nq,) in rad, or ``{joint: rad}`` on top of
                keyframe ``initial``.
            load: expected external wrench on the hands, ``{side: (3,) or (6,)}`` in the body
                frame (see :class:`HoldingTorques`).
            measured_tensions: if given, (n_muscles,) N, the network is inverted at the tensions
                the muscles actually carry instead of t* (a refinement once the robot moves).
        """
        q = self._qpos(theta_star)
        l_geo, arms = self.geometry(q)
        tau = self.holding.compute(q, load)
        nets = self.body_image.numpy_networks()
        lengths = l_geo.copy()
        tensions = np.empty(self.model.ntendon)
        residual, error = {}, {}
        feasible = True
        if measured_tensions is not None:
            measured_tensions = np.asarray(measured_tensions, dtype=float)
            if measured_tensions.shape != (self.model.ntendon,):
                raise InvalidInputError(
                    f"Measured tensions must have shape ({self.model.ntendon},); got "
                    f"{measured_tensions.shape}."
                )
        for name, (mi, ji, mesh) in self._groups.items():
            if name in self._coupled:
                r_u, tau_u = self._reduced(name, q, arms[mi], tau)
                sol = solve_tensions(r_u, tau_u, self.limits, self.reference[mi])
            else:
                sol = solve_tensions(arms[mesh], tau[ji], self.limits, self.reference[mi])
            tensions[mi] = sol.tensions
            residual[name] = sol.residual
            feasible &= sol.feasible
            t_in = sol.tensions if measured_tensions is None else measured_tensions[mi]
            inv = inverse_lengths(nets[name], q[ji], t_in, l_geo[mi], self.iterations)
            lengths[mi] = inv.lengths
            error[name] = inv.error
        servo_lim = self._limits[self._servo_idx]
        servo = np.clip(
            q[self._servo_idx] + self.body_image.servo_offsets, servo_lim[:, 0], servo_lim[:, 1]
        )
        return MuscleCommand(
            lengths,
            tensions,
            servo,
            self.servo_joints,
            bool(feasible),
            residual,
            error,
        )
