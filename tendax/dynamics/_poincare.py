"""Stroboscopic Poincaré sections and phase portraits for any forced vector field.

For a system forced with period `T = 1/f`, the stroboscopic (Poincaré) map samples
the state at `t_k = t_transient + k T` ([P14] §"Poincaré sections",
`docs/string.md#poincare-sections`). A periodic orbit of period `p T` gives `p` distinct
points, a quasi-periodic torus a closed curve, chaos a fractal cloud.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._internal._errors import raise_if_failed
from .._internal._validate import check_positive, is_concrete
from ..solvers import integrate, make_solver


class PoincareSection(eqx.Module):
    """Points of a stroboscopic section."""

    ts: Array
    """Section times `t_k` (s), shape `(K,)`."""
    points: Array
    """State at `t_k`, shape `(K, n)`."""
    result: diffrax.RESULTS
    """diffrax result code of the solve (success: `poincare_section` raises
    `SolverError` on a failure, or diffrax's runtime error under the caller's jit)."""


class PhasePortrait(eqx.Module):
    """A densely sampled trajectory for phase diagrams (e.g. `X1` against `X1'`)."""

    ts: Array
    """Save times (s), shape `(N,)`."""
    ys: Array
    """State at `ts`, shape `(N, n)`."""
    result: diffrax.RESULTS
    """diffrax result code of the solve (as `PoincareSection.result`)."""


def section_times(freq, n_periods: int, n_transient: int = 0):
    """Times `t_k = (n_transient + k)/f`, `k = 0..n_periods-1` of a stroboscopic map.

    **Raises:** `ValueError` for `freq <= 0` or negative counts.
    """
    freq = check_positive("freq", freq, unit="Hz")
    if n_periods < 1 or n_transient < 0:
        raise ValueError("n_periods must be >= 1 and n_transient >= 0.")
    return (n_transient + jnp.arange(n_periods, dtype=float)) / freq


def poincare_section(
    vector_field,
    y0,
    args,
    *,
    period,
    n_periods: int,
    n_transient: int = 0,
    samples_per_period: int = 1,
    solver=None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 1_000_000,
    adjoint=None,
) -> tuple[PoincareSection, PhasePortrait]:
    """Integrate any forced system and return its stroboscopic section and portrait.

    **Arguments:**

    - `vector_field`: `f(t, y, args)` with forcing period `period`.
    - `y0`: initial state at `t = 0`; `args`: passed to `vector_field`.
    - `period`: forcing period `T` (s), > 0.
    - `n_periods`: section points; `n_transient`: periods discarded first.
    - `samples_per_period`: phase-portrait samples per period.
    - `solver`, `rtol`, `atol`, `max_steps`: as `tendax.string.simulate`.
    - `adjoint`: a diffrax adjoint; None = `RecursiveCheckpointAdjoint` (reverse
      mode, `jax.grad`); pass `diffrax.ForwardMode()` for `jax.jvp`/`jacfwd`.

    **Returns:** `(PoincareSection, PhasePortrait)`; the portrait covers the kept
    periods only.

    **Raises:** `ValueError` for a non-positive period, `rtol`/`atol` not finite and
    > 0, `max_steps` not a positive integer; `SolverError` if the solve runs out of
    steps.
    """
    period = check_positive("period", period, unit="s")
    spp = int(samples_per_period)
    n_total = n_transient + n_periods
    k = jnp.arange(n_transient * spp, n_total * spp + 1, dtype=float)
    ts = k * period / spp
    # Under the caller's jit the result cannot be read: diffrax raises instead.
    traced = not all(is_concrete(x) for x in jax.tree_util.tree_leaves((y0, args, period)))
    ys, _, result = integrate(
        vector_field, jnp.asarray(y0, dtype=float), n_total * period, ts, args,
        solver=make_solver(solver), rtol=rtol, atol=atol, max_steps=max_steps,
        dt0=period * 1e-4, adjoint=adjoint, throw=traced,
    )
    raise_if_failed(result, what="poincare_section", max_steps=max_steps)
    section = PoincareSection(ts=ts[:-1:spp], points=ys[:-1:spp], result=result)
    return section, PhasePortrait(ts=ts, ys=ys, result=result)


def section_spread(points, axis: int = -2):
    """Spread of section points per component: `max - min` over the section axis.

    A limit cycle of the forcing period has spread ~ 0; a torus, the extent of its
    closed curve. Works on batched points `(..., K, n)`.
    """
    points = jnp.asarray(points)
    return jnp.max(points, axis=axis) - jnp.min(points, axis=axis)


def count_distinct(points, tol) -> int | np.ndarray:
    """Number of distinct section points: clusters whose members lie within `tol`.

    Greedy clustering in the max-norm (a point joins the first cluster whose seed lies
    within `tol` in every component). `p` distinct points mean a period-`p` orbit
    (`f_X/f_forcing` rational with denominator `p`); a count close to the number of
    points means a quasi-periodic curve. Batched input `(..., K, n)` gives an array.

    **Arguments:**

    - `points`: section points, shape `(K, n)` or `(..., K, n)`.
    - `tol`: scalar or per-component tolerance, > 0.

    **Raises:** `ValueError` for a non-positive `tol`.
    """
    tol = check_positive("tol", tol)
    pts = np.asarray(points, dtype=float)
    if pts.ndim > 2:
        flat = pts.reshape((-1,) + pts.shape[-2:])
        return np.array([count_distinct(p, tol) for p in flat]).reshape(pts.shape[:-2])
    if pts.ndim == 1:
        pts = pts[:, None]
    tol = np.broadcast_to(np.asarray(tol, dtype=float), pts.shape[-1:])
    seeds: list[np.ndarray] = []
    for p in pts:
        if not any(np.all(np.abs(p - s) <= tol) for s in seeds):
            seeds.append(p)
    return len(seeds)

