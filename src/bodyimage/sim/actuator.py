"""Muscle units of the actual robot: motor, nonlinear elastic wire, length and tension control.

One muscle unit per muscle (spatial tendon). A motor winds a wire onto its drum; the wire runs
along the muscle's path to the insertion. Let ``L`` be the MuJoCo path length of the tendon (m)
and ``p`` the rest length of the wire that is not wound (m, the motor's state). The wire
stretches by ``e = L − p`` and pulls with the tension of its stiffening elastic law
(:class:`WireLaw`) plus damping on the stretch rate; a slack wire (``e ≤ 0``) pulls nothing and
never pushes. The encoder reports the wound length, i.e. ``p`` up to a constant: the measured
muscle length is ``p + offset``, with ``offset`` set by the calibration of the initial-posture
procedure. The wire's stretch is invisible to the encoder: the first thing a geometric model
gets wrong.

Length control: the motor's position loop drives ``p`` toward the commanded length (minus the
offset) with a first-order lag and a speed limit. Tension control: the driver's tension loop
drives the *sensed* tension toward the target (with a feed-forward of the path's speed); the
sensor's bias therefore shows up in the true tension. Tension limit: the motor's torque limit
caps the wire tension at ``tension_max``; at it the unit is reported saturated and the drum is
back-driven (``p`` grows) as far as the load pulls; the position loop resumes once the load
drops.

Creep and hysteresis: a braided synthetic-fibre wire (UHMWPE) follows a change of load only in
part at once. Each wire carries a creep stretch ``c`` (m) in two components (fast: seconds; slow:
tens of minutes), so that the elastic stretch, which sets the tension, is ``e = L − p − c``. Each
component relaxes toward ``α × e`` with its time constant ``τ`` (a standard linear solid): under a
constant tension the stretch ``L − p`` creeps from ``e`` toward ``(1 + α_fast + α_slow) e``; at a
constant ``L − p`` the tension relaxes; a load–unload cycle traces a loop (hysteresis). The encoder
still sees ``p`` only; the tension sensors see the true tension.

Guide friction (capstan): a wire over guides and pulleys with total wrap ``θ`` and friction
coefficient ``μ`` loses ``T (1 − e^{−μθ})`` between its ends, so each muscle tendon's Coulomb
friction is ``f0 + T (1 − e^{−μθ})``: the constant part ``f0`` (bearing seals, the model's
tendon ``frictionloss`` when the units are built) plus a part that grows with the tension.

Implementation: each unit is a MuJoCo ``general`` actuator (built in ``deform.py``) whose
activation is ``p`` and whose force is the wire law linearised about the current stretch, so
that MuJoCo applies it at every physics step with that step's positions; :meth:`MuscleUnits.update`
refreshes the linearisation, the motor targets, the creep state and the tendons' friction every
few steps. All arrays are per muscle, in tendon order.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from bodyimage.compiled import maximum, minimum
from bodyimage.exceptions import InvalidInputError

#: Tension-control target of the initial-posture procedure: 4 kgf (paper §IV-A), N.
INITIAL_TENSION = 4.0 * 9.80665

LENGTH_MODE = 0
TENSION_MODE = 1


@dataclass(frozen=True)
class WireLaw:
    """Stiffening elastic law of a muscle's wire: ``T(e) = a e + b e²`` for ``e > 0``, else 0.

    Attributes:
        a: linear stiffness at zero stretch, N/m, shape (n,).
        b: quadratic stiffening coefficient, N/m², shape (n,).
        damping: wire and drive damping on the stretch rate, N s/m, shape (n,).
    """

    a: np.ndarray
    b: np.ndarray
    damping: np.ndarray

    @classmethod
    def from_elongations(
        cls,
        e_low: np.ndarray,
        e_high: np.ndarray,
        t_low: float,
        t_high: float,
        damping: np.ndarray,
    ) -> WireLaw:
        """The law through (e_low, t_low) and (e_high, t_high).

        Args:
            e_low: stretch at ``t_low``, m.
            e_high: stretch at ``t_high``, m.
            t_low: low tension, N.
            t_high: high tension, N.
            damping: N s/m.

        Raises:
            InvalidInputError: if the two points do not give a stiffening law with a, b ≥ 0
                (that needs t_low/t_high ≤ e_low/e_high ≤ sqrt(t_low/t_high)).
        """
        e1, e2 = np.asarray(e_low, float), np.asarray(e_high, float)
        den = e1 * e2 * (e2 - e1)
        a = (t_low * e2**2 - t_high * e1**2) / den
        b = (t_high * e1 - t_low * e2) / den
        if np.any(e2 <= e1) or np.any(a < 0) or np.any(b < 0):
            raise InvalidInputError(
                "Wire elongations do not give a stiffening law: need "
                f"{t_low / t_high:.3f} <= e_low/e_high <= {np.sqrt(t_low / t_high):.3f}; got "
                f"ratios in [{np.min(e1 / e2):.3f}, {np.max(e1 / e2):.3f}]."
            )
        return cls(a=a, b=b, damping=np.broadcast_to(np.asarray(damping, float), a.shape).copy())

    def tension(self, stretch: np.ndarray) -> np.ndarray:
        """Static tension (N) at ``stretch`` (m); zero when slack."""
        e = np.maximum(np.asarray(stretch, float), 0.0)
        return self.a * e + self.b * e * e

    def stretch(self, tension: np.ndarray) -> np.ndarray:
        """Stretch (m) at static ``tension`` (N ≥ 0): the inverse of :meth:`tension`."""
        t = np.maximum(np.asarray(tension, float), 0.0)
        return 2.0 * t / (self.a + np.sqrt(self.a * self.a + 4.0 * self.b * t))

    def stiffness(self, stretch: np.ndarray) -> np.ndarray:
        """Tangent stiffness dT/de (N/m) at ``stretch``."""
        e = np.maximum(np.asarray(stretch, float), 0.0)
        return self.a + 2.0 * self.b * e


@dataclass(frozen=True)
class MuscleUnitParams:
    """Properties of the muscle units of one robot.

    Attributes:
        wire: elastic law of each wire.
        lag: time constant of the motor's position loop and of the tension loop, s, (n,).
        max_speed: wire speed limit of the motor, m/s.
        tension_max: tension limit (motor torque limit), N.
        tension_bias: constant error of each tension sensor, N, (n,).
        tension_noise: standard deviation of the tension sensor's noise, N.
        encoder_resolution: quantum of the measured length, m.
        creep_ratio: ``α`` of each wire's creep components, row 0 fast, row 1 slow, (2, n) or
            broadcastable to it, dimensionless: under a constant load each component adds ``α``
            times the elastic stretch. 0 (the default): no creep.
        creep_time: time constants ``τ`` of the components, s, (2, n) or broadcastable; ``inf``
            (the default): no creep.
        capstan: ``μθ`` of each wire's guides and pulleys (friction coefficient times total wrap
            angle, rad), (n,) or scalar: its friction grows by ``T (1 − e^{−μθ})``. 0 (the
            default): a constant friction.
    """

    wire: WireLaw
    lag: np.ndarray
    max_speed: float
    tension_max: float
    tension_bias: np.ndarray
    tension_noise: float
    encoder_resolution: float
    creep_ratio: np.ndarray | float = 0.0
    creep_time: np.ndarray | float = np.inf
    capstan: np.ndarray | float = 0.0


class MuscleUnits:
    """State and update of all muscle units, as MuJoCo actuators of a compiled plant.

    Each unit is a MuJoCo ``general`` actuator on its tendon (see ``deform.py``): its activation
    is the motor's rest length ``p`` (``filterexact`` dynamics with the motor lag: the position
    loop), its control the motor target, and its force the wire's pull, affine in the tendon's
    length and velocity about the current stretch ``e0``:
    ``T = k(e0)·(L − p) − b·e0² + c·(dL/dt − dp/dt)``, i.e. the stiffening law linearised at ``e0``
    plus damping on the stretch rate, clamped to 0..``tension_max`` by the actuator's force range
    (pull only, and the motor's torque limit). MuJoCo applies it at every physics step with the
    positions of that step (and the damping implicitly); :meth:`update` refreshes the
    linearisation, the motor targets, the speed limit and the back-driving every few steps.

    With creep (``params.creep_ratio``) the law acts on the elastic stretch ``L − p − c`` and
    :meth:`update` advances the creep state :attr:`creep` (m, (2, n): fast and slow components)
    by one refresh interval. With capstan friction (``params.capstan``) :meth:`update` sets the
    muscle tendons' ``frictionloss`` in ``model`` to ``f0 + T (1 − e^{−μθ})`` from the current
    tension, ``f0`` being :attr:`friction_base` (the model's tendon friction when the units are
    built; MuJoCo reads the field at every step). Without either, :meth:`update` is the same
    computation as before they existed, bit for bit.

    Args:
        params: the units' properties.
        model: the compiled plant; the muscle actuators are its first ``n`` actuators and the
            muscle tendons its first ``n`` tendons.
        data: its data.
        refresh_steps: physics steps between refreshes.

    Raises:
        InvalidInputError: if the activations are not the first, in order, or the creep
            parameters are negative or too fast for the refresh interval.
    """

    def __init__(
        self,
        params: MuscleUnitParams,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        refresh_steps: int,
    ):
        self.params = params
        n = len(params.lag)
        self.n = n
        dt = model.opt.timestep * refresh_steps
        w = params.wire
        self._a, self._b, self._c = w.a, w.b, w.damping
        self._c_over_tau = w.damping / params.lag
        # Largest |target − p|: over one refresh the lagged motor then moves max_speed × dt on
        # average (its speed decays over the refresh), the motor's speed limit.
        self._reach = params.max_speed * dt / (1.0 - np.exp(-dt / params.lag))
        self._e_max = w.stretch(np.full(n, params.tension_max))
        self._t_max = params.tension_max
        # Views into the model and data (the muscle actuators are 0..n-1, tendons 0..n-1).
        self._gain = model.actuator_gainprm[:n, 0]
        self._bias0 = model.actuator_biasprm[:n, 0]
        self._bias1 = model.actuator_biasprm[:n, 1]
        self._bias2 = model.actuator_biasprm[:n, 2]
        adr = model.actuator_actadr[:n]
        if not np.array_equal(adr, np.arange(n)):
            raise InvalidInputError("Muscle-unit activations must be the first, in order.")
        self.rest = data.act[:n]  # p: unwound rest length, m (the motor's state)
        self._ctrl = data.ctrl[:n]
        self._force = data.actuator_force[:n]
        self._length = data.ten_length[:n]
        self._velocity = data.ten_velocity[:n]
        self.offset = np.zeros(n)  # measured length = rest + offset, m
        self.mode = np.full(n, LENGTH_MODE)
        self.length_target = np.zeros(n)  # motor-coordinate target (rest length), m
        self.tension_target = np.zeros(n)  # true-tension target of the tension loop, N
        self.saturated_latch = np.zeros(n, dtype=bool)
        self._is_tension = np.zeros(n, dtype=bool)
        self._any_tension = False
        self._e = np.zeros(n)
        self._k = np.zeros(n)
        self._tmp = np.zeros(n)
        self._target = np.zeros(n)
        self._taut = np.zeros(n)
        self._sat = np.zeros(n, dtype=bool)
        self._zeros = np.zeros(n)
        self._twos = np.full(n, 2.0)
        self._cdt = np.zeros(n)
        self._neg_c = -w.damping
        # Saturated when the stretch is within 1 µm of the stretch at the tension limit.
        self._e_sat = self._e_max - 1e-6
        self._init_creep(params, n, dt)
        self._init_capstan(params, model, n)

    def _init_creep(self, params: MuscleUnitParams, n: int, dt: float) -> None:
        ratio = np.broadcast_to(np.asarray(params.creep_ratio, float), (2, n)).copy()
        time = np.broadcast_to(np.asarray(params.creep_time, float), (2, n)).copy()
        if np.any(~np.isfinite(ratio)) or np.any(ratio < 0) or np.any(~(time > 0)):
            raise InvalidInputError(
                "Creep ratios must be finite and >= 0 and creep times > 0 (s); got ratios in "
                f"[{ratio.min():g}, {ratio.max():g}], times in [{time.min():g}, {time.max():g}]."
            )
        #: Creep stretch of each wire, m, (2, n): row 0 the fast component, row 1 the slow one.
        #: Part of the state (a checkpoint stores it; set it in place); :meth:`reset` clears it.
        self.creep = np.zeros((2, n))
        self._creep_on = bool(np.any(ratio > 0))
        # Each component relaxes toward α e over a refresh exactly for a constant elastic stretch
        # e: c += (1 − e^{−dt/τ}) (α e − c). The update takes e from the start of the refresh (the
        # components see each other one refresh late), so it stays stable and monotone while
        # (1 − e^{−dt/τ}) (1 + α_fast + α_slow) < 1 for every component; at τ = 2 s, dt = 8 ms the
        # lag changes the relaxation rate by ~3e-4 relative.
        self._beta = np.where(ratio > 0, -np.expm1(-dt / time), 0.0)
        self._alpha = np.where(ratio > 0, ratio, 0.0)
        worst = float(np.max(self._beta * (1.0 + self._alpha.sum(axis=0)))) if n else 0.0
        if worst >= 1.0:
            raise InvalidInputError(
                f"Creep times are too short for the {dt * 1e3:g} ms refresh: "
                f"(1 − e^(−dt/τ)) (1 + Σα) reaches {worst:.3f} (must be < 1)."
            )
        self._c = np.zeros(n)  # total creep, m
        self._dc = np.zeros((2, n))

    def _init_capstan(self, params: MuscleUnitParams, model: mujoco.MjModel, n: int) -> None:
        mu_theta = np.broadcast_to(np.asarray(params.capstan, float), (n,)).copy()
        if np.any(~np.isfinite(mu_theta)) or np.any(mu_theta < 0):
            raise InvalidInputError("Capstan coefficients (μθ) must be finite and >= 0.")
        self._capstan_on = bool(np.any(mu_theta > 0))
        if model.ntendon < n:
            raise InvalidInputError("The muscle tendons must be the model's first tendons.")
        self._frictionloss = model.tendon_frictionloss[:n]  # view: MuJoCo reads it every step
        #: Constant part f0 of each wire's friction (N): the model's tendon friction when the
        #: units were built (bearing seals and preload; set by ``deform._wire_friction``).
        self.friction_base = self._frictionloss.copy()
        # frictionloss = f0 + (1 − e^{−μθ}) T with T = −actuator force.
        self._neg_loss = np.expm1(-mu_theta)  # −(1 − e^{−μθ})

    @property
    def tension(self) -> np.ndarray:
        """Wire tensions now (N): the muscle actuators' pull."""
        return -self._force

    # ------------------------------------------------------------------ commands
    def reset(self) -> None:
        """Put every wire just taut (zero stretch, no creep) at the current path lengths, length
        mode."""
        self.creep[:] = 0.0
        self.rest[:] = self._length
        self.length_target[:] = self._length
        self._ctrl[:] = self._length
        self.set_modes(np.full(self.n, LENGTH_MODE))
        self.update()
        if self._capstan_on:  # just taut: no tension yet, whatever the last step's force was
            self._frictionloss[:] = self.friction_base

    def set_modes(self, modes: np.ndarray) -> None:
        self.mode[:] = modes
        self._is_tension[:] = self.mode == TENSION_MODE
        self._any_tension = bool(self._is_tension.any())

    def command_lengths(self, measured_lengths: np.ndarray) -> None:
        """Length control of every unit toward ``measured_lengths`` (m, encoder coordinates)."""
        self.length_target[:] = measured_lengths - self.offset
        self.set_modes(np.full(self.n, LENGTH_MODE))

    def command_tensions(self, tensions: np.ndarray) -> None:
        """Tension control of every unit toward sensed ``tensions`` (N)."""
        t = np.clip(tensions, 0.0, self._t_max)
        # The loop regulates the sensed tension; the true tension is the target minus the bias.
        self.tension_target[:] = np.maximum(t - self.params.tension_bias, 0.0)
        self.set_modes(np.full(self.n, TENSION_MODE))

    def calibrate(self, measured_lengths: np.ndarray) -> None:
        """Set the encoder offsets so that the current motor state reads ``measured_lengths``."""
        self.offset[:] = measured_lengths - self.rest

    # ------------------------------------------------------------------ refresh
    def update(self) -> None:
        """Refresh targets, back-driving, the wire law's linearisation, the creep state and the
        tendons' friction.

        Compiled (:func:`_refresh_units`): the in-place NumPy formulation it replaced
        (``tests/sim_refresh_reference.py``), operation by operation, bit for bit, its scratch
        arrays included."""
        _refresh_units(
            self._length, self.rest, self.creep, self._creep_on, self._c, self._e, self._e_sat,
            self._e_max, self._sat, self.saturated_latch, self._any_tension, self._is_tension,
            self.tension_target, self.length_target, self._target, self._velocity,
            self.params.lag, self._tmp, self._reach, self._ctrl, self._taut, self._a, self._b,
            self._k, self._c_over_tau, self._cdt, self._neg_c, self._gain, self._bias0,
            self._bias1, self._bias2, self._alpha, self._beta, self._dc, self._capstan_on,
            self._force, self._neg_loss, self._frictionloss, self.friction_base,
        )  # fmt: skip

    # ------------------------------------------------------------------ sensing
    def measured_lengths(self) -> np.ndarray:
        """Encoder lengths (m): rest length plus offset, quantised to the encoder resolution."""
        q = self.params.encoder_resolution
        raw = self.rest + self.offset
        return np.round(raw / q) * q if q > 0 else raw.copy()

    def sensed_tensions(self, rng: np.random.Generator) -> np.ndarray:
        """Tension-sensor readings (N): true tension plus bias plus noise."""
        noise = self.params.tension_noise
        t = self.tension + self.params.tension_bias
        if noise > 0:
            t = t + rng.normal(0.0, noise, self.n)
        return t


@numba.njit(cache=True, nogil=True)
def _refresh_units(
    length, rest, creep, creep_on, c, e, e_sat, e_max, sat, latch, any_tension, is_tension,
    tension_target, length_target, target, velocity, lag, tmp, reach, ctrl, taut, a, b, k,
    c_over_tau, cdt, neg_c, gain, bias0, bias1, bias2, alpha, beta, dc, capstan_on, force,
    neg_loss, frictionloss, friction_base,
):  # fmt: skip
    """:meth:`MuscleUnits.update` on its arrays (views into MuJoCo's where they are MuJoCo's).

    Element by element in the order of the NumPy passes it replaced; where a pass depends on
    all elements (back-driving when any unit saturates) the passes stay separate."""
    n = length.shape[0]
    any_sat = False
    for i in range(n):
        e[i] = length[i] - rest[i]
        if creep_on:
            c[i] = creep[0, i] + creep[1, i]
            e[i] = e[i] - c[i]  # elastic stretch
        # Torque limit: at the maximum stretch the unit saturates; beyond it the drum is
        # back-driven.
        sat[i] = e[i] >= e_sat[i]
        any_sat = any_sat or sat[i]
    if any_sat:
        for i in range(n):
            e[i] = minimum(e[i], e_max[i])
            rest[i] = length[i] - e[i]
            if creep_on:
                rest[i] = rest[i] - c[i]
            latch[i] = latch[i] or sat[i]
    goal = length_target
    if any_tension:
        # Rest lengths that give each tension-mode unit its target tension at the current path.
        for i in range(n):
            v = b[i] * tension_target[i]
            v = v * 4.0
            v = v + a[i] * a[i]
            v = np.sqrt(v)
            v = v + a[i]
            v = (2.0 * tension_target[i]) / v
            v = length[i] - v
            if creep_on:
                v = v - c[i]
            v = v + velocity[i] * lag[i]  # velocity feed-forward
            tmp[i] = v
            target[i] = v if is_tension[i] else length_target[i]
        goal = target
    for i in range(n):
        # Motor target, limited so that the lagged motor never exceeds its speed limit.
        tmp[i] = rest[i] - reach[i]
        ctrl[i] = maximum(goal[i], tmp[i])
        tmp[i] = rest[i] + reach[i]
        ctrl[i] = minimum(ctrl[i], tmp[i])
        # Linearised law about e0 = max(e, 0); damping only while taut.
        taut[i] = 1.0 if e[i] > 0.0 else 0.0
        e[i] = maximum(e[i], 0.0)
        k[i] = b[i] * e[i]
        tmp[i] = k[i] * e[i]  # b e0²
        k[i] = k[i] * 2.0
        k[i] = k[i] + a[i]  # tangent stiffness a + 2 b e0
        bias1[i] = -k[i]
        cdt[i] = c_over_tau[i] * taut[i]
        gain[i] = k[i] - cdt[i]
        bias0[i] = cdt[i] * ctrl[i]
        bias0[i] = bias0[i] + tmp[i]
        bias2[i] = neg_c[i] * taut[i]
    if creep_on:
        # Creep over the coming refresh, toward α e0; then T = k (L − p − c) − b e0², i.e. the
        # actuator's force (−T) gains k c.
        for i in range(n):
            for r in range(2):
                dc[r, i] = alpha[r, i] * e[i]
                dc[r, i] = dc[r, i] - creep[r, i]
                dc[r, i] = dc[r, i] * beta[r, i]
                creep[r, i] = creep[r, i] + dc[r, i]
            c[i] = creep[0, i] + creep[1, i]
            tmp[i] = k[i] * c[i]
            bias0[i] = bias0[i] + tmp[i]
    if capstan_on:
        for i in range(n):
            frictionloss[i] = force[i] * neg_loss[i]
            frictionloss[i] = frictionloss[i] + friction_base[i]
