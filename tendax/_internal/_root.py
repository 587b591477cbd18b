"""A Newton iteration kept inside a sign bracket, for a scalar increasing residual.

Used by the muscle-tendon unit's fiber-velocity solve (`tendax.mtu.fiber_velocity_root`):
`e(v) = A f_v(v) + G + c v = 0` with `e` increasing in `v`. Only the primal iteration
lives here; the caller differentiates its root by the implicit-function theorem (a
`jax.custom_jvp`), never through the loop.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def bracketed_newton(residual, slope, lo, hi, v0, *, tol, max_iter):
    """Root of an increasing `residual(v)` in `[lo, hi]` (elementwise arrays or scalars).

    Each step is Newton's `v - e/e'`; a step that leaves the current sign bracket
    (or is not finite) is replaced by bisection, and the bracket shrinks to the
    last points of each sign. Stops when a step is below `tol` or after `max_iter`.

    **Arguments:** `residual`, `slope`: `v -> e(v)`, `v -> e'(v)`; `lo`, `hi`: a
    bracket (`e(lo) <= 0 <= e(hi)`); `v0`: start, in the bracket; `tol`: step
    tolerance (same units as `v`); `max_iter`: iteration cap.

    **Returns:** the root `v`.
    """

    def cond(state):
        _, _, _, dv, it = state
        return (jnp.abs(dv) > tol) & (it < max_iter)

    def body(state):
        v, lo, hi, _, it = state
        e = residual(v)
        lo = jnp.where(e < 0, v, lo)
        hi = jnp.where(e > 0, v, hi)
        new = v - e / slope(v)
        new = jnp.where((new < lo) | (new > hi) | ~jnp.isfinite(new), 0.5 * (lo + hi), new)
        new = jnp.where(e == 0, v, new)
        return new, lo, hi, new - v, it + 1

    init = (v0, lo, hi, jnp.full_like(hi, jnp.inf), 0)
    return jax.lax.while_loop(cond, body, init)[0]
