"""The coupled rhythm procedure: the scapulohumeral rhythm held on the *final* posture.

The paper's four steps (:mod:`bodyimage.posture.rhythm`) put each coupled scapula joint at
A × the shoulder angle of step 2, solved with the scapula held; step 4 then moves the shoulder
again, so the final posture is on the rhythm only as far as step 4 leaves the shoulder where
step 2 put it, and for an arm with narrow ranges the posture the procedure insists on can lie
outside them where a posture on the rhythm exists. This procedure solves one coupled problem
instead, in reduced coordinates ``u``: the arm's joints outside the scapula (the shoulder, i.e.
glenohumeral, and the distal joints) are free, each coupled scapula joint is
``θ_scapula = A · θ_partner`` and a scapula joint without a partner stays where the initial
posture has it::

    q_arm = E u + c,   E = ∂q_arm/∂u  (1 on u's own joints, A at (scapula joint, partner)),

so the hand Jacobian in ``u`` is ``J_u = J_q E`` (the chain rule; ``J_q`` from ``mj_jacSite``)
and the rhythm holds exactly at every iterate. The ranges of both joints of a pair make one
interval of the partner: its own range intersected with the scapula joint's range divided by
``A``, so the limits of the scapula and of the shoulder are a box in ``u``.

On a model with joint equalities (docs/robot.md, "Coupled joints") the model's coupled joints
follow their partners here too, and with ``rhythm = "model"`` the rhythm *is* the model's coupling
of the scapula joints. A joint the model couples to a ratio-paired scapula joint (MyoArm's
``unrothum_r3_r = −acromioclavicular_r3_r`` with the upward rotation on the ratio) follows the
pair's partner through the rhythm, ``y = f(A · x)`` (:class:`RhythmChain`): its Jacobian term
``f'(A x) A`` and the partner's range narrowed to keep it within its own. The reduced coordinates
and the iteration are :mod:`bodyimage.posture.reduced`'s. The iteration is the hand IK's damped
least-squares step with the posture term in the task's null space and saturation at the bounds
(:mod:`bodyimage.posture.dls`; the same constants, :class:`~bodyimage.posture.config.IKConfig`), in
NumPy: it is not the compiled path of the paper's procedure. The starts follow the hand IK's
schedule (:mod:`bodyimage.posture.schedule`) in ``u``: the initial posture projected onto the
rhythm, then keyframe ``home``, the box's midpoints and fixed interior draws, each with the posture
term, then the task alone and a posture polish; the exact reach test (the coupled scapula joints
free) runs before the first fallback. Frames: targets in the body frame, solved in the world frame;
angles in rad, m.
"""

from __future__ import annotations

from bodyimage.posture.ik import HandIK
from bodyimage.posture.reduced import ReducedArm, ReducedSolver
from bodyimage.posture.schedule import IKResult
from bodyimage.posture.target import HandTarget
from bodyimage.robot.couplings import JointCoupling


def ratio_couplings(pairs: tuple[tuple[str, str], ...], ratio: float) -> tuple[JointCoupling, ...]:
    """The rhythm ``θ_scapula = A · θ_partner`` of each (scapula joint, partner) pair as a
    coupling of slope ``A`` (dimensionless)."""
    return tuple(
        JointCoupling(
            f"rhythm ratio {ratio:g}", scap, partner, (0.0, ratio, 0.0, 0.0, 0.0), 0.0, 0.0
        )
        for scap, partner in pairs
    )


class RhythmChain:
    """A model coupling ``y = f(s)`` whose partner ``s`` is a ratio-paired scapula joint, as a
    coupling of the pair's partner ``x`` (``s = law(x) = A · x``), so that the reduced arm sees
    no chain: its value is the model's ``f`` at the rhythm's ``s`` (the equality exact on the
    posture), its slope and its partner's range those of ``f(A · x)`` as one polynomial
    (:meth:`~bodyimage.robot.couplings.JointCoupling.following`).

    Args:
        coupling: the model's coupling of ``y`` to ``s``.
        law: the rhythm of ``s`` (:func:`ratio_couplings`).
    """

    def __init__(self, coupling: JointCoupling, law: JointCoupling):
        self.coupling, self.law = coupling, law
        self.composed = coupling.following(law)
        self.name, self.joint, self.partner = coupling.name, coupling.joint, law.partner

    def value(self, x):
        """``y`` (rad) at the partner's angle ``x`` (rad)."""
        return self.coupling.value(self.law.value(x))

    def slope(self, x):
        """∂y/∂x at ``x`` (rad): dimensionless."""
        return self.composed.slope(x)

    def preimage(self, lo: float, hi: float, box: tuple[float, float]) -> tuple[float, float]:
        """The angles of ``x`` within ``box`` (rad) that keep ``y`` within [lo, hi]."""
        return self.composed.preimage(lo, hi, box)


class CoupledArm(ReducedArm):
    """One arm's reduced coordinates of the coupled rhythm (module docstring): the coupled
    scapula joints and the model's coupled joints follow their partners (through the rhythm
    where a partner is a coupled scapula joint), the scapula joints without a partner are held.

    Args:
        ik: the hand IK (its chain and robot).
        side: the arm.
        pairs: the arm's (scapula joint, partner joint) pairs of a ratio rhythm (none with
            ``rhythm = "model"``, whose pairs are the model's couplings).
        ratio: the rhythm ratio ``A`` (dimensionless).

    Raises:
        InvalidInputError: no angle of a partner keeps it and its coupled joint within their
            ranges (the message names both).
    """

    def __init__(self, ik: HandIK, side: str, pairs: tuple[tuple[str, str], ...], ratio: float):
        robot = ik.robot
        laws = {c.joint: c for c in ratio_couplings(pairs, ratio)}
        model = tuple(
            RhythmChain(c, laws[c.partner]) if c.partner in laws else c
            for c in robot.couplings(side)
        )
        couplings = (*laws.values(), *model)
        coupled = {c.joint for c in couplings}
        held = tuple(j for j in robot.scapula_joints(side) if j not in coupled)
        super().__init__(ik.chain(side), couplings, held)


class CoupledRhythm:
    """The coupled rhythm procedure on every arm of ``ik`` (module docstring).

    Args:
        ik: the hand IK; its ``data`` is used for the kinematics (not thread-safe, like it).
        pairs: per arm, its (scapula joint, partner joint) pairs of a ratio rhythm.
        ratio: the rhythm ratio ``A``.
    """

    def __init__(self, ik: HandIK, pairs: dict[str, tuple[tuple[str, str], ...]], ratio: float):
        self.ik = ik
        self.cfg = ik.config
        self.arms = {side: CoupledArm(ik, side, p, ratio) for side, p in pairs.items()}
        self._solver = ReducedSolver(ik.model, ik.data, ik.config)

    def solve(self, target: HandTarget, start) -> IKResult:
        """Solve ``target`` (body frame) on the rhythm, from ``start`` (a full qpos, rad, whose
        held scapula joints and other arms stay).

        Returns:
            The first converged attempt, else the one with the smallest error; ``qpos`` exactly
            on the rhythm and within the joint ranges.
        """
        world = self.ik.world_target(target, start)
        arm = self.arms[target.side]
        return self._solver.solve(arm, world, start, self.ik.reference)
