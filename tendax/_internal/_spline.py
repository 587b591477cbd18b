"""Interpolants shared across the models: the natural cubic spline of sampled data
(sampled MTU lengths, `tendax.mtu.SplineLength`, and sampled excitations,
`tendax.muscle.Samples(hold="spline")`, as OpenSim's degree-3 GCVSpline with zero error
variance) and the cubic Hermite interpolant of tabulated laws with exact node slopes
(`tendax.tendon.TendonTable`, the damaged tendon's tables)."""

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


def cubic_hermite(values, slopes, end, x):
    """C1 cubic Hermite interpolant of node `values` and `slopes` on `n` equispaced nodes
    of `[0, end]`, at `x`: the node value at 0 below 0, linear with the last slope
    beyond `end` (error `O(h^4)` with exact slopes)."""
    n = values.shape[-1]
    h = end / (n - 1)
    e = jnp.clip(x, 0.0, end)
    i = jnp.clip(jnp.floor(e / h), 0, n - 2).astype(int)
    t = e / h - i
    p0, p1 = values[i], values[i + 1]
    m0, m1 = slopes[i] * h, slopes[i + 1] * h
    inside = ((2 * t - 3) * t**2 + 1) * p0 + ((t - 2) * t + 1) * t * m0
    inside = inside + (3 - 2 * t) * t**2 * p1 + (t - 1) * t**2 * m1
    beyond = values[-1] + slopes[-1] * (x - end)
    return jnp.where(x > end, beyond, inside)
