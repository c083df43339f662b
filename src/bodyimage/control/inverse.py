"""Body-image inverse: muscle lengths l* with f(l*, t*) = θ*, closest to the geometric prior.

For one group network f (lengths, tensions → joint angles), target angles θ* and tensions t*,

    minimise ‖l − l_prior‖²  subject to  f(l, t*) = θ*,

solved by Gauss–Newton on the constraint: at l_k, with r = θ* − f(l_k) and J = ∂f/∂l,
the linearised problem's solution is

    l_{k+1} = l_prior + Jᵀ (J Jᵀ + μ I)⁻¹ (r + J (l_k − l_prior)),

(damped least squares, μ small). l_prior is the geometric model's length l_geo(θ*), so muscles
the network does not need to move stay where the geometric model puts them. There are more
muscles than joints, so the constraint leaves freedom and the minimum-change step uses it.

The full step is taken only if it shrinks the largest joint residual |r|; otherwise it is
halved until it does (a backtracking line search, at most :data:`BACKTRACKS` halvings). A learned
network is curved where the geometric one is nearly linear, and the full steps then cycle: on
seed 1's learned image, the inverse without the line search ended 2.0–3.6° from θ* in the right
arm on every one of 10 evaluation postures (more iterations did not help), which the robot then
executed as a posture error of the same size; with it, 20 iterations end within 0.003° on 9 of
the 10 and 0.13° on the last.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dposv

from bodyimage.selfimage.network import NumpyNetwork

#: Halvings of a Gauss–Newton step that does not shrink the largest residual.
BACKTRACKS = 8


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
    net: NumpyNetwork,
    theta: np.ndarray,
    tensions: np.ndarray,
    prior: np.ndarray,
    iterations: int = 20,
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
    worst = np.abs(r).max()
    while it < iterations and worst > tol:
        # J Jᵀ + μI is symmetric positive definite: LAPACK's Cholesky solve (NumPy's is slow
        # for 4x4 systems).
        _, y, info = dposv(jac @ jac.T + reg, r + jac @ (x - prior))
        if info != 0:
            y = np.linalg.lstsq(jac @ jac.T + reg, r + jac @ (x - prior), rcond=None)[0]
        step = prior + jac.T @ y - x
        for _ in range(BACKTRACKS + 1):
            x_new = x + step
            angles, jac_new = net.angles_and_jacobian_at(x_new, offset)
            r_new = theta - angles
            if np.abs(r_new).max() < worst:
                break
            step = 0.5 * step
        else:  # no step along this direction helps: stop where the residual was smallest
            break
        x, jac, r = x_new, jac_new, r_new
        worst = np.abs(r).max()
        it += 1
    return InverseResult(x, r, it)
