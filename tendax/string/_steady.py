"""Steady-state amplitude, phase and mean of a string-model response [P14].

`steady_state` fits `X(t) = mean + amplitude cos(2 pi f t + phase)` to `X1` and `X2`
by least squares over whole forcing periods after a stated transient, so that the
phase is measured against the muscle command `z0 = Z cos(2 pi f t)` [P14, eq. 16]
(phase 0: in step with `z0`). See `docs/string.md#steady-state-amplitude-and-phase`.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._internal import _xarray
from .._internal._validate import check_count, is_concrete
from ._solve import StringSolution, SweepResult

# Save times closer than this fraction of a save interval to a period boundary count as on it.
_GRID_TOL = 1e-6


class SteadyState(eqx.Module):
    """Fundamental and mean of `X1`, `X2` over whole forcing periods, per frequency.

    `X(t) ~ mean + amplitude cos(2 pi f t + phase)` on `t_start <= t < t_start +
    n_periods / f`. Every array has the shape of the frequencies (`()` for a
    `StringSolution`, `(F,)` for a `SweepResult`), with the batch shape `S` of the
    parameters in front for a batched solve.
    """

    freqs: Array
    """Forcing frequency `f` (Hz)."""
    t_start: Array
    """Start of the fit window (s): the first period boundary `k / f` after the transient."""
    n_periods: Array
    """Whole forcing periods in the fit window."""
    x1_mean: Array
    """Mean of `X1` over the window (m)."""
    x1_amplitude: Array
    """Amplitude of the fundamental (frequency `f`) of `X1` (m), >= 0."""
    x1_phase: Array
    """Phase of the fundamental of `X1` relative to `z0 = Z cos(2 pi f t)` (rad), in
    `(-pi, pi]`; positive: `X1` leads `z0`."""
    x1_residual: Array
    """Root-mean-square of `X1` minus the fit over the window (m): what the mean and the
    fundamental do not describe (harmonics, beating, an unfinished transient)."""
    x2_mean: Array
    """Mean of `X2` over the window (m)."""
    x2_amplitude: Array
    """Amplitude of the fundamental of `X2` (m), >= 0."""
    x2_phase: Array
    """Phase of the fundamental of `X2` relative to `z0` (rad), in `(-pi, pi]`."""
    x2_residual: Array
    """Root-mean-square of `X2` minus the fit over the window (m)."""

    def to_xarray(self, dims=None):
        """The steady state as an `xarray.Dataset`, each variable with its `units`.

        `dims`: names of the axes (default `(batch0, ..., freq)`: the last axis is a
        sweep's frequencies; name them for a batched one-frequency solve, e.g.
        `("member",)`). **Raises:** `ValueError` when `dims` has the wrong length."""
        return _xarray.steady_to_xarray(self, dims)


@jax.jit
def _fit_sums(y, c, s):
    mean = jnp.mean(y, axis=-1)
    a = 2 * jnp.mean(y * c, axis=-1)
    b = 2 * jnp.mean(y * s, axis=-1)
    fit = mean[..., None] + a[..., None] * c + b[..., None] * s
    residual = jnp.sqrt(jnp.mean((y - fit) ** 2, axis=-1))
    # a cos + b sin = A cos(theta + phase) with A cos(phase) = a, A sin(phase) = -b.
    return mean, jnp.hypot(a, b), jnp.arctan2(-b, a), residual


def _fit(y, theta):
    """Least-squares `mean + a cos(theta) + b sin(theta)` along the last axis of `y`.

    `theta` samples whole periods uniformly (>= 3 samples per period), so the columns
    of the design matrix are orthogonal and the normal equations are diagonal: the
    coefficients are the discrete Fourier sums (exact least squares, not an
    approximation).
    """
    # Broadcast explicitly: the batch axes of y lead (rank promotion may be "raise").
    c = jnp.broadcast_to(jnp.asarray(np.cos(theta)), y.shape)
    s = jnp.broadcast_to(jnp.asarray(np.sin(theta)), y.shape)
    return _fit_sums(y, c, s)


def _transient_periods(freq, transient_periods, transient_time):
    """Periods to skip: `transient_periods`, or the first boundary after `transient_time`."""
    if transient_periods is not None and transient_time is not None:
        raise ValueError("pass transient_periods= or transient_time=, not both.")
    if transient_periods is not None:
        return check_count("transient_periods", transient_periods, 0)
    t = float(transient_time)
    if not (math.isfinite(t) and t >= 0):
        raise ValueError(f"transient_time must be finite and >= 0 s, got {transient_time!r}.")
    # The first period boundary k / f at or after transient_time (round-off forgiven).
    return max(0, math.ceil(t * freq - 1e-9))


def _window(ts, freq, k0, n_periods, where):
    """Indices `i0, n` of the save times covering periods `k0 .. k0 + n - 1` and the
    number of periods `n`; raises `ValueError` for a short record or a bad grid."""
    ts = np.asarray(ts, dtype=np.float64)
    period = 1.0 / freq
    t_start = k0 * period
    if ts.size < 2:
        raise ValueError(
            f"{where}: the record has {ts.size} save time(s); a fit needs a "
            "save grid over at least one whole forcing period."
        )
    dt = np.diff(ts)
    spp = period / dt[0] if dt[0] > 0 else 0.0  # repeated save times: refused below
    if not (
        dt[0] > 0
        and np.all(np.abs(dt - dt[0]) <= _GRID_TOL * dt[0])
        and abs(spp - round(spp)) <= _GRID_TOL * spp
        and round(spp) >= 3
    ):
        raise ValueError(
            f"{where}: the save grid does not sample whole forcing periods (f = {freq} Hz) "
            f"uniformly with >= 3 points per period (save interval {dt[0]:.6g} s = 1/"
            f"{spp:.6g} of a period). Save at ts = k / (samples_per_period * f), e.g. "
            "np.arange(n) / (64 * f), or use tendax.string.sweep."
        )
    spp = int(round(spp))
    offset = (t_start - ts[0]) / dt[0]
    if offset < -_GRID_TOL or abs(offset - round(offset)) > _GRID_TOL:
        raise ValueError(
            f"{where}: no save time at the end of the transient, t = {t_start:.6g} s "
            f"(save times run from {ts[0]:.6g} s every {dt[0]:.6g} s). Start the save grid "
            "at a period boundary k / f (e.g. ts[0] = 0)."
        )
    i0 = int(round(offset))
    available = (ts.size - i0) // spp
    need = 1 if n_periods is None else n_periods
    if available < need:
        have = max(0.0, (ts[-1] - t_start) * freq)
        raise ValueError(
            f"{where}: the record is too short: it ends at t = {ts[-1]:.6g} s, "
            f"{have:.3g} period(s) after the transient ({k0} periods = {t_start:.6g} s), "
            f"and the fit needs {need} whole period(s). Integrate longer, or shorten the "
            "transient."
        )
    n = available if n_periods is None else n_periods
    return i0, n, spp


def steady_state(
    solution: StringSolution | SweepResult,
    freq=None,
    *,
    transient_periods: int | None = None,
    transient_time=None,
    n_periods: int | None = None,
) -> SteadyState:
    """Steady-state mean, amplitude and phase of `X1` and `X2` at the forcing frequency.

    Fits `X(t) = mean + amplitude cos(2 pi f t + phase)` by least squares over whole
    forcing periods after the transient, for every frequency (and parameter set) of a
    solution. The phase is relative to the muscle command `z0 = Z cos(2 pi f t)`
    [P14, eq. 16]: `X1` in quadrature with `z0` ([P14], 1.75 Hz) has phase +-pi/2.
    Differentiable with respect to the states (the window is chosen from the save
    times, which must be concrete); `jax.grad` of e.g. `x2_mean` through `sweep` works.

    **Arguments:**

    - `solution`: a `SweepResult` from `tendax.string.sweep`, or a `StringSolution`
      from `simulate` (or `solve`) saved on a uniform grid with a whole number (>= 3)
      of samples per forcing period, e.g. `ts = np.arange(n) / (64 * f)`.
    - `freq`: the forcing frequency (Hz) of a `StringSolution` (which does not record
      it); must be None for a `SweepResult`.
    - `transient_periods`: whole forcing periods discarded first. Default for a
      `SweepResult`: its `n_transient`.
    - `transient_time`: instead, the transient in seconds; the fit starts at the first
      period boundary `k / f >= transient_time` (so at a different `k` per frequency).
    - `n_periods`: whole periods to fit; None: every whole period left in the record.

    **Returns:** a `SteadyState` (SI units: m, rad, s, Hz) with arrays of shape `()`
    for a `StringSolution`, `(F,)` for a `SweepResult`, and the parameters' batch shape
    in front. A member whose solve failed (`throw=False`: NaN states) gets NaN fields.

    **Raises:** `TypeError` for another kind of `solution`; `ValueError` when `freq` is
    missing (or given for a sweep) or not > 0, both or neither transient given for a
    `StringSolution`, the record has fewer than `n_periods` (or one) whole periods after
    the transient, or the save grid does not sample whole periods uniformly from a
    period boundary (or has traced save times).
    """
    if isinstance(solution, SweepResult):
        if freq is not None:
            raise ValueError("freq= is for a StringSolution; a SweepResult has its .freqs.")
        if transient_periods is None and transient_time is None:
            transient_periods = solution.n_transient
        # The frequencies are the same in every batch member, and the save grid is
        # sweep's own, k / (samples_per_period f): rebuilt here, so that it is concrete
        # even when the states are traced (jax.grad through sweep).
        if not is_concrete(solution.freqs):
            raise ValueError(
                "steady_state needs concrete sweep frequencies (they fix the "
                "fit window); differentiate with respect to the parameters."
            )
        freqs = np.asarray(solution.freqs, dtype=np.float64)
        freqs = freqs.reshape(-1, freqs.shape[-1])[0]
        k = np.arange(solution.ys.shape[-2])
        ts_all = k[None, :] / (solution.samples_per_period * freqs[:, None])
        rows = [
            (f, ts_all[i], solution.ys[..., i, :, :], f"frequency {f} Hz")
            for i, f in enumerate(freqs)
        ]
    elif isinstance(solution, StringSolution):
        if freq is None:
            raise ValueError(
                "pass freq= (Hz): a StringSolution does not record its forcing frequency."
            )
        if transient_periods is None and transient_time is None:
            raise ValueError(
                "pass transient_periods= (whole forcing periods) or "
                "transient_time= (s): the part of the record to discard first."
            )
        if not is_concrete(freq):
            raise ValueError("steady_state needs a concrete freq (it chooses the fit window).")
        f = float(np.asarray(freq))
        if not (math.isfinite(f) and f > 0):
            raise ValueError(f"freq must be finite and > 0 Hz, got {freq!r}.")
        rows = [(f, solution.ts, solution.ys, "steady_state")]
    else:
        raise TypeError(
            "steady_state expects a tendax.string.SweepResult or StringSolution, "
            f"got {type(solution).__name__}."
        )
    if n_periods is not None:
        n_periods = check_count("n_periods", n_periods, 1)

    fields = {k: [] for k in ("t_start", "n_periods", "x1", "x2")}
    for f, ts, ys, where in rows:
        if not is_concrete(ts):
            raise ValueError(
                f"{where}: steady_state needs concrete save times (it chooses "
                "the fit window from them); call it outside jax.jit, or on a "
                "SweepResult."
            )
        k0 = _transient_periods(f, transient_periods, transient_time)
        i0, n, spp = _window(ts, f, k0, n_periods, where)
        # The window starts at a period boundary: phase 2 pi f t = 2 pi k / spp exactly.
        theta = 2 * np.pi * np.arange(n * spp) / spp
        window = ys[..., i0 : i0 + n * spp, :]
        fields["t_start"].append(k0 / f)
        fields["n_periods"].append(n)
        fields["x1"].append(_fit(window[..., 0], theta))
        fields["x2"].append(_fit(window[..., 1], theta))

    def stack(values):
        return values[0] if isinstance(solution, StringSolution) else jnp.stack(values, -1)

    x1 = [stack([v[j] for v in fields["x1"]]) for j in range(4)]
    x2 = [stack([v[j] for v in fields["x2"]]) for j in range(4)]
    out_freqs = solution.freqs if isinstance(solution, SweepResult) else jnp.asarray(f)
    return SteadyState(
        freqs=out_freqs,
        t_start=jnp.asarray(stack(fields["t_start"]), dtype=float),
        n_periods=jnp.asarray(stack(fields["n_periods"])),
        x1_mean=x1[0],
        x1_amplitude=x1[1],
        x1_phase=x1[2],
        x1_residual=x1[3],
        x2_mean=x2[0],
        x2_amplitude=x2[1],
        x2_phase=x2[2],
        x2_residual=x2[3],
    )
