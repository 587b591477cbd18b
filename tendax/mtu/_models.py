"""What the general muscle-tendon unit asks of a muscle model, for each model tendax has.

A muscle's fiber force along the fiber is written `A f_v(v, a) + P + c v` with the
active part `A = F_max a f_l(l)` (N), the passive part `P(l)` (N) and a fiber damping
`c` (N s/m); `f_v` is the model's force-velocity multiplier in the fiber velocity
`v` (m/s), increasing, with `f_v(0) = 1` (Thelen's depends on the activation `a`
too: its velocity scale is `0.25 + 0.75 a`). The activation has the model's own
dynamics and state: [M12, eqs. 13-14] (two lags, `(n_e, n_a)`) for the Hill muscle,
[DeGroote 2016] (`a`) for DeGroote–Fregly, [T03] (`a`) for Thelen.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..muscle import _degroote as dg
from ..muscle import _hill
from ..muscle import _thelen as th
from ..muscle._activation import activation_rate as hill_activation_rate
from ..muscle._degroote import DeGrooteParams
from ..muscle._params import MuscleParams
from ..muscle._thelen import ThelenParams

MUSCLE_MODELS = (MuscleParams, DeGrooteParams, ThelenParams)
"""The muscle parameter classes the general MTU takes."""


def _kind(muscle) -> str:
    if isinstance(muscle, DeGrooteParams):
        return "degroote"
    if isinstance(muscle, ThelenParams):
        return "thelen"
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
    return jnp.zeros(()) if _kind(muscle) == "hill" else muscle.alpha_opt


def clamp_fiber_length(muscle, l):
    """The fiber length (m) the curves and the pennation see: Thelen's is kept at or
    above OpenSim's minimum fiber length; the others are not clamped."""
    if _kind(muscle) == "thelen":
        return jnp.maximum(l, muscle.minimum_fiber_length())
    return l


def clamp_fiber_velocity(muscle, l, v):
    """Thelen (as OpenSim): a fiber at its minimum length does not shorten (`v = 0`)."""
    if _kind(muscle) == "thelen":
        return jnp.where((l <= muscle.minimum_fiber_length()) & (v <= 0), 0.0, v)
    return v


def force_parts(muscle, a, l):
    """`(A, P, c)`: active (N), passive (N) and damping (N s/m) parts of the fiber force."""
    kind = _kind(muscle)
    if kind == "hill":
        A = muscle.F_max * a * _hill.force_length(muscle, l)
        return A, _hill.passive_force(muscle, l), muscle.eta_m
    ln = l / muscle.l_opt
    if kind == "thelen":
        a = muscle.clamp_activation(a)
        c = jnp.zeros_like(ln)
    else:
        c = muscle.F_max * muscle.beta / (muscle.v_max * muscle.l_opt)
    A = muscle.F_max * a * muscle.active_force_length(ln)
    P = muscle.F_max * muscle.passive_force_length(ln)
    return A, P, c


def _thelen_args(muscle, a):
    return muscle.clamp_activation(a), muscle.A_f, muscle.F_len, muscle.fv_threshold


def force_velocity(muscle, v, a):
    """`f_v(v, a)` (-) at fiber velocity `v` (m/s) and activation `a` (-)."""
    kind = _kind(muscle)
    if kind == "hill":
        return _hill.force_velocity(muscle, v)
    vn = v / (muscle.v_max * muscle.l_opt)
    if kind == "thelen":
        return th.thelen_force_velocity(vn, *_thelen_args(muscle, a))
    return dg.degroote_force_velocity(vn)


def force_velocity_slope(muscle, v, a):
    """`d f_v / d v` (s/m)."""
    kind = _kind(muscle)
    if kind == "hill":
        return _hill.force_velocity_slope(muscle, v)
    scale = muscle.v_max * muscle.l_opt
    if kind == "thelen":
        return th.thelen_force_velocity_slope(v / scale, *_thelen_args(muscle, a)) / scale
    return dg.degroote_force_velocity_slope(v / scale) / scale


def force_velocity_inverse(muscle, f, a):
    """`v` (m/s) with `f_v(v, a) = f`: the velocity of an undamped fiber (DeGroote,
    Thelen; the [M12] muscle always has a damper, `eta_m + eta_t > 0`)."""
    kind = _kind(muscle)
    if kind == "hill":
        return jnp.full_like(jnp.asarray(f, dtype=float), jnp.nan)
    scale = muscle.v_max * muscle.l_opt
    if kind == "thelen":
        return th.thelen_force_velocity_inverse(f, *_thelen_args(muscle, a)) * scale
    return dg.degroote_force_velocity_inverse(f) * scale


def activation_init(muscle):
    """Initial activation state: `a_0` (DeGroote, Thelen) or `(n_e, n_a) = 0` ([M12])."""
    if _kind(muscle) == "hill":
        return jnp.zeros(2)
    return jnp.reshape(jnp.asarray(muscle.a_0, dtype=float), (1,))


def activation_rates(muscle, u, z):
    """Rates of the activation state `z` under excitation `u`."""
    if _kind(muscle) == "hill":
        dn_e, dn_a = hill_activation_rate(muscle, u, z[0], z[1])
        return jnp.stack([dn_e, dn_a])
    return jnp.reshape(muscle.activation_rate(u, z[0]), (1,))


def activation_of(muscle, z):
    """The activation (-) in the state `z` (its last component), as the curves see it:
    Thelen's clipped to `[a_min, 1]` as OpenSim reports it (its state may dip below
    `a_min` under a zero excitation; the curves never see that)."""
    if _kind(muscle) == "thelen":
        return muscle.clamp_activation(z[..., -1])
    return z[..., -1]
