"""The scapulohumeral-rhythm posture generation of the paper (§III), step by step.

1. Start from the initial posture (keyframe ``initial``, scapula at its neutral zero).
2. Fix the scapula and solve the hand IK with the glenohumeral, elbow, forearm and wrist joints.
3. Set each coupled scapula joint to ``A ×`` the matching shoulder angle of that solution
   (``θ_scapula = A · θ_shoulder`` in the model's joint coordinates, whose zero is the anatomical
   neutral), clipped to the scapula joint's range; a clip is reported. On a model with joint
   equalities the arm's coupled joints are then set from their partners, so a joint the model
   couples to a moved scapula joint follows it (the clip keeps it within its range too).
4. Fix the moved scapula and solve the hand IK again with the same joints.

``A`` and the coupled pairs come from the robot description (docs/robot.md); Kengoro's are the
paper's: ``A = 1/2.7`` (its human reference value) and roll↔roll, yaw↔yaw as in its Table I.

Reach limit: the scapula pivots at the sternoclavicular joint, so the rhythm also moves the
glenohumeral centre (up to ~7 cm at large shoulder roll). For about one target in eight of the
arm's workspace that an arm with the scapula at rest reaches, the moved shoulder leaves the hand
target out of reach and step 4 cannot converge. With ``reach_limited`` (the default) the
procedure then applies the largest share ``s`` of the rhythm's scapula motion (found by
bisection, ``s`` in [0, 1); ``s = 0`` is step 2's posture) with which step 4 converges, and
reports ``s`` as ``rhythm_scale``; wherever the full rhythm reaches the target, ``s = 1`` and the
result is the paper's procedure exactly.

Where step 2 cannot converge (a joint limit blocks it, or the target lies out of the fixed
scapula's reach), the procedure carries on from step 2's closest posture, and the result says so
(:attr:`RhythmResult.fixed_scapula_converged`).

``procedure="coupled"`` replaces steps 2-4 by one solve that holds the rhythm on the *final*
posture (:mod:`bodyimage.posture.coupled`): the scapula at A × the final shoulder angle, within
the ranges of both. The paper's four steps stay the default.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from bodyimage.exceptions import InvalidInputError, UnknownNameError
from bodyimage.posture.coupled import CoupledRhythm
from bodyimage.posture.ik import HandIK, IKResult
from bodyimage.posture.target import HandTarget
from bodyimage.robot.couplings import apply_couplings
from bodyimage.robot.model import RobotModel

#: The paper's human reference value of the rhythm ratio (Kengoro's description has it).
DEFAULT_RHYTHM_RATIO = 1.0 / 2.7
#: The rhythm procedures: the paper's four steps (the default) and the coupled solve.
PROCEDURES = ("paper", "coupled")


@dataclass(frozen=True)
class RhythmResult:
    """Outcome of the four-step rhythm procedure for one hand target.

    Attributes:
        side: the arm that was solved.
        ratio: the rhythm ratio ``A`` used.
        fixed_scapula: result of step 2 (scapula held at the initial posture).
        final: result of step 4 (scapula moved by the rhythm, then held); equal to
            ``fixed_scapula`` when the procedure ran without scapula motion.
        scapula_commanded: ``A × θ_shoulder`` of each coupled scapula joint before clipping (rad).
        clipped: coupled scapula joints whose commanded value lay outside their range.
        scapula: whether steps 3 and 4 were run.
        rhythm_scale: share of step 3's scapula motion applied: 1 as the paper states it, less
            when the full motion leaves the target out of reach (see the module docstring).
        procedure: ``paper`` (the four steps) or ``coupled`` (one solve on the rhythm, whose
            ``fixed_scapula`` is its ``final``: it has no fixed-scapula stage).
    """

    side: str
    ratio: float
    fixed_scapula: IKResult
    final: IKResult
    scapula_commanded: dict[str, float] = field(default_factory=dict)
    clipped: tuple[str, ...] = ()
    scapula: bool = True
    rhythm_scale: float = 1.0
    procedure: str = "paper"

    @property
    def fixed_scapula_converged(self) -> bool | None:
        """Whether step 2 reached the target; False: a joint limit (or the fixed scapula's
        reach) blocked it and steps 3-4 carried on from its closest posture; None in the
        coupled procedure, which has no step 2."""
        return None if self.procedure == "coupled" else self.fixed_scapula.converged

    @property
    def reach_limited(self) -> bool:
        """Whether less than the full rhythm was applied to keep the target within reach."""
        return self.rhythm_scale < 1.0

    @property
    def converged(self) -> bool:
        """Whether the final stage reached the target within tolerance."""
        return self.final.converged

    @property
    def qpos(self) -> np.ndarray:
        """Full joint vector (nq,) of the final stage (rad)."""
        return self.final.qpos


class RhythmIK:
    """Posture generation with the scapulohumeral rhythm on top of :class:`HandIK`.

    Args:
        ik: the hand-pose IK solver (default: a new one on Kengoro).
        ratio: rhythm ratio ``A`` (dimensionless); ``θ_scapula = A · θ_shoulder``. Default: the
            robot description's.
        pairs: (scapula joint, shoulder joint) pairs for every arm, each name a joint of the arm
            or what follows the arm's side and an underscore (Kengoro's
            ``(("scapula_roll", "shoulder_roll"),)`` means ``left_scapula_roll`` with
            ``left_shoulder_roll`` on the left arm). Default: each arm's pairs in the robot
            description.
        initial: the initial posture of step 1, a full qpos (rad) or keyframe name.
        reach_limited: when step 4 cannot converge with the full rhythm, apply the largest share
            of it that converges (reported); False: the procedure exactly as stated, which then
            fails for those targets.
        limit_steps: bisection steps of the reach limit (resolution 2^-steps of the motion).
        procedure: ``paper`` (the four steps, the default) or ``coupled`` (the rhythm held on
            the final posture, :mod:`bodyimage.posture.coupled`; ``reach_limited`` does not
            apply: it always holds the full rhythm).
    """

    def __init__(
        self,
        ik: HandIK | None = None,
        *,
        ratio: float | None = None,
        pairs: Iterable[tuple[str, str]] | None = None,
        initial: np.ndarray | str = "initial",
        reach_limited: bool = True,
        limit_steps: int = 6,
        procedure: str = "paper",
    ):
        if procedure not in PROCEDURES:
            raise UnknownNameError("rhythm procedure", procedure, PROCEDURES)
        self.procedure = procedure
        self.ik = ik if ik is not None else HandIK()
        self.reach_limited = bool(reach_limited)
        if limit_steps < 1:
            raise InvalidInputError(f"limit_steps must be at least 1; got {limit_steps}.")
        self.limit_steps = int(limit_steps)
        self.robot = robot = self.ik.robot
        model_sides = [s for s in robot.arms if robot.arm(s).rhythm_model] if pairs is None else []
        if ratio is not None and model_sides:
            raise InvalidInputError(
                f"the rhythm of the {model_sides[0]} arm is the model's coupling (rhythm = "
                '"model" in the robot description); a rhythm ratio does not apply to it.'
            )
        ratio = float(robot.rhythm_ratio if ratio is None else ratio)
        if not np.isfinite(ratio):
            raise InvalidInputError(f"rhythm ratio must be a finite number; got {ratio}.")
        self.ratio = ratio
        given = None if pairs is None else tuple((str(a), str(b)) for a, b in pairs)
        self.initial = self.ik.as_qpos(initial, "initial")
        self.pairs: dict[str, tuple[tuple[str, str], ...]] = {}  # per arm, joint names
        self._side = {}
        self._scapula_fixed = {}  # free-joint masks of each arm with the scapula fixed
        self._laws = {}  # per arm: each pair's θ_scapula as a function of θ_partner (rad)
        self._couplings = {s: robot.couplings(s) for s in robot.arms}  # the model's, per arm
        self._index = {n: i for i, n in enumerate(robot.joint_names)}
        for side in robot.arms:
            scap_names = robot.scapula_joints(side)
            coupled = robot.rhythm_pairs(side) if given is None else _arm_pairs(robot, side, given)
            self.pairs[side] = coupled
            self._laws[side] = _laws(robot, side, coupled, ratio, side in model_sides)
            scap_idx = robot.qpos_index([a for a, _ in coupled])
            shoulder_idx = robot.qpos_index([b for _, b in coupled])
            # Step 3's clip: the scapula ranges, narrowed to keep joints coupled to them in theirs.
            arm_names = robot.arm_joints(side)
            lim = robot.coupled_limits(side)[[arm_names.index(a) for a, _ in coupled]]
            self._side[side] = (scap_names, scap_idx, shoulder_idx, lim)
            self._scapula_fixed[side] = self.ik.free_mask(side, scap_names)
        #: The arms whose rhythm is the model's coupling (``rhythm = "model"``), not ``ratio``.
        self.model_rhythm_arms = tuple(model_sides)
        ratio_pairs = {s: () if s in model_sides else p for s, p in self.pairs.items()}
        self.coupled = (
            CoupledRhythm(self.ik, ratio_pairs, ratio) if procedure == "coupled" else None
        )

    def held_joints(self, side: str) -> tuple[str, ...]:
        """The scapula joints of ``side`` held in the final solve: all of them in the paper's
        procedure, those without a rhythm partner in the coupled one."""
        if self.coupled is not None:
            return self.coupled.arms[side].held
        return self._side[side][0]

    def solve(
        self, target: HandTarget, *, scapula: bool = True, initial: np.ndarray | None = None
    ) -> RhythmResult:
        """Run the procedure for one target (body frame).

        Args:
            target: hand target.
            scapula: run steps 3 and 4 (scapula motion); False stops after step 2.
            initial: full qpos (rad) of step 1; default the solver's initial posture.

        Returns:
            Both stages, the commanded scapula angles and which were clipped.
        """
        if not isinstance(target, HandTarget):
            raise InvalidInputError(f"target must be a HandTarget; got {type(target).__name__}.")
        if target.side not in self._side:
            raise UnknownNameError("side", target.side, self._side)
        q_init = self.initial if initial is None else self.ik.as_qpos(initial, "initial")
        scap_names = self._side[target.side][0]
        ik = self.ik
        # Steps 1-2: from the initial posture, scapula fixed.
        if scapula and self.coupled is not None:
            return self._coupled_result(target, q_init)
        first = ik.solve(target, q_init, frozen=scap_names)
        if not scapula:
            return RhythmResult(target.side, self.ratio, first, first, {}, (), False)
        # Step 3: the rhythm, clipped to the scapula range.
        commanded, moved = self._rhythm(target.side, first.qpos)
        q_mid = self._place(target.side, first.qpos.copy(), moved)
        # Step 4: fix the moved scapula and solve again, starting from step 2's solution (unless
        # the reach limit will act anyway: the moved shoulder provably leaves the target out of
        # reach).
        hopeless = (
            self.reach_limited
            and first.converged
            and ik.beyond_reach(target, q_mid, self._scapula_fixed[target.side])
        )
        final = None if hopeless else ik.solve(target, q_mid, frozen=scap_names)
        final, scale = self._limit_to_reach(target, first, final, moved)
        return self._result(target.side, first, final, commanded, moved, scale)

    def _coupled_result(self, target: HandTarget, q_init: np.ndarray) -> RhythmResult:
        """The coupled procedure's result: one solve, the rhythm exact on the final posture."""
        assert self.coupled is not None
        final = self.coupled.solve(target, q_init)
        _, scap_idx, shoulder_idx, _ = self._side[target.side]
        names = [self.robot.joint_names[i] for i in scap_idx]
        commanded = self._law(target.side, final.qpos[shoulder_idx])
        return RhythmResult(
            side=target.side,
            ratio=self.ratio,
            fixed_scapula=final,
            final=final,
            scapula_commanded=dict(zip(names, commanded.tolist(), strict=True)),
            procedure="coupled",
        )

    def _limit_to_reach(
        self, target: HandTarget, first: IKResult, final: IKResult | None, moved: np.ndarray
    ) -> tuple[IKResult, float]:
        """Step 4 with the largest share of the scapula motion that converges (see module).

        ``final`` is step 4 with the full rhythm, None if it was skipped as out of reach.
        """
        if final is not None and (final.converged or not first.converged or not self.reach_limited):
            return final, 1.0
        scap_names, scap_idx, _, _ = self._side[target.side]
        mask = self._scapula_fixed[target.side]
        rest = first.qpos[scap_idx]
        lo, hi, best = 0.0, 1.0, first  # s = 0: step 2's posture, which converged
        q = first.qpos.copy()
        for _ in range(self.limit_steps):
            s = 0.5 * (lo + hi)
            self._place(target.side, q, rest + s * (moved - rest))
            if self.ik.beyond_reach(target, q, mask):
                hi = s  # provably: no solve needed
                continue
            trial = self.ik.solve(target, q, frozen=scap_names)
            if trial.converged:
                lo, best = s, trial
            else:
                hi = s
        return best, lo

    def _rhythm(self, side: str, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step 3 for ``side``: (A × shoulder angles, the same clipped to the scapula ranges)."""
        _, _, shoulder_idx, lim = self._side[side]
        commanded = self._law(side, qpos[shoulder_idx])
        return commanded, np.minimum(np.maximum(commanded, lim[:, 0]), lim[:, 1])

    def _place(self, side: str, qpos: np.ndarray, scapula: np.ndarray) -> np.ndarray:
        """``qpos`` (nq,) with ``side``'s paired scapula joints at ``scapula`` (rad) and the
        arm's coupled joints set from their partners (step 3's posture; in place, returned)."""
        scap_idx = self._side[side][1]
        qpos[scap_idx] = scapula
        if self._couplings[side]:
            apply_couplings(qpos, self._couplings[side], self._index)
            qpos[scap_idx] = scapula  # rhythm = "model": a clipped scapula joint stays clipped
        return qpos

    def _law(self, side: str, partners: np.ndarray) -> np.ndarray:
        """Step 3's scapula angles (rad) of ``side``'s pairs at their partners' angles (rad):
        ``A ×`` them, or the model's couplings with ``rhythm = "model"``."""
        laws = self._laws[side]
        if laws is None:
            return self.ratio * partners
        return np.array([float(law.value(x)) for law, x in zip(laws, partners, strict=True)])

    def _result(
        self,
        side: str,
        first: IKResult,
        final: IKResult,
        commanded: np.ndarray,
        moved: np.ndarray,
        scale: float = 1.0,
    ) -> RhythmResult:
        names = [self.robot.joint_names[i] for i in self._side[side][1]]
        return RhythmResult(
            side=side,
            ratio=self.ratio,
            fixed_scapula=first,
            final=final,
            scapula_commanded=dict(zip(names, commanded.tolist(), strict=True)),
            clipped=tuple(n for n, c, m in zip(names, commanded, moved, strict=True) if c != m),
            scapula=True,
            rhythm_scale=scale,
        )

    def solve_many(
        self, targets: Sequence[HandTarget], *, scapula: bool = True, vectorized: bool = True
    ) -> list[RhythmResult]:
        """Run the procedure for each target, in order.

        With ``vectorized``, steps 2 and 4 are each solved for all targets together
        (:meth:`HandIK.solve_many`); otherwise target by target with :meth:`solve`.
        """
        if not vectorized or (scapula and self.coupled is not None):
            return [self.solve(t, scapula=scapula) for t in targets]
        for i, t in enumerate(targets):
            if not isinstance(t, HandTarget):
                raise InvalidInputError(f"target {i} is not a HandTarget.")
        frozen = tuple(j for side in self.robot.arms for j in self._side[side][0])
        first = self.ik.solve_many(targets, self.initial, frozen=frozen)
        if not scapula:
            return [
                RhythmResult(t.side, self.ratio, r, r, {}, (), False)
                for t, r in zip(targets, first, strict=True)
            ]
        starts = np.array([r.qpos for r in first]).reshape(len(targets), -1)
        commands = []
        for k, (t, r) in enumerate(zip(targets, first, strict=True)):
            commanded, moved = self._rhythm(t.side, r.qpos)
            self._place(t.side, starts[k], moved)
            commands.append((commanded, moved))
        final = self.ik.solve_many(targets, starts, frozen=frozen)
        out = []
        for t, r1, r2, (commanded, moved) in zip(targets, first, final, commands, strict=True):
            r2, scale = self._limit_to_reach(t, r1, r2, moved)
            out.append(self._result(t.side, r1, r2, commanded, moved, scale))
        return out


