"""What a muscle model gives the muscle-tendon unit: `AbstractMuscle`.

Every muscle of tendax (the [M12] Hill muscle `MuscleParams`, DeGroote–Fregly's
`DeGrooteParams`, Thelen's `ThelenParams`) is a final subclass that implements these
methods; the muscle-tendon unit (`tendax.mtu.simulate_contraction`) calls nothing else.
They are the parts of OpenSim's `Muscle` interface a prescribed-length contraction
needs: the curves, the activation dynamics, the fiber force and its clamps.

The fiber force along the fiber is written [DeGroote 2016, Supplementary; M12, eq. 15]

    F_M = A f_v(v, a) + P(l) + c v,    A = F_max a f_l(l)

with the active part `A` (N), the passive part `P` (N), the fiber damping `c` (N s/m)
and the force-velocity multiplier `f_v`, increasing in the fiber velocity `v` (m/s) with
`f_v(0, a) = 1` (Thelen's depends on `a` too). `fiber_force` evaluates it from these
parts, so the force the OpenSim cross-checks test is the one the solver integrates.
"""

from __future__ import annotations

import abc

import jax.numpy as jnp

from .._internal._params import Params


class AbstractMuscle(Params):
    """A muscle model of the muscle-tendon unit (abstract: implement every method).

    Subclasses are parameter Modules (`param` fields with units) and final.
    """

    @abc.abstractmethod
    def optimal_fiber_length(self):
        """`l_opt` (m), where the active force-length curve peaks."""

    def pennation_at_optimal(self):
        """Pennation angle at `l_opt` (rad); 0 for a parallel-fibered muscle."""
        return jnp.zeros(())

    def clamp_fiber_length(self, l):
        """The fiber length (m) the curves and the pennation see (default: `l`)."""
        return l

    def clamp_fiber_velocity(self, l, v):
        """The fiber velocity (m/s) at the clamped length (default: `v`)."""
        del l
        return v

    @abc.abstractmethod
    def fiber_force_parts(self, a, l):
        """`(A, P, c)` at activation `a` (-) and fiber length `l` (m): the active force
        `F_max a f_l(l)` (N), the passive force (N), the fiber damping (N s/m)."""

    @abc.abstractmethod
    def force_velocity_multiplier(self, v, a):
        """`f_v(v, a)` (-) at fiber velocity `v` (m/s): increasing, `f_v(0, a) = 1`."""

    @abc.abstractmethod
    def force_velocity_multiplier_slope(self, v, a):
        """`d f_v / d v` (s/m)."""

    def undamped_fiber_velocity(self, f, a):
        """`v` (m/s) with `f_v(v, a) = f`: the closed-form velocity of an undamped fiber
        in an undamped tendon; NaN where a model has none (then `c > 0` is required)."""
        del a
        return jnp.full_like(jnp.asarray(f, dtype=float), jnp.nan)

    @abc.abstractmethod
    def initial_activation_state(self):
        """The activation state at `t = 0`, a 1-D array (its last entry the activation)."""

    @abc.abstractmethod
    def activation_state_rate(self, u, z):
        """Rates (1/s) of the activation state `z` under the excitation `u` (-)."""

    def activation(self, z):
        """The activation (-) the curves see in the state `z` (its last entry)."""
        return z[..., -1]

    def check_constant_excitation(self, excitation: float, t1, tendon_damping) -> None:
        """Raise `ValueError` where this muscle cannot be simulated under the constant
        excitation `excitation` (-) up to `t1` (s) in series with a tendon of damping
        `tendon_damping` (N s/m), before any solve (default: every excitation can)."""
        del excitation, t1, tendon_damping

    def fiber_force(self, a, l, v):
        """Fiber force `A f_v(v, a) + P + c v` (N) along the fiber at activation `a` (-),
        length `l` (m) and velocity `v` (m/s), from `fiber_force_parts`."""
        A, P, c = self.fiber_force_parts(a, l)
        return A * self.force_velocity_multiplier(v, a) + P + c * v


class AbstractFixedWidthMuscle(AbstractMuscle):
    """A muscle with OpenSim's fixed-width pennation and a minimum fiber length
    (`MuscleFixedWidthPennationModel`: Thelen 2003, Millard 2012; abstract).

    The fiber is clamped at `minimum_fiber_length()`, the larger of the active curve's
    floor and the length at the maximum pennation angle, where it may not shorten.
    """

    @abc.abstractmethod
    def minimum_fiber_length(self):
        """The shortest fiber (m) the model allows."""

    def clamp_fiber_length(self, l):
        """`max(l, minimum_fiber_length())` (m), as OpenSim."""
        return jnp.maximum(l, self.minimum_fiber_length())

    def clamp_fiber_velocity(self, l, v):
        """As OpenSim: a fiber at its minimum length does not shorten (`v = 0`)."""
        return jnp.where((l <= self.minimum_fiber_length()) & (v <= 0), 0.0, v)
