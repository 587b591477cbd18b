"""What the general muscle-tendon unit asks of a muscle model, for each model tendax has.

A muscle's fiber force along the fiber is written `A f_v(v) + P + c v` with the
active part `A = F_max a f_l(l)` (N), the passive part `P(l)` (N) and a fiber damping
`c` (N s/m); `f_v` is the model's force-velocity multiplier in the fiber velocity
`v` (m/s), increasing, with `f_v(0) = 1`. The activation has the model's own
dynamics and state: [M12, eqs. 13-14] (two lags, `(n_e, n_a)`) for the Hill muscle,
[DeGroote 2016, eqs. 1-2] (`a`) for DeGroote–Fregly.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..muscle import _degroote as dg
from ..muscle import _hill
from ..muscle._activation import activation_rate as hill_activation_rate
from ..muscle._degroote import DeGrooteParams
from ..muscle._params import MuscleParams

MUSCLE_MODELS = (MuscleParams, DeGrooteParams)
"""The muscle parameter classes the general MTU takes."""


def _kind(muscle) -> str:
    if isinstance(muscle, DeGrooteParams):
        return "degroote"
    if isinstance(muscle, MuscleParams):
        return "hill"
    raise TypeError(
        "muscle must be one of " + ", ".join(c.__name__ for c in MUSCLE_MODELS)
        + f"; got {type(muscle).__name__}."
    )


def optimal_length(muscle):
    """`l_opt` (m)."""
    return muscle.l_opt


def pennation_at_optimal(muscle):
    """Pennation angle at `l_opt` (rad); the [M12] muscle is parallel-fibered (0)."""
    return muscle.alpha_opt if _kind(muscle) == "degroote" else jnp.zeros(())


def force_parts(muscle, a, l):
    """`(A, P, c)`: active (N), passive (N) and damping (N s/m) parts of the fiber force."""
    if _kind(muscle) == "degroote":
        ln = l / muscle.l_opt
        A = muscle.F_max * a * muscle.active_force_length(ln)
        P = muscle.F_max * muscle.passive_force_length(ln)
        c = muscle.F_max * muscle.beta / (muscle.v_max * muscle.l_opt)
        return A, P, c
    A = muscle.F_max * a * _hill.force_length(muscle, l)
    return A, _hill.passive_force(muscle, l), muscle.eta_m


def force_velocity(muscle, v):
    """`f_v(v)` (-) at fiber velocity `v` (m/s)."""
    if _kind(muscle) == "degroote":
        return dg.degroote_force_velocity(v / (muscle.v_max * muscle.l_opt))
    return _hill.force_velocity(muscle, v)


def force_velocity_slope(muscle, v):
    """`d f_v / d v` (s/m)."""
    if _kind(muscle) == "degroote":
        scale = muscle.v_max * muscle.l_opt
        return dg.degroote_force_velocity_slope(v / scale) / scale
    return _hill.force_velocity_slope(muscle, v)


def force_velocity_inverse(muscle, f):
    """`v` (m/s) with `f_v(v) = f`: the velocity of an undamped fiber (DeGroote only;
    the [M12] muscle always has a damper, `eta_m + eta_t > 0`)."""
    if _kind(muscle) == "degroote":
        return dg.degroote_force_velocity_inverse(f) * muscle.v_max * muscle.l_opt
    return jnp.full_like(jnp.asarray(f, dtype=float), jnp.nan)


def activation_init(muscle):
    """Initial activation state: `a_0` (DeGroote) or `(n_e, n_a) = 0` ([M12] from rest)."""
    if _kind(muscle) == "degroote":
        return jnp.reshape(jnp.asarray(muscle.a_0, dtype=float), (1,))
    return jnp.zeros(2)


def activation_rates(muscle, u, z):
    """Rates of the activation state `z` under excitation `u`."""
    if _kind(muscle) == "degroote":
        return jnp.reshape(muscle.activation_rate(u, z[0]), (1,))
    dn_e, dn_a = hill_activation_rate(muscle, u, z[0], z[1])
    return jnp.stack([dn_e, dn_a])


def activation_of(muscle, z):
    """The activation (-) in the state `z` (its last component)."""
    del muscle
    return z[..., -1]
