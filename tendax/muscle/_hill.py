"""Hill-type muscle: parameters and the pure force functions [M12 §3.2].

Maceri, Marino & Vairo (2012), described in `docs/muscle.md`. The muscle
is a contractile element CE in parallel with a passive spring PM and a linear
damper DM; the contractile force is `F_c = F_max n_a(t) f_l(l) f_v(l')`
[M12, eq. 12]. Every function here is pure and elementwise, so it broadcasts over
arrays of lengths, velocities and batched parameters.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax.numpy as jnp

if TYPE_CHECKING:  # _params imports this module for the muscle's methods
    from ._params import MuscleParams


def force_length(params: MuscleParams, l):
    """Force-length shape `f_l(l) = exp(-((l - l_opt)/(l_opt C_sh))^2)` [M12, eq. 17].

    **Arguments:**

    - `params`: a `MuscleParams`.
    - `l`: muscle length (m), any shape.

    **Returns:** `f_l` (-), in `(0, 1]`, equal to 1 at `l = l_opt`.
    """
    s = (l - params.l_opt) / (params.l_opt * params.C_sh)
    return jnp.exp(-(s**2))


def force_velocity(params: MuscleParams, v):
    """Force-velocity shape `f_v(v)` [M12, eq. 18].

        f_v = 0                                   v <= v_m
            = C_s (v_m - v) / (C_s v_m + v)       v_m < v < 0   (shortening)
            = (C_m v - C_l v_m) / (v - C_l v_m)   v >= 0        (lengthening)

    Continuous and non-decreasing: `f_v(v_m) = 0`, `f_v(0) = 1`, `f_v -> C_m` for
    fast lengthening; its slope jumps at `v_m` and at 0. Each branch is evaluated
    on a clipped argument so that no branch produces a NaN (which `jnp.where`
    would otherwise leak into gradients).

    **Arguments:**

    - `params`: a `MuscleParams`.
    - `v`: muscle velocity `l'` (m/s), negative when shortening; any shape.

    **Returns:** `f_v` (-).
    """
    v_m, C_s, C_l, C_m = params.v_m, params.C_s, params.C_l, params.C_m
    v = jnp.asarray(v, dtype=float)
    vs = jnp.clip(v, v_m, 0.0)
    short = C_s * (v_m - vs) / (C_s * v_m + vs)
    vl = jnp.maximum(v, 0.0)
    lengthen = (C_m * vl - C_l * v_m) / (vl - C_l * v_m)
    return jnp.where(v >= 0, lengthen, jnp.where(v > v_m, short, 0.0))


def force_velocity_slope(params: MuscleParams, v):
    """`d f_v / d v` (s/m) of [M12, eq. 18], one-sided (right) at the kinks.

    Used by the Newton iteration for the fiber velocity; 0 for `v <= v_m`.
    """
    v_m, C_s, C_l, C_m = params.v_m, params.C_s, params.C_l, params.C_m
    v = jnp.asarray(v, dtype=float)
    vs = jnp.clip(v, v_m, 0.0)
    short = -C_s * v_m * (1 + C_s) / (C_s * v_m + vs) ** 2
    vl = jnp.maximum(v, 0.0)
    lengthen = C_l * v_m * (1 - C_m) / (vl - C_l * v_m) ** 2
    return jnp.where(v >= 0, lengthen, jnp.where(v > v_m, short, 0.0))


def passive_force(params: MuscleParams, l):
    """Passive muscle force `F_km(l)` (N) [M12, eq. 16].

        F_km = 0                                                     l < l_o
             = F_max (exp(C_pe/C_pm (l - l_o)/l_o) - 1) / (exp(C_pe) - 1)   l >= l_o

    so `F_km(l_o (1 + C_pm)) = F_max`. Continuous at `l_o` (slope jumps there).

    **Arguments:**

    - `params`: a `MuscleParams`.
    - `l`: muscle length (m), any shape.

    **Returns:** `F_km` (N).
    """
    strain = jnp.maximum((jnp.asarray(l, dtype=float) - params.l_o) / params.l_o, 0.0)
    return params.F_max * jnp.expm1(params.C_pe / params.C_pm * strain) / jnp.expm1(
        params.C_pe
    )


def damper_force(params: MuscleParams, v):
    """Force of the linear parallel damper DM, `F_eta_m = eta_m v` (N) [M12 §3.2]."""
    return params.eta_m * v


def contractile_force(params: MuscleParams, n_a, l, v):
    """Contractile force `F_c = F_max n_a f_l(l) f_v(v)` (N) [M12, eq. 12].

    **Arguments:**

    - `params`: a `MuscleParams`.
    - `n_a`: activation (-), in `[0, 1]`.
    - `l`: muscle length (m); `v`: muscle velocity (m/s).

    **Returns:** `F_c` (N).
    """
    return params.F_max * n_a * force_length(params, l) * force_velocity(params, v)


def muscle_force(params: MuscleParams, n_a, l, v):
    """Muscle force `F = F_c + F_km + F_eta_m` (N), inertia neglected [M12, eq. 15]."""
    return (
        contractile_force(params, n_a, l, v)
        + passive_force(params, l)
        + damper_force(params, v)
    )
