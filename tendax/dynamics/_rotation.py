"""Rotation numbers and frequency ratios from stroboscopic sections and spectra.

[P14] reads the `X2` Poincaré sections as: a finite number of points means
`f_X2 / f_z0` rational (frequency locking), a continuous closed curve irrational
(quasi-periodic motion on a torus) (`docs/string.md`, results 6-7). These
functions put numbers on that reading:

- `rotation_number`: the mean angle advanced per iterate by the section points about
  the centre of their closed curve, in turns, `rho in [0, 1)`. For a forced
  oscillator whose free oscillation has frequency `f_free`, the stroboscopic map at
  the forcing period `1/f` advances the phase by `f_free / f` turns per iterate, so
  `rho = frac(f_free / f)`: it is the frequency ratio modulo 1.
- `locked_period`: the smallest `q` with `x_{k+q} = x_k` (within a tolerance): a
  locked orbit of rotation number `p/q`; 0 when none up to `max_period`.
- `spectral_peak` and `frequency_ratio`: the integer part the section cannot see,
  from the largest spectral peak of the time series, lifted to the precision of `rho`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .._internal._validate import check_nonnegative, check_positive


def rotation_number(points, *, centre=None, scale=None, tol: float = 0.0):
    """Rotation number (turns per iterate, in `[0, 1)`) of planar section points.

    The points `(u_k, v_k)` (e.g. `(X2, X2')` at the section times) are centred on
    `centre` (default: their mean) and divided by `scale` (default: their standard
    deviations), which rounds the curve without changing the rotation number; the
    angle is measured
    clockwise, `theta_k = atan2(-v_k, u_k)`, the direction in which an oscillator
    turns in its (position, velocity) plane, so a free oscillation of frequency
    `f_free` sampled once per forcing period `1/f` gives `rho = frac(f_free / f)`.
    Each increment `theta_{k+1} - theta_k` is taken within half a turn of the
    increments' circular mean (so a slightly non-uniform rotation is unwrapped
    consistently), and `rho = mean(increment) / (2 pi) mod 1`.

    The centre must lie inside the closed curve (true for the mean of points on a
    convex-ish curve). A period-1 orbit (all points within `tol` of each other in
    every component) has `rho = 0`. For a locked period-`q` orbit the increments
    repeat and `rho = p/q` exactly.

    **Arguments:**

    - `points`: shape `(..., K, 2)`, `K >= 2`, batched over leading axes.
    - `centre`: shape `(..., 2)`, or None for the mean of the points.
    - `scale`: positive per-component scale, shape `(..., 2)`, or None for the
      points' standard deviations (e.g. `(1, omega)` turns an oscillator's
      `(x, x')` ellipse into a circle, whose rotation is then exactly uniform).
    - `tol`: spread (max - min, per component) at or below which the points count
      as one fixed point, >= 0.

    **Returns:** `rho`, shape `(...)`.

    **Raises:** `ValueError` for a wrong shape or a negative `tol`.
    """
    pts = jnp.asarray(points, dtype=float)
    if pts.ndim < 2 or pts.shape[-1] != 2 or pts.shape[-2] < 2:
        raise ValueError(f"points must have shape (..., K >= 2, 2), got {pts.shape}.")
    tol = check_nonnegative("tol", tol)
    return _rotation_number(pts, centre, scale, jnp.asarray(tol, dtype=float))


@jax.jit
def _rotation_number(pts, centre, scale, tol):
    c = jnp.mean(pts, axis=-2) if centre is None else jnp.asarray(centre, dtype=float)
    d = pts - c[..., None, :]
    if scale is None:
        scale = jnp.std(d, axis=-2)
        scale = jnp.where(scale > 0, scale, 1.0)
    d = d / jnp.asarray(scale, dtype=float)[..., None, :]
    theta = jnp.arctan2(-d[..., 1], d[..., 0])
    step = jnp.diff(theta, axis=-1)
    mean_dir = jnp.angle(jnp.sum(jnp.exp(1j * step), axis=-1))
    # Each increment within (mean_dir - pi, mean_dir + pi]: no 2 pi slips for a
    # non-uniform rotation whose increments stay within half a turn of their mean.
    step = mean_dir[..., None] - jnp.remainder(mean_dir[..., None] - step + jnp.pi,
                                                2 * jnp.pi) + jnp.pi
    rho = jnp.remainder(jnp.mean(step, axis=-1) / (2 * jnp.pi), 1.0)
    # remainder can return 1.0 for a tiny negative mean; fold it back to 0.
    rho = jnp.where(rho >= 1.0, 0.0, rho)
    spread = jnp.max(pts, axis=-2) - jnp.min(pts, axis=-2)
    return jnp.where(jnp.all(spread <= tol, axis=-1), 0.0, rho)


def locked_period(points, tol, max_period: int = 20):
    """Smallest period `q <= max_period` of a section orbit, 0 if none.

    `q` is the smallest integer with `max_k |x_{k+q} - x_k| <= tol` in every
    component: the orbit of the stroboscopic map closes after `q` iterates, i.e. the
    motion is locked with rotation number `p/q` (`p = round(q rho)`).

    **Arguments:**

    - `points`: section points, shape `(K, n)` or batched `(..., K, n)`;
      `K > max_period` so every period is tested on at least one pair.
    - `tol`: scalar or per-component tolerance, > 0.
    - `max_period`: largest period tested, >= 1.

    **Returns:** `q` (int), or an int array for batched points.

    **Raises:** `ValueError` for a non-positive `tol` or too few points.
    """
    tol = check_positive("tol", tol)
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 1:
        pts = pts[:, None]
    if pts.ndim > 2:
        flat = pts.reshape((-1,) + pts.shape[-2:])
        out = [locked_period(p, tol, max_period) for p in flat]
        return np.array(out, dtype=int).reshape(pts.shape[:-2])
    if int(max_period) != max_period or max_period < 1 or pts.shape[0] <= max_period:
        raise ValueError(
            f"need an integer max_period >= 1 and more than max_period points; got "
            f"max_period={max_period!r} with {pts.shape[0]} points."
        )
    tol = np.broadcast_to(np.asarray(tol, dtype=float), pts.shape[-1:])
    for q in range(1, int(max_period) + 1):
        if np.all(np.abs(pts[q:] - pts[:-q]) <= tol):
            return q
    return 0


def spectral_peak(x, dt, *, exclude_harmonics_of=None, width: float = 2.0):
    """Frequency (Hz) of the largest peak in the spectrum of a uniformly sampled signal.

    The mean is removed, a Hann window applied, and the peak of `|FFT|` refined by a
    parabola through the log-magnitudes of the three bins around it (resolution well
    below the bin width `1 / (N dt)` for an isolated peak).

    **Arguments:**

    - `x`: samples, shape `(N,)`; `dt`: sample spacing (s), > 0.
    - `exclude_harmonics_of`: a forcing frequency `f` (Hz): bins within `width` bins
      of `0, f, 2f, ...` are ignored, to find the free (unforced) component.
    - `width`: half-width of the excluded bands, in bins.

    **Returns:** the peak frequency (Hz), a float.

    **Raises:** `ValueError` for too few samples, a bad `dt`, or nothing left.
    """
    dt = check_positive("dt", dt, unit="s")
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 8:
        raise ValueError(f"x must be 1-D with at least 8 samples, got shape {x.shape}.")
    n = x.size
    mag = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(n)))
    freqs = np.fft.rfftfreq(n, dt)
    df = freqs[1]
    keep = np.ones_like(mag, dtype=bool)
    keep[0] = False
    if exclude_harmonics_of is not None:
        exclude_harmonics_of = check_positive("exclude_harmonics_of", exclude_harmonics_of,
                                              unit="Hz")
        harmonic = np.round(freqs / exclude_harmonics_of) * exclude_harmonics_of
        keep &= np.abs(freqs - harmonic) > width * df
    keep[-1] = False
    if not np.any(keep[1:-1]):
        raise ValueError("no spectral bins left; lower `width` or use a longer signal.")
    i = int(np.argmax(np.where(keep, mag, -np.inf)))
    a, b, c = np.log(mag[i - 1 : i + 2] + 1e-300)
    denom = a - 2 * b + c
    shift = 0.5 * (a - c) / denom if denom != 0 else 0.0
    return float(freqs[i] + np.clip(shift, -0.5, 0.5) * df)


def frequency_ratio(rho, approx_ratio):
    """Lift a rotation number to the frequency ratio `n + rho` nearest `approx_ratio`.

    The section fixes `f_free / f` modulo 1 precisely (`rho`), a spectral peak fixes
    it roughly (`approx_ratio = f_peak / f`); `n = round(approx_ratio - rho)`. The
    spectral estimate must be within half a unit of the truth.

    **Returns:** `n + rho`, same shape as the broadcast inputs.
    """
    rho = jnp.asarray(rho, dtype=float)
    return jnp.round(jnp.asarray(approx_ratio, dtype=float) - rho) + rho
