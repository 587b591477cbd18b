"""The natural cubic spline of sampled data, shared by sampled MTU lengths
(`tendax.mtu.SplineLength`) and sampled excitations (`tendax.muscle.Samples(hold="spline")`),
as OpenSim's degree-3 GCVSpline with zero error variance."""

from __future__ import annotations

import jax
import jax.numpy as jnp


@jax.jit
def natural_spline(t, y):
    """Coefficients `(b, c, d)`, shape `(3, N - 1)`, of the natural cubic spline
    through `(t, y)`: the second derivatives `M` solve the tridiagonal system
    `h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (slope_i - slope_{i-1})`
    with `M_0 = M_N = 0` (differentiable: `jax.lax.linalg.tridiagonal_solve`; jitted, so
    an eager construction compiles once per `N`)."""
    h = jnp.diff(t)
    slope = jnp.diff(y) / h
    rhs = 6.0 * jnp.diff(slope)
    diag = 2.0 * (h[:-1] + h[1:])
    lower = jnp.concatenate([jnp.zeros(1), h[1:-1]])
    upper = jnp.concatenate([h[1:-1], jnp.zeros(1)])
    inner = jax.lax.linalg.tridiagonal_solve(lower, diag, upper, rhs[:, None])[:, 0]
    M = jnp.concatenate([jnp.zeros(1), inner, jnp.zeros(1)])
    b = slope - h * (2.0 * M[:-1] + M[1:]) / 6.0
    c = 0.5 * M[:-1]
    d = (M[1:] - M[:-1]) / (6.0 * h)
    return jnp.stack([b, c, d])
