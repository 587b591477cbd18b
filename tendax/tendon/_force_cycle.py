"""A force-controlled load cycle of the damaged tendon (`damage_force_cycle`).

Under a prescribed force the strain follows from the damaged law of
`tendax.tendon._damage` (quasi-static: a slow ramp, the dashpot `eta_t` left out). With
`F_max(t) = max_{t' <= t} max(F(t'), 0)` the largest force so far, the history state
follows from it: below the peak (ultimate) force the virgin force

    g(eps) = A_t [V_f S(eps_c(eps)) sigma_f(eps) + (1 - V_f) E_m eps]

rises with the strain, so the largest strain so far is `eps_max = g^-1(F_max)` on its
rising branch, and the damage `D(eps_c(eps_max))` follows `F_max`: it never decreases,
and unloading or reloading below `F_max` adds none. The strain at a force `F` is then the
root of the elastic branch of that damage,

    A_t [V_f S(eps_c(eps_max)) sigma_f(eps) + (1 - V_f) E_m eps] = F,   0 <= eps <= eps_max

(increasing in `eps`; compression: the matrix alone). A force above the peak of `g`
ruptures the tendon under force control (no quasi-static state carries it): from then on
the strain is NaN and `ruptured` is True.

The undamaged law is tabulated once (`stress_strain` at `n` strains up to where
`D = 1 - 1e-6`, times 1.1) and interpolated by cubic Hermite polynomials (the nodes' values
and slopes are the ODE's), the roots by bisection on the interpolant and one Newton step
whose derivative carries `jax.grad` (the implicit-function derivative at the root).
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike

from .._internal._batching import map_over_batch
from .._internal._errors import host_checked
from .._internal._validate import check_finite
from ._damage import _collagen_strain_rate, _prepare, _refuse_yield, _Tendon, rupture_solve
from ._stress_strain import stress_strain

_BISECTIONS = 64  # halvings of [0, eps_top]: below the spacing of float64


class ForceCycle(eqx.Module):
    """The damaged tendon under a prescribed force history (quasi-static)."""

    ts: Array
    """Times (s)."""
    force: Array
    """Prescribed elastic force `F(t)` (N)."""
    eps: Array
    """Tissue strain `eps_t(t)` (-) at that force; NaN once ruptured."""
    force_max: Array
    """History state: the running maximum `max_{t' <= t} max(F(t'), 0)` (N)."""
    eps_max: Array
    """Largest strain reached so far (-), `g^-1(force_max)`; NaN once ruptured."""
    damage: Array
    """Damage `D(eps_c(eps_max))` (-), non-decreasing; 1 once ruptured."""
    ruptured: Array
    """True from the first sample whose force exceeds `peak_force`."""
    peak_force: Array
    """Largest force the virgin damaged tendon carries (N), the ultimate force."""
    peak_strain: Array
    """Strain at `peak_force` (-)."""
    result: diffrax.RESULTS | None = None
    """diffrax result code of the tabulating solve (see `StressStrain.result`)."""


def _hermite(x, grid, values, slopes):
    """Cubic Hermite interpolant of node values and slopes on an equispaced grid."""
    n = grid.shape[0]
    h = grid[-1] / (n - 1)
    xc = jnp.clip(x, 0.0, grid[-1])
    i = jnp.clip(jnp.floor(xc / h), 0, n - 2).astype(int)
    t = xc / h - i
    p0, p1, m0, m1 = values[i], values[i + 1], slopes[i] * h, slopes[i + 1] * h
    value = ((2 * t - 3) * t**2 + 1) * p0 + ((t - 2) * t + 1) * t * m0 \
        + (3 - 2 * t) * t**2 * p1 + (t - 1) * t**2 * m1
    slope = (6 * t * (t - 1) * (p0 - p1) + (3 * t - 1) * (t - 1) * m0
             + (3 * t - 2) * t * m1) / h
    return value, slope


def _bisect(fun, target, lo, hi):
    """The root of the increasing `fun(x) = target` in `[lo, hi]` (elementwise)."""

    def halve(_, bounds):
        a, b = bounds
        mid = 0.5 * (a + b)
        up = fun(mid) < target
        return jnp.where(up, mid, a), jnp.where(up, b, mid)

    a, b = jax.lax.fori_loop(0, _BISECTIONS, halve, (lo, hi))
    return 0.5 * (a + b)


def _polish(fun_and_slope, target, x):
    """One Newton step from the bisected root `x` (held constant): the value is the root
    to round-off and its derivative the implicit-function one, `-(d fun/d theta)/fun'`."""
    x = jax.lax.stop_gradient(x)
    value, slope = fun_and_slope(x)
    return x - (value - target) / jnp.where(slope > 0, slope, jnp.inf)


def _curves(t: _Tendon, grid, ss):
    """`(fiber, virgin, branch)`: the interpolated intact fibril `(sigma_f, E_f, eps_c,
    eps_c')`, the virgin force `(g, g')` and the elastic branch `S -> (f, f')`."""
    p, fail = t.params, t.failure
    matrix = (1 - p.V_f) * p.E_m
    rate = _collagen_strain_rate(grid, ss, p)

    def fiber(e):
        sf, E_f = _hermite(e, grid, ss.sigma_f, ss.E_f)
        c, dc = _hermite(e, grid, ss.collagen_strain, rate)
        return sf, E_f, c, dc

    def virgin(e):
        sf, E_f, c, dc = fiber(e)
        S = fail.surviving(c)
        g = p.A_t * (p.V_f * S * sf + matrix * e)
        return g, p.A_t * (p.V_f * (S * E_f - fail.density(c) * dc * sf) + matrix)

    def branch(S):
        def f(e):
            sf, E_f, _, _ = fiber(e)
            return p.A_t * (p.V_f * S * sf + matrix * e), p.A_t * (p.V_f * S * E_f + matrix)
        return f

    return fiber, virgin, branch


@eqx.filter_jit
def _invert(t: _Tendon, grid, ss, force):
    p, fail = t.params, t.failure
    matrix = (1 - p.V_f) * p.E_m
    fiber, virgin, branch = _curves(t, grid, ss)
    # The bisections on constants: only the Newton steps (`_polish`) carry derivatives.
    _, virgin_c, branch_c = _curves(*jax.lax.stop_gradient((t, grid, ss)))

    # The peak: the first node where the virgin slope turns negative, then bisection of
    # the slope (decreasing there) inside that interval.
    # `F_pk = g(e_pk)` with `e_pk` held: its derivative is the envelope one (g' = 0 there).
    grid_c = jax.lax.stop_gradient(grid)
    _, slopes = jax.vmap(virgin_c)(grid_c)
    falls = slopes <= 0
    k = jnp.where(jnp.any(falls), jnp.argmax(falls), grid.shape[0] - 1)
    lo, hi = grid_c[jnp.maximum(k - 1, 0)], grid_c[k]
    e_pk = jnp.where(jnp.any(falls), _bisect(lambda e: -virgin_c(e)[1], 0.0, lo, hi), hi)
    F_pk = virgin(e_pk)[0]

    f_max = jax.lax.cummax(jnp.maximum(force, 0.0))
    ruptured = f_max > F_pk
    safe_max = jnp.minimum(f_max, F_pk)

    def history(F, F_max):
        F_max_c = jax.lax.stop_gradient(F_max)
        e_max = _bisect(lambda e: virgin_c(e)[0], F_max_c, 0.0, e_pk)
        e_max = jnp.where(F_max > 0, _polish(virgin, F_max, e_max), 0.0)
        c_max = fiber(e_max)[2]
        S = jnp.where(e_max > 0, fail.surviving(c_max), 1.0)
        f, f_c = branch(S), branch_c(jax.lax.stop_gradient(S))
        e_b = _bisect(lambda x: f_c(x)[0], jax.lax.stop_gradient(F), 0.0,
                      jax.lax.stop_gradient(e_max))
        e = _polish(f, F, e_b)
        e = jnp.where(F > 0, e, F / (p.A_t * matrix))
        return e, e_max, jnp.where(e_max > 0, fail.broken(c_max), 0.0)

    eps, eps_max, damage = jax.vmap(history)(force, safe_max)
    nan = jnp.full_like(eps, jnp.nan)
    return (jnp.where(ruptured, nan, eps), f_max, jnp.where(ruptured, nan, eps_max),
            jnp.where(ruptured, 1.0, damage), ruptured, F_pk, e_pk)


@host_checked
def damage_force_cycle(
    params,
    failure,
    force: ArrayLike,
    ts: ArrayLike,
    *,
    n: int = 1025,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 16_384,
    adjoint="reverse",
    throw: bool = True,
) -> ForceCycle:
    """The damaged tendon under a prescribed force history: strain and damage.

    Quasi-static (`eta_t` is not used): the largest force so far sets the largest strain
    so far and the damage, the force sets the strain on that damage's elastic branch
    (module docstring); a force above the peak force ruptures the tendon. Ramp up to a
    force and back: the damage accumulates on the way up and stays on the way down; the
    strain on reloading is larger than on the first loading. One `stress_strain` solve
    (a table of `n` strains) per tendon; jittable and differentiable with respect to
    every field of `params` and `failure` (batched fields are mapped over).

    **Arguments:**

    - `params`: a `TendonParams`.
    - `failure`: a brittle fibril failure distribution (`WeibullFailure`,
      `GaussianFailure`).
    - `force`: elastic tendon forces (N) at `ts`, 1-D.
    - `ts`: times (s), 1-D, of the shape of `force` (only labels: quasi-static).
    - `n`: nodes of the table (static); the interpolation error is `O((eps_top/n)^4)`.
    - `rtol`, `atol`, `max_steps`, `adjoint`, `throw`: as for `stress_strain`.

    **Returns:** a `ForceCycle` at `ts`.

    **Raises:** `ValueError` as `damage_curve`, for `force` and `ts` not 1-D of one
    shape, for `n < 4`, or for a `YieldingFailure`.
    """
    tendon = _prepare(params, failure)
    _refuse_yield(tendon.failure, "damage_force_cycle")
    F = jnp.asarray(check_finite("force", force), dtype=float)
    ts = jnp.asarray(check_finite("ts", ts), dtype=float)
    if F.ndim != 1 or F.shape != ts.shape or F.shape[0] == 0:
        raise ValueError(f"force and ts must be non-empty 1-D arrays of one shape, got "
                         f"{F.shape} and {ts.shape}.")
    if int(n) != n or n < 4:
        raise ValueError(f"n (table nodes) must be an integer >= 4, got {n!r}.")
    kwargs = dict(rtol=rtol, atol=atol, max_steps=max_steps, adjoint=adjoint, throw=throw)

    def one(t: _Tendon, F):
        # The nodes' placement is no parameter of the law: no derivative through it.
        held = jax.lax.stop_gradient(t)
        top, _, _, _ = rupture_solve(held.params, held.failure, 1 - 1e-6, rtol=rtol,
                                     atol=atol, max_steps=max_steps, adjoint=adjoint)
        grid = 1.1 * top * jnp.linspace(0.0, 1.0, int(n))
        ss = stress_strain(t.params, grid, **kwargs)
        eps, f_max, eps_max, damage, ruptured, F_pk, e_pk = _invert(t, grid, ss, F)
        return ForceCycle(ts=ts, force=F, eps=eps, force_max=f_max, eps_max=eps_max,
                          damage=damage, ruptured=ruptured, peak_force=F_pk,
                          peak_strain=e_pk, result=ss.result)

    return map_over_batch(one, tendon, F)
