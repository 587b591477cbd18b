"""The damaged [M12] tendon as a tendon law of the muscle-tendon unit, its damage a state.

The damaged multiscale law of `tendax.tendon.damage_curve` (`tendax/tendon/_damage.py`):
at tissue strain `eps = l_T / x_o - 1`, with the largest strain reached so far
`eps_max` (the history state),

    F_T = A_t [V_f S(eps_c(m)) sigma_f(eps) + (1 - V_f) E_m eps] + eta_t v_T,
    m = max(eps, eps_max),      S = 1 - D,      D = failure.broken(eps_c)

with `sigma_f(eps)` the stress of an intact fibril and `eps_c(eps)` the collagen
strain, the failure variable. The contraction integrates the state with

    d eps_max / dt = max(eps - eps_max, 0) / tau      (tau = RELAXATION_TIME, 1e-5 s)

a fast relaxation onto the running maximum (a lag `tau eps'` while loading, none once
the strain falls: the state stops at the peak to `O(tau^2 eps'')`). The force takes
`max(eps, eps_max)`, the running maximum including the present strain, so the lag
never shows in it. The exact rate `where(eps >= eps_max, max(eps', 0), 0)` is a
discontinuous right-hand side: measured, it triples the implicit solver's steps (812
against 256 for an eccentric stretch) for the same damage to 3 digits. `D` depends on
`eps_max` only: it never decreases, and unloading or reloading below `eps_max` adds
none. `eps_max` is a field: the next contraction of a damaged unit starts from the last
one's (`DamagedCollagenTendon.after`).

`prepare()` tabulates `sigma_f` and `eps_c` once (one `tendax.tendon.stress_strain`
solve, cubic Hermite with the exact slopes `E_f` and `d eps_c / d eps`, the nodes of
the `CollagenTendon`'s force table), as the vector field evaluates them at every step.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike

from .._internal._batching import floats_as_arrays
from .._internal._errors import checked_jit
from .._internal._params import param
from .._internal._spline import cubic_hermite
from ..tendon import AbstractFibrilFailure, TendonParams, YieldingFailure, stress_strain
from ..tendon._damage import _collagen_strain_rate
from ._tendons import EPS_TABLE_MAX, N_TABLE, AbstractTendonLaw


class _Hermite(eqx.Module):
    """Cubic Hermite interpolant on `n` equispaced nodes of `[0, end]`: its node value
    at 0 below 0, linear with the last slope beyond `end`."""

    end: Array
    values: Array
    slopes: Array

    def __call__(self, eps):
        return cubic_hermite(self.values, self.slopes, self.end, eps)


@checked_jit
def _tables_jit(params, n, adjoint, *, throw):
    eps = EPS_TABLE_MAX * jnp.linspace(0.0, 1.0, n)
    ss = stress_strain(params, eps, adjoint=adjoint, throw=throw)
    rate_c = _collagen_strain_rate(eps, ss, params)
    end = jnp.asarray(EPS_TABLE_MAX)
    return _Hermite(end, ss.sigma_f, ss.E_f), _Hermite(end, ss.collagen_strain, rate_c)


def _initial(eps, eps_max):
    return jnp.reshape(jnp.maximum(eps_max, jnp.maximum(eps, 0.0)), (1,))


RELAXATION_TIME = 1e-5
"""Time (s) in which the state `eps_max` catches up with a larger strain (below)."""


def _rate(eps, state):
    """`d eps_max / dt`: a fast relaxation toward a strain above the state. The exact
    switch (`where(eps >= eps_max, max(eps', 0), 0)`) is a discontinuous right-hand side
    whose chatter at `eps = eps_max` costs the implicit solver rejected steps; the
    relaxation keeps the state on the running maximum (the force takes `max(eps,
    eps_max)`, so the small lag of the state never shows in it)."""
    return jnp.reshape(jnp.maximum(eps - state[0], 0.0) / RELAXATION_TIME, (1,))


class DamagedCollagenTendon(AbstractTendonLaw):
    """The damaged [M12] tendon: fibrils that break, with the largest strain so far as
    the tendon state of the muscle-tendon unit (module docstring).

    `F_T = A_t [V_f (1 - D) sigma_f(eps) + (1 - V_f) E_m eps] + eta_t v_T`,
    `D = failure.broken(eps_c(max(eps, eps_max)))` (`tendax.tendon.damage_curve`); the
    slack length is `x_o`, the force does not depend on the muscle's `F_max`. Failure
    strains far beyond those reached give the `CollagenTendon` (multiscale).

    The force is not monotone in `l_T` (it falls past the ultimate strain), so the
    equilibrium start looks for its fiber length only up to the peak force
    (`longest_rising_length`), never on the ruptured branch.
    """

    params: TendonParams
    """The tendon (`x_o`, `A_t`, `eta_t` and the law's fields)."""
    failure: AbstractFibrilFailure
    """Brittle fibril failure strains (`WeibullFailure`, `GaussianFailure`)."""
    eps_max: ArrayLike = param(0.0, unit="-", domain="nonnegative", typical=(1e-4, 0.3))
    """Largest tissue strain reached before this contraction (-): 0 for a virgin tendon;
    the last one's final value (`after`) for the next contraction of a damaged unit."""

    def __check_init__(self):
        if not isinstance(self.params, TendonParams):
            raise TypeError(f"DamagedCollagenTendon.params must be a tendax.TendonParams, "
                            f"got {type(self.params).__name__}.")
        if not isinstance(self.failure, AbstractFibrilFailure):
            raise TypeError("DamagedCollagenTendon.failure must be a fibril failure "
                            "distribution (WeibullFailure, GaussianFailure), got "
                            f"{type(self.failure).__name__}.")
        if isinstance(self.failure, YieldingFailure):
            raise ValueError("DamagedCollagenTendon takes brittle fibrils only "
                             "(WeibullFailure, GaussianFailure): a YieldingFailure's yielded "
                             "fibrils unload along paths the [M12] law does not carry; pass "
                             "its .rupture.")

    def slack_length(self):
        return self.params.x_o

    def damping(self):
        return self.params.eta_t

    def prepare(self, *, adjoint="reverse", throw=True):
        """The `TabulatedDamagedTendon` of this law (one `stress_strain` solve)."""
        p = floats_as_arrays(self.params)
        sigma_f, eps_c = _tables_jit(p, N_TABLE, adjoint, throw=throw)
        return TabulatedDamagedTendon(sigma_f, eps_c, self.failure, p.V_f, p.E_m, p.A_t,
                                      p.x_o, p.eta_t, jnp.asarray(self.eps_max, dtype=float))

    def elastic_force(self, l_T, F_max):
        """Elastic force (N) at length `l_T` (m) and this `eps_max`, through `prepare()`
        (one table solve per call: prepare once to evaluate it often)."""
        return self.prepare().elastic_force(l_T, F_max)

    def stiffness(self, l_T, F_max):
        """`d elastic_force / d l_T` (N/m), through `prepare()`."""
        return self.prepare().stiffness(l_T, F_max)

    def initial_state(self, l_T):
        """`(eps_max,)`: the largest strain so far, `max(eps_max, eps(l_T), 0)` (-)."""
        return _initial(l_T / self.params.x_o - 1.0, self.eps_max)

    def state_rate(self, l_T, v_T, state):
        """`d eps_max / dt` (1/s): `max(eps - eps_max, 0) / RELAXATION_TIME`."""
        del v_T  # the relaxation needs the strain only
        return _rate(l_T / self.params.x_o - 1.0, state)

    def at_state(self, state):
        """The same tendon with `eps_max = state[0]`."""
        return DamagedCollagenTendon(self.params, self.failure, state[0])

    def after(self, result) -> DamagedCollagenTendon:
        """The tendon as a `ContractionResult` leaves it: `eps_max` its final one (the
        last state entry at the last save time), for the next contraction."""
        return DamagedCollagenTendon(self.params, self.failure, result.state[..., -1, -1])

    def damage(self, eps_max: ArrayLike | None = None):
        """Damage `D` (-), the fraction of fibrils broken, at largest strains `eps_max`
        (-, any shape; default this tendon's): `failure.broken(eps_c(eps_max))`, by one
        `tendax.tendon.stress_strain` solve (not the table). `damage(res.state[..., -1])`
        is `D(t)` along a contraction `res` of this tendon."""
        e = self.eps_max if eps_max is None else eps_max
        return self.failure.broken(stress_strain(self.params, e).collagen_strain)


class TabulatedDamagedTendon(AbstractTendonLaw):
    """A `DamagedCollagenTendon` with its tables built (what the vector field evaluates)."""

    sigma_f: _Hermite
    """Stress of an intact fibril (Pa) against the tissue strain."""
    collagen_strain: _Hermite
    """Collagen strain `eps_c` (-) against the tissue strain."""
    failure: AbstractFibrilFailure
    V_f: ArrayLike
    E_m: ArrayLike
    A_t: ArrayLike
    x_o: ArrayLike
    eta_t: ArrayLike
    eps_max: Array
    """The largest strain so far (-), the tendon state."""

    def slack_length(self):
        return self.x_o

    def damping(self):
        return self.eta_t

    def surviving(self, eps):
        """`S = 1 - D` (-) at strain `eps` with this history: `S(eps_c(max(eps, eps_max)))`."""
        return self.failure.surviving(self.collagen_strain(jnp.maximum(eps, self.eps_max)))

    def elastic_force(self, l_T, F_max):
        del F_max
        eps = l_T / self.x_o - 1.0
        sigma = self.V_f * self.surviving(eps) * self.sigma_f(eps) + (1 - self.V_f) * self.E_m * eps
        return self.A_t * sigma

    def stiffness(self, l_T, F_max):
        l_T = jnp.asarray(l_T, dtype=float)
        return jax.jvp(lambda x: self.elastic_force(x, F_max), (l_T,), (jnp.ones_like(l_T),))[1]

    def initial_state(self, l_T):
        return _initial(l_T / self.x_o - 1.0, self.eps_max)

    def state_rate(self, l_T, v_T, state):
        del v_T
        return _rate(l_T / self.x_o - 1.0, state)

    def at_state(self, state):
        return eqx.tree_at(lambda t: t.eps_max, self, state[0])

    def longest_rising_length(self):
        """The length of the peak force on the loading path from this state (m), on the
        table's nodes: beyond it the fibrils break faster than the rest stiffen."""
        eps = self.sigma_f.end * jnp.linspace(0.0, 1.0, self.sigma_f.values.shape[-1])
        force = self.elastic_force(self.x_o * (1 + eps), None)
        return jnp.minimum(self.x_o * (1 + eps[jnp.argmax(force)]), 2 * self.x_o)
