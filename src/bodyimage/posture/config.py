"""The hand-pose IK solver's constants: the settings a caller chooses and the fixed rules."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from bodyimage.exceptions import InvalidInputError

_POSITIVE = (
    "orientation_weight",
    "position_tolerance",
    "orientation_tolerance",
    "posture_tolerance",
    "max_step",
)


@dataclass(frozen=True)
class IKConfig:
    """Settings of :class:`bodyimage.posture.ik.HandIK`, one value each with its reason.

    The damped step is ``dq = z + Jᵀ (J Jᵀ + λ Λ)⁻¹ (e − J z)`` with ``z = gain (q_ref − q)``,
    ``λ = damping · (‖e_p‖² + w² ‖e_r‖²) + min_damping`` and ``Λ = diag(1, 1, 1, 1/w², 1/w², 1/w²)``
    (``w = orientation_weight``); see :mod:`bodyimage.posture.dls`.

    Attributes:
        orientation_weight: length (m) that one radian of orientation error counts as against
            position error (0.2 m: about a forearm, so a degree weighs like 3.5 mm at the hand).
        position_tolerance: convergence threshold on the position error (m); 1 µm, far below
            the 0.1 mm the robot's experiments need, so a result is exact for them.
        orientation_tolerance: convergence threshold on the orientation error (rad); 1 µrad,
            for the same reason.
        posture_tolerance: once the task is met, keep iterating on the posture term until the
            joint step (Euclidean norm over the arm's joints, rad) is at most this; 1 mrad
            settles the redundancy to well below a sensor's resolution. ``math.inf`` stops as
            soon as the task is met.
        posture_gain: gain of the posture term ``z`` (1: the full step toward the reference
            within the task's null space, the fastest that still converges).
        max_iterations: iteration budget of one attempt; 60 is about four times what a
            reachable target needs from the initial posture.
        max_step: largest Euclidean norm of one joint step (rad); longer steps are scaled down
            so that one linearisation is never followed more than about a radian.
        damping: λ_e, the error-proportional damping (1/m²): large steps far from the target,
            Gauss–Newton speed near it.
        min_damping: λ_min, the constant damping floor (m²) that keeps ``J Jᵀ + λ Λ`` positive
            definite at a singularity with zero error.
        stall_limit: iterations without a relative improvement of the score of
            ``1 − stall_improvement`` after which an attempt that has not met the task stops
            (12: a converging run improves every iteration; a stuck one should give the
            remaining budget to the next start).
        stall_improvement: factor the best score must drop below to count as progress.
        polish_gains: factors of ``posture_gain`` of the polish after a task-only attempt
            converged: the full posture term first, a quarter of it if that fails.
        batch_minimum: below this many open targets the vectorised solve hands the rest to the
            one-target solver (NumPy's per-call cost then outweighs the batch).
        reach_slack: rounding margin (m) of the exact reach test: 1 nm.
        fallback_seed: seed of the fixed interior fallback starts (the solve stays
            deterministic).
        fallback_interior: the interior fallback starts are uniform in this share of each
            joint's range, away from the limits.
        fallback_draws: number of interior fallback starts (after ``home`` and the midpoints).
    """

    orientation_weight: float = 0.2
    position_tolerance: float = 1e-6
    orientation_tolerance: float = 1e-6
    posture_tolerance: float = 1e-3
    posture_gain: float = 1.0
    max_iterations: int = 60
    max_step: float = 1.0
    damping: float = 0.1
    min_damping: float = 1e-10
    stall_limit: int = 12
    stall_improvement: float = 0.999
    polish_gains: tuple[float, ...] = (1.0, 0.25)
    batch_minimum: int = 16
    reach_slack: float = 1e-9
    fallback_seed: int = 20240605
    fallback_interior: tuple[float, float] = (0.2, 0.8)
    fallback_draws: int = 2

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type == "float":
                object.__setattr__(self, f.name, float(value))
            elif f.type == "int":
                object.__setattr__(self, f.name, int(value))
        for name in _POSITIVE:
            value = getattr(self, name)
            if not value > 0:
                raise InvalidInputError(f"{name} must be positive; got {value}.")
        if self.max_iterations < 1:
            raise InvalidInputError(
                f"max_iterations must be at least 1; got {self.max_iterations}."
            )
        if not (math.isfinite(self.posture_gain) and self.posture_gain >= 0.0):
            raise InvalidInputError(f"posture_gain must be 0 or more; got {self.posture_gain}.")

    @property
    def stage_gains(self) -> tuple[float, ...]:
        """Posture gains of the runs from one start: with the posture term, then the task alone.

        Without a posture term (gain 0) a single run."""
        gain = self.posture_gain
        return (gain, 0.0) if gain > 0.0 else (0.0,)

    @property
    def polish(self) -> tuple[float, ...]:
        """Posture gains of the polish after a task-only run converged (see ``polish_gains``)."""
        return tuple(f * self.posture_gain for f in self.polish_gains)

    def score(self, position_error: float, orientation_error: float | None) -> float:
        """The attempt's merit ``ep² + (w·er)²`` (m²) from its errors (m, rad)."""
        if orientation_error is None:
            return position_error * position_error + 0.0
        ori = (self.orientation_weight * orientation_error) ** 2
        return position_error * position_error + ori