def _laws(robot: RobotModel, side: str, pairs, ratio: float, model: bool):
    """The rhythm of ``side``: None for ``A ×`` each partner, or with ``model`` (``rhythm =
    "model"``) the model's coupling of each pair, in ``pairs``' order. A ratio pair may not
    hold a joint the model couples (it would contradict the model's equality)."""
    if model:
        return robot.rhythm_couplings(side)
    coupled = {c.joint: c for c in robot.couplings(side)}
    for scap, partner in pairs:
        for joint in (scap, partner):
            if joint in coupled:
                raise InvalidInputError(
                    f"rhythm pair ({scap!r}, {partner!r}): {joint!r} is coupled by the model's "
                    f"joint equality {coupled[joint].name!r}; a ratio rhythm may not move it."
                )
    return None


def _arm_pairs(
    robot: RobotModel, side: str, pairs: tuple[tuple[str, str], ...]
) -> tuple[tuple[str, str], ...]:
    """``pairs`` as joint names of ``side``'s arm: each name a joint of the arm, or the arm's
    side and an underscore in front of it; the scapula joint must be one of the arm's scapula
    joints, its partner a muscle-driven joint of the arm outside the scapula."""
    arm = robot.arm(side)
    scapula = arm.scapula
    partners = tuple(j for j in arm.joints if j not in scapula and j not in arm.servos)

    def resolve(name: str, kind: str, allowed: tuple[str, ...]) -> str:
        for candidate in (name, f"{side}_{name}"):
            if candidate in allowed:
                return candidate
        raise UnknownNameError(kind, name, allowed)

    out, seen = [], set()
    for scap, shoulder in pairs:
        a = resolve(scap, "scapula joint", scapula)
        b = resolve(shoulder, "shoulder joint", partners)
        if a in seen:
            raise InvalidInputError(f"scapula joint {scap!r} appears in two rhythm pairs.")
        seen.add(a)
        out.append((a, b))
    return tuple(out)
