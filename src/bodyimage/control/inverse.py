"""Body-image inverse: muscle lengths l* with f(l*, t*) = θ*, closest to the geometric prior.

For one group network f (lengths, tensions → joint angles), target angles θ* and tensions t*,

    minimise ‖l − l_prior‖²  subject to  f(l, t*) = θ*,

solved by Gauss–Newton on the constraint: at l_k, with r = θ* − f(l_k) and J = ∂f/∂l,
the linearised problem's solution is

    l_{k+1} = l_prior + Jᵀ (J Jᵀ + μ I)⁻¹ (r + J (l_k − l_prior)),

(damped least squares, μ small). l_prior is the geometric model's length l_geo(θ*), so muscles
the network does not need to move stay where the geometric model puts them. There are more
muscles than joints, so the constraint leaves freedom and the minimum-change step uses it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dposv

from bodyimage.selfimage.network import NumpyGroupNetwork


@dataclass(frozen=True)
class InverseResult:
    """Lengths of one group.

    Attributes:
        lengths: l*, (n_muscles,), m.
        error: θ* − f(l*, t*), (n_joints,), rad.
        iterations: Gauss–Newton iterations used.
    """

    lengths: np.ndarray
    error: np.ndarray
    iterations: int


def inverse_lengths(
    net: NumpyGroupNetwork,
    theta: np.ndarray,
    tensions: np.ndarray,
    prior: np.ndarray,
    iterations: int = 5,
    damping: float = 1e-8,
    tol: float = 1e-5,
) -> InverseResult:
    """Muscle lengths that the network maps, with ``tensions``, to ``theta``.

    Args:
        net: the group network (NumPy snapshot).
        theta: target joint angles θ*, (n_joints,), rad.
        tensions: tensions t*, (n_muscles,), N.
        prior: geometric lengths l_geo(θ*), (n_muscles,), m; also the starting point.
        iterations: maximum Gauss–Newton iterations.
        damping: μ in rad² (regularises J Jᵀ near singular postures).
        tol: stop when every |θ* − f| is below this, rad.
    """
    prior = np.asarray(prior, dtype=float)
    x = prior
    reg = damping * np.eye(len(theta))
    offset = net.tension_offset(np.asarray(tensions, dtype=float))
    angles, jac = net.angles_and_jacobian_at(x, offset)
    r = theta - angles
    it = 0
    while it < iterations and np.abs(r).max() > tol:
        # J Jᵀ + μI is symmetric positive definite: LAPACK's Cholesky solve (NumPy's is slow
        # for 4x4 systems).
        _, y, info = dposv(jac @ jac.T + reg, r + jac @ (x - prior))
        if info != 0:
            y = np.linalg.lstsq(jac @ jac.T + reg, r + jac @ (x - prior), rcond=None)[0]
        x = prior + jac.T @ y
        angles, jac = net.angles_and_jacobian_at(x, offset)
        r = theta - angles
        it += 1
    return InverseResult(x, r, it)
