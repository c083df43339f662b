"""Coupled joints: the model's joint equality constraints (docs/robot.md, "Coupled joints").

MuJoCo's joint equality ``<equality><joint joint1=… joint2=… polycoef="a0 … a4"/>`` ties
``joint1`` (the *dependent* joint) to ``joint2`` (its *partner*, independent)::

    y − y0 = a0 + a1 (x − x0) + a2 (x − x0)² + a3 (x − x0)³ + a4 (x − x0)⁴

with ``y``, ``x`` the two joints' angles and ``y0``, ``x0`` their reference angles (the model's
``qpos0``); without ``joint2`` it is ``y − y0 = a0``, a joint held fixed. bodyimage moves the
independent joints and computes every dependent one from its partner, so that each equality
holds exactly; ∂y/∂x = a1 + 2 a2 (x − x0) + 3 a3 (x − x0)² + 4 a4 (x − x0)³ (the chain rule of
the IK's Jacobian). Angles in rad.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from bodyimage.exceptions import InvalidInputError

#: The equality kinds MuJoCo names, for messages.
EQUALITY_KINDS = {
    int(mujoco.mjtEq.mjEQ_CONNECT): "connect",
    int(mujoco.mjtEq.mjEQ_WELD): "weld",
    int(mujoco.mjtEq.mjEQ_JOINT): "joint",
    int(mujoco.mjtEq.mjEQ_TENDON): "tendon",
}


@dataclass(frozen=True)
class JointCoupling:
    """One joint equality of the model: ``joint`` a polynomial of ``partner``.

    Attributes:
        name: the equality's name (``equality N`` for an unnamed one).
        joint: the dependent joint (MuJoCo's ``joint1``).
        partner: the independent joint (``joint2``), or None: ``joint`` is held at
            ``reference + coefficients[0]``.
        coefficients: ``polycoef`` a0 … a4 (a0 in rad, a_k in rad^(1−k)).
        reference: ``joint``'s reference angle ``y0`` (``qpos0``), rad.
        partner_reference: ``partner``'s reference angle ``x0``, rad (0 without a partner).
    """

    name: str
    joint: str
    partner: str | None
    coefficients: tuple[float, ...]
    reference: float
    partner_reference: float

    @property
    def linear(self) -> bool:
        """Whether the polynomial is of degree one or less."""
        return not any(self.coefficients[2:])

    def value(self, x: np.ndarray | float) -> np.ndarray:
        """The dependent joint's angle (rad) at the partner's angle ``x`` (rad)."""
        d = np.asarray(x, dtype=float) - self.partner_reference
        c = self.coefficients
        if self.partner is None:
            return self.reference + c[0] + 0.0 * d
        return self.reference + c[0] + d * (c[1] + d * (c[2] + d * (c[3] + d * c[4])))

    def slope(self, x: np.ndarray | float) -> np.ndarray:
        """∂(dependent angle)/∂(partner angle) at ``x`` (rad): dimensionless."""
        d = np.asarray(x, dtype=float) - self.partner_reference
        c = self.coefficients
        if self.partner is None:
            return 0.0 * d
        return c[1] + d * (2.0 * c[2] + d * (3.0 * c[3] + d * 4.0 * c[4]))

    def following(self, law: JointCoupling) -> JointCoupling:
        """This coupling with its partner set by ``law``, a linear coupling of the partner to
        another joint ``x`` (the rhythm's ``θ_scapula = A · x``): ``joint = p(law(x))`` as one
        polynomial of ``x`` about ``law``'s partner reference, of the same degree. With
        ``s − s0 = b + A (x − x0)`` (``b`` the law's offset from this coupling's partner
        reference at ``x0``), ``a_k`` becomes ``a_k A^k`` where ``b = 0`` and the polynomial
        re-expanded about ``x0`` otherwise."""
        if law.joint != self.partner or not law.linear or law.partner is None:
            raise InvalidInputError(f"{law.name!r} is no linear law of {self.partner!r}.")
        shift = law.reference + law.coefficients[0] - self.partner_reference
        inner = np.polynomial.Polynomial([shift, law.coefficients[1]])
        coef = np.polynomial.Polynomial(self.coefficients)(inner).coef
        return JointCoupling(
            name=f"{self.name} with {law.name}",
            joint=self.joint,
            partner=law.partner,
            coefficients=tuple(float(v) for v in np.pad(coef, (0, 5 - coef.size))),
            reference=self.reference,
            partner_reference=law.partner_reference,
        )

    def preimage(self, lo: float, hi: float, box: tuple[float, float]) -> tuple[float, float]:
        """The partner's angles within ``box`` (rad) whose dependent angle lies in [lo, hi].

        Raises:
            InvalidInputError: none, or more than one interval (a nonlinear coupling whose
                range folds back); the message names the equality.
        """
        a, b = box
        c = self.coefficients
        poly = np.polynomial.Polynomial(c)  # in d = x − x0
        cuts = [a, b]
        for bound in (lo, hi):
            shifted = poly - (bound - self.reference)
            if shifted.degree() >= 1:
                for r in shifted.roots():
                    x = float(np.real(r)) + self.partner_reference
                    if abs(np.imag(r)) < 1e-12 and a < x < b:
                        cuts.append(x)
        cuts = sorted(cuts)
        inside = [
            (x0, x1)
            for x0, x1 in zip(cuts, cuts[1:], strict=False)
            if lo - 1e-12 <= float(self.value(0.5 * (x0 + x1))) <= hi + 1e-12
        ]
        merged: list[list[float]] = []
        for x0, x1 in inside:
            if merged and merged[-1][1] >= x0:
                merged[-1][1] = x1
            else:
                merged.append([x0, x1])
        if len(merged) != 1:
            what = "no angle" if not merged else "angles in more than one interval"
            raise InvalidInputError(
                f"the model's joint equality {self.name!r}: {what} of {self.partner!r} within "
                f"its range keep {self.joint!r} within its range; a coupling needs one interval"
            )
        return merged[0][0], merged[0][1]


def joint_couplings(model: mujoco.MjModel) -> tuple[JointCoupling, ...]:
    """The model's active joint equalities, in the model's order."""
    out = []
    for i in range(model.neq):
        if model.eq_type[i] != mujoco.mjtEq.mjEQ_JOINT or not model.eq_active0[i]:
            continue
        j1, j2 = int(model.eq_obj1id[i]), int(model.eq_obj2id[i])
        a1 = int(model.jnt_qposadr[j1])
        partner = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j2) if j2 >= 0 else None
        out.append(
            JointCoupling(
                name=mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_EQUALITY, i) or f"equality {i}",
                joint=mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j1) or f"joint {j1}",
                partner=partner,
                coefficients=tuple(float(v) for v in model.eq_data[i, :5]),
                reference=float(model.qpos0[a1]),
                partner_reference=float(model.qpos0[model.jnt_qposadr[j2]]) if j2 >= 0 else 0.0,
            )
        )
    return tuple(out)


def other_equalities(model: mujoco.MjModel) -> tuple[tuple[str, str, int, int, int], ...]:
    """The model's active equalities of other kinds: (name, kind, object type, id1, id2)."""
    out = []
    for i in range(model.neq):
        kind = int(model.eq_type[i])
        if kind == mujoco.mjtEq.mjEQ_JOINT or not model.eq_active0[i]:
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_EQUALITY, i) or f"equality {i}"
        objtype = int(model.eq_objtype[i])
        out.append((name, EQUALITY_KINDS.get(kind, f"kind {kind}"), objtype,
                    int(model.eq_obj1id[i]), int(model.eq_obj2id[i])))  # fmt: skip
    return tuple(out)


def apply_couplings(
    qpos: np.ndarray, couplings: tuple[JointCoupling, ...], index: dict[str, int]
) -> np.ndarray:
    """``qpos`` (nq,) or (N, nq), rad, with every dependent joint set from its partner (in
    place; returned). ``index``: qpos address of each joint name."""
    for c in couplings:
        x = qpos[..., index[c.partner]] if c.partner is not None else 0.0
        qpos[..., index[c.joint]] = c.value(x)
    return qpos
