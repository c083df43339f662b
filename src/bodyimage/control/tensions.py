"""Holding tensions: t* with Rᵀ t = τ within [t_min, t_max], by a small QP (DAQP).

For one muscle group at a posture, with moment arms R (n_muscles, n_joints) (τ = Rᵀ t, see
``bodyimage.robot.muscles``) and the joint torque τ the muscles must supply (gravity and the
expected external load, at zero velocity), solve

    minimise ½ Σ (tᵢ − t_refᵢ)²  subject to  Rᵀ t = τ,  t_min ≤ t ≤ t_max.

``t_ref`` defaults to ``t_min``: the least tension that holds the posture (a nominal
co-contraction level can be given instead). If no bounded solution holds the posture exactly,
the best bounded one is returned (least-squares torque residual, then closest to ``t_ref``) with
``feasible = False`` and the residual torque.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import daqp
import mujoco
import numpy as np

from bodyimage.exceptions import InfeasibleTensionsError, InvalidInputError
from bodyimage.robot.model import RobotModel

_EQ = 5  # DAQP sense: equality constraint


@dataclass(frozen=True)
class TensionLimits:
    """Tension bounds in N: no slack below ``minimum``; a margin under the 300 N motor limit.

    The defaults are Kengoro's; :meth:`for_robot` takes a robot description's
    (``tensions.holding_N``, docs/robot.md)."""

    minimum: float = 20.0
    maximum: float = 250.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.minimum < self.maximum:
            raise InvalidInputError(
                f"Tension limits need 0 <= minimum < maximum; got {self.minimum}, {self.maximum}."
            )

    @classmethod
    def for_robot(cls, robot: RobotModel) -> TensionLimits:
        """The holding-tension bounds of ``robot``'s description."""
        minimum, maximum = robot.holding_tensions
        return cls(minimum, maximum)


@dataclass(frozen=True)
class TensionSolution:
    """Tensions of one group.

    Attributes:
        tensions: (n_muscles,) N, within the limits.
        residual: Rᵀ t − τ, (n_joints,) N m (zero when feasible).
        feasible: whether the posture is held exactly within the limits.
    """

    tensions: np.ndarray
    residual: np.ndarray
    feasible: bool


def solve_tensions(
    moment_arms: np.ndarray,
    torque: np.ndarray,
    limits: TensionLimits = TensionLimits(),
    reference: np.ndarray | float | None = None,
    tol: float = 1e-6,
    strict: bool = False,
) -> TensionSolution:
    """Least tensions (closest to ``reference``) within limits with Rᵀ t = τ.

    Args:
        moment_arms: R, (n_muscles, n_joints), m.
        torque: τ the muscles must supply, (n_joints,), N m.
        limits: tension bounds, N.
        reference: t_ref, scalar or (n_muscles,), N; ``limits.minimum`` if None.
        tol: torque residual (N m) below which the solution counts as feasible.
        strict: raise :class:`InfeasibleTensionsError` instead of returning the best bounded one.
    """
    r = np.asarray(moment_arms, dtype=float)
    tau = np.asarray(torque, dtype=float)
    m, n = r.shape
    if tau.shape != (n,):
        raise InvalidInputError(f"Torque must have shape ({n},) for {n} joints; got {tau.shape}.")
    if reference is None:
        t_ref = np.full(m, limits.minimum)
    else:
        t_ref = np.broadcast_to(np.asarray(reference, dtype=float), (m,))
    eye, sense, upper, lower = _static(m, n, limits.minimum, limits.maximum)
    upper[m:] = tau
    lower[m:] = tau
    a = r.T.copy()
    x, _, flag, _ = daqp.solve(eye, -t_ref, a, upper, lower, sense)
    lo, hi = lower[:m], upper[:m]
    if flag >= 1:
        t = np.clip(x, lo, hi)
        res = a @ t - tau
        if np.abs(res).max() <= max(tol, 1e-9):
            return TensionSolution(t, res, True)
    # Best bounded solution: torque residual first (weight w), tension second.
    w = 1e6 / max(float(np.abs(a).max()) ** 2, 1e-12)
    h = w * a.T @ a + np.eye(m)
    f = -(w * a.T @ tau + t_ref)
    box = np.zeros(m, dtype=np.int32)
    x, _, flag, _ = daqp.solve(h, f, np.zeros((0, m)), hi.copy(), lo.copy(), box)
    t = np.clip(x if flag >= 1 else t_ref, lo, hi)
    res = a @ t - tau
    feasible = bool(np.abs(res).max() <= tol)
    if strict and not feasible:
        raise InfeasibleTensionsError(
            f"No tensions in [{limits.minimum}, {limits.maximum}] N hold the posture: best "
            f"torque residual {np.round(res, 4).tolist()} N m. Lower the load, move the posture "
            "away from the joint limits, or widen the tension limits."
        )
    return TensionSolution(t, res, feasible)


@lru_cache(maxsize=32)
def _static_cached(
    m: int, n: int, t_min: float, t_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    sense = np.concatenate([np.zeros(m), np.full(n, _EQ)]).astype(np.int32)
    upper = np.concatenate([np.full(m, t_max), np.zeros(n)])
    lower = np.concatenate([np.full(m, t_min), np.zeros(n)])
    return np.eye(m), sense, upper, lower


def _static(m: int, n: int, t_min: float, t_max: float) -> tuple[np.ndarray, ...]:
    """QP arrays that depend only on the sizes and limits (copies: DAQP may write into them)."""
    return tuple(a.copy() for a in _static_cached(m, n, float(t_min), float(t_max)))


class HoldingTorques:
    """Generalised torques the muscles and servos must supply to hold a posture (nominal model).

    τ = qfrc_bias(q, q̇ = 0) − Jᵀ w: gravity through every joint (so the scapula joints also carry
    the arm) minus what an external wrench w on the hand contributes.

    Args:
        robot: the nominal robot.
    """

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.model = robot.model
        self.data = mujoco.MjData(self.model)
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))
        self._sites = {s: robot.site_id(robot.hand_site(s)) for s in robot.arms}
        self._torso = robot.body_id(robot.body_frame)

    def compute(self, qpos: np.ndarray, load: dict[str, np.ndarray] | None = None) -> np.ndarray:
        """Holding torques (nv,) in N m at ``qpos``.

        Args:
            qpos: posture, (nq,), rad.
            load: ``{side: wrench}``: the force (3,) in N, or force and torque (6,) in N and N m,
                that the environment applies at the arm's hand site, in the body frame.
                For a held mass m: force (0, 0, −m g) in the body frame's orientation.
        """
        m, d = self.model, self.data
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        tau = np.empty(m.nv)
        mujoco.mj_rne(m, d, 0, tau)
        for side, wrench in (load or {}).items():
            if side not in self._sites:
                allowed = " or ".join(repr(s) for s in self._sites)
                raise InvalidInputError(f"Load side must be {allowed}; got {side!r}.")
            w = np.asarray(wrench, dtype=float)
            if w.shape not in ((3,), (6,)):
                raise InvalidInputError(
                    f"A hand load is a (3,) force or (6,) wrench; got {w.shape}."
                )
            rot = d.xmat[self._torso].reshape(3, 3)  # body frame -> world
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self._sites[side])
            tau -= self._jacp.T @ (rot @ w[:3])
            if w.shape == (6,):
                tau -= self._jacr.T @ (rot @ w[3:])
        return tau
