"""Today's wire-guide and muscle-unit refreshes in NumPy, as they were before they were compiled:
the references ``CompliantGuides.update`` and ``MuscleUnits.update`` must equal bit for bit.

Copies as of commit 79d95b1, kept unchanged so that the tests compare the compiled refreshes
against them.
"""

from __future__ import annotations

import numpy as np

from bodyimage.sim.routes import RELAXATION


def guides_update(self) -> None:
    """Move each guide a share of the way to its equilibrium under the present pull."""
    d = self.data
    tension = np.maximum(-self._force[self._t], 0.0)
    k = self._path_index()
    points = d.wrap_xpos.reshape(-1, 3)  # the path points, flat (MuJoCo stores 2 a row)
    p = points[k]
    u_in, u_out = points[k - 1] - p, points[k + 1] - p
    # |u| as np.linalg.norm computes it (the same rounding), without its overhead.
    u_in /= np.maximum(np.sqrt(np.add.reduce(u_in * u_in, axis=1)), 1e-9)[:, None]
    u_out /= np.maximum(np.sqrt(np.add.reduce(u_out * u_out, axis=1)), 1e-9)[:, None]
    u_in += u_out
    u_in *= tension[:, None]
    # Sums and products in a fixed order (no BLAS: its kernels round by memory alignment, and
    # a resumed run must continue bit for bit): one bincount over (guide, axis) bins adds
    # each bin's terms in pair order.
    n = len(self._site)
    bins = (3 * self._g[:, None] + np.arange(3)).ravel()  # (guide, axis) of each term
    force = np.bincount(bins, u_in.ravel(), minlength=3 * n).reshape(n, 3)
    rot = d.xmat[self._body].reshape(-1, 3, 3)
    local = (rot * force[:, :, None]).sum(axis=1)  # Rᵀ F: the bone frame
    target = local * self._compliance[:, None]
    norm = np.sqrt(np.add.reduce(target * target, axis=1))[:, None]
    target *= np.minimum(1.0, self._stop / np.maximum(norm, 1e-12))
    self.shift += RELAXATION * (target - self.shift)
    self.model.site_pos[self._site] = self.built + self.shift


def units_update(self) -> None:
    """Refresh targets, back-driving, the wire law's linearisation, the creep state and the
    tendons' friction (in-place NumPy)."""
    e, k, tmp, rest, length = self._e, self._k, self._tmp, self.rest, self._length
    creep_on = self._creep_on
    c = self._c
    np.subtract(length, rest, out=e)
    if creep_on:
        np.add(self.creep[0], self.creep[1], out=c)
        e -= c  # elastic stretch
    # Torque limit: at the maximum stretch the unit saturates; beyond it the drum is
    # back-driven.
    np.greater_equal(e, self._e_sat, out=self._sat)
    if np.count_nonzero(self._sat):
        np.minimum(e, self._e_max, out=e)
        np.subtract(length, e, out=rest)
        if creep_on:
            rest -= c
        self.saturated_latch |= self._sat
    target = units_tension_mode_target(self) if self._any_tension else self.length_target
    # Motor target, limited so that the lagged motor never exceeds its speed limit.
    ctrl = self._ctrl
    np.subtract(rest, self._reach, out=tmp)
    np.maximum(target, tmp, out=ctrl)
    np.add(rest, self._reach, out=tmp)
    np.minimum(ctrl, tmp, out=ctrl)
    # Linearised law about e0 = max(e, 0); damping only while taut.
    taut = self._taut
    np.greater(e, self._zeros, out=taut)
    np.maximum(e, self._zeros, out=e)
    np.multiply(self._b, e, out=k)
    np.multiply(k, e, out=tmp)  # b e0²
    np.multiply(k, self._twos, out=k)
    np.add(k, self._a, out=k)  # tangent stiffness a + 2 b e0
    np.negative(k, out=self._bias1)
    cdt = self._cdt
    np.multiply(self._c_over_tau, taut, out=cdt)
    np.subtract(k, cdt, out=self._gain)
    np.multiply(cdt, ctrl, out=self._bias0)
    np.add(self._bias0, tmp, out=self._bias0)
    np.multiply(self._neg_c, taut, out=self._bias2)
    if creep_on:
        # Creep over the coming refresh, toward α e0; then T = k (L − p − c) − b e0², i.e. the
        # actuator's force (−T) gains k c. (The damping stays on d(L − p)/dt: the creep rate,
        # α e / τ ≲ 0.3 mm/s right after a step to 300 N, would change it by ≲ 0.1 N.)
        dc = self._dc
        np.multiply(self._alpha, e, out=dc)
        dc -= self.creep
        dc *= self._beta
        self.creep += dc
        np.add(self.creep[0], self.creep[1], out=c)
        np.multiply(k, c, out=tmp)
        self._bias0 += tmp
    if self._capstan_on:
        np.multiply(self._force, self._neg_loss, out=self._frictionloss)
        self._frictionloss += self.friction_base


def units_tension_mode_target(self) -> np.ndarray:
    """Rest lengths that give each tension-mode unit its target tension at the current path."""
    tmp, target = self._tmp, self._target
    a, b, tt = self._a, self._b, self.tension_target
    np.multiply(b, tt, out=tmp)
    tmp *= 4.0
    tmp += a * a
    np.sqrt(tmp, out=tmp)
    tmp += a
    np.divide(2.0 * tt, tmp, out=tmp)
    np.subtract(self._length, tmp, out=tmp)
    if self._creep_on:
        tmp -= self._c
    # Velocity feed-forward: the tension loop winds as fast as the path moves.
    tmp += self._velocity * self.params.lag
    np.copyto(target, self.length_target)
    np.copyto(target, tmp, where=self._is_tension)
    return target
