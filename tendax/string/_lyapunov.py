"""Lyapunov exponents and `X2` frequency locking of the string model across a sweep [P14].

Answers [P14]'s "quasi-periodic, not chaotic" reading of its Poincaré sections
(`docs/string.md`, results 6-7) with numbers: for every forcing frequency the
full Lyapunov spectrum of the 4-D flow (`tendax.dynamics.lyapunov_spectrum`; the
stiff exponent ~ -beta from the Jacobian trace) and the rotation number of the `X2`
stroboscopic section (`tendax.dynamics.rotation_number`), lifted to the ratio
`f_free / f` of the free `X2` oscillation to the forcing. `tendax string lyapunov`
prints and saves the result of `lyapunov_sweep`.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from .._internal._errors import raise_if_failed
from .._internal._validate import check_choice, check_count, check_nonnegative, check_positive
from .._internal._verdict import RESOLUTION as RESOLUTION
from .._internal._verdict import lyapunov_verdict as lyapunov_verdict
from .._internal._verdict import warn_if_undecided
from ..dynamics import (
    frequency_ratio,
    locked_period,
    lyapunov_spectrum,
    rotation_number,
    spectral_peak,
)
from ._model import FORCINGS, vector_field
from ._params import StringParams
from ._solve import default_y0


def window_periods(freqs, window: float, total_samples: int, min_spp: int = 8) -> list[int]:
    """Whole forcing periods `N_f` per frequency, each a divisor of `total_samples`.

    The averaging window of frequency `f` is `N_f / f ~ window` seconds, with `N_f`
    the divisor of `total_samples` nearest `f * window` (and at most
    `total_samples / min_spp`), so the `total_samples` trajectory samples that every
    frequency shares (one compiled, vmapped solve) fall on `spp = total_samples / N_f`
    per forcing period and the stroboscopic section is every `spp`-th sample.

    **Arguments:**

    - `freqs`: forcing frequencies (Hz).
    - `window`: the target averaging time (s).
    - `total_samples`: samples of every trajectory's window.
    - `min_spp`: fewest samples per forcing period.

    **Returns:** the list of `N_f`, one per frequency.

    **Raises:** `ValueError` when no divisor fits.
    """
    divisors = [d for d in range(1, total_samples // min_spp + 1) if total_samples % d == 0]
    if not divisors:
        raise ValueError(f"total samples {total_samples} too few for {min_spp} per period.")
    out = []
    for f in freqs:
        target = f * window
        out.append(min(divisors, key=lambda d: (abs(math.log(d / target)), d)))
    return out


def section_focus(section):
    """Least-squares affine map `x_{k+1} = A x_k + b` of a 2-D section.

    `p = (I - A)^-1 b` is the fixed point the section turns about (for a spiral that
    converges onto a period-1 orbit the points' mean is off it, so this is the centre
    handed to `rotation_number`), and the eigenvalues `mu` of `A` give the contraction
    per forcing period: `f log|mu|` (1/s) estimates the exponents of the `X2` pair
    independently of the tangent integration.

    **Arguments:**

    - `section`: the section points, shape `(K, 2)`.

    **Returns:** `(p, mu)`: the fixed point `(2,)` and the eigenvalues `(2,)` of `A`.
    Falls back to the mean and NaN eigenvalues when the fit is singular (e.g. all
    points equal).
    """
    mean, std = section.mean(axis=0), section.std(axis=0)
    if np.any(std == 0):
        return mean, np.full(2, np.nan + 0j)
    z = (section - mean) / std
    design = np.hstack([z[:-1], np.ones((len(z) - 1, 1))])
    coef, *_ = np.linalg.lstsq(design, z[1:], rcond=None)
    a, b = coef[:2].T, coef[2]
    try:
        fixed = np.linalg.solve(np.eye(2) - a, b)
    except np.linalg.LinAlgError:
        return mean, np.full(2, np.nan + 0j)
    return mean + std * fixed, np.linalg.eigvals(a)


def _check_sweep_args(freqs, window, transient, n_qr, saves, forcing):
    check_choice("forcing", forcing, FORCINGS)
    if freqs.ndim != 1 or freqs.size == 0:
        raise ValueError(f"freqs must be a non-empty 1-D array, got shape {freqs.shape}.")
    check_positive("freqs", freqs, unit="Hz")
    check_positive("window", window, unit="s")
    check_nonnegative("transient", transient, unit="s")
    for name, value in (("n_qr", n_qr), ("saves", saves)):
        check_count(name, value, 1)


def lyapunov_sweep(params: StringParams, freqs, *, window: float = 400.0,
                   transient: float = 40.0, n_qr: int = 400, saves: int = 64,
                   forcing: str = "additive", solver=None, rtol: float = 1e-8,
                   atol: float = 1e-10, max_steps: int = 200_000) -> dict:
    """Lyapunov spectra and `X2` rotation numbers of the string model [P14, eq. 17].

    All frequencies run in one `jax.vmap` of `tendax.dynamics.lyapunov_spectrum` from
    the model's default initial state (`X(0) = 0`; a small `X1` offset for parametric
    forcing, as `simulate`): transient `[0, transient]`, averaging window
    `N_f / f ~ window` s (see `window_periods`), `n_qr` re-orthonormalisations,
    `saves` samples per interval. Then per frequency: the rotation number of the
    `(X2, X2')` section about its `section_focus`, the locked period
    (`tendax.dynamics.locked_period`, tolerance 1e-6 of the section's extent), and the
    spectral peaks of `X2`.

    **Arguments:**

    - `params`: a `StringParams` with scalar fields.
    - `freqs`: forcing frequencies (Hz), 1-D, all > 0.
    - `window`: averaging time per frequency (s), rounded to whole periods.
    - `transient`: discarded time (s).
    - `n_qr`: QR re-orthonormalisations per window.
    - `saves`: trajectory samples per QR interval.
    - `forcing`, `solver`, `rtol`, `atol`: as `simulate`.
    - `max_steps`: solver steps per QR interval.

    **Returns:** a dict of NumPy arrays, `F` frequencies: `freqs` (F,) Hz; `periods`
    (F,) forcing periods averaged; `window` (F,) s; `exponents` (F, 4) 1/s;
    `running` (F, n_qr, 4) finite-time estimates at `ts_qr` (F, n_qr) s; `spread`
    (F, 4) convergence band (largest change of each estimate over the window's second
    half); `mean_trace` (F,) 1/s; `rho` (F,) rotation number of the (X2, X2')
    section; `locked_period` (F,) (0: not locked up to 20); `free_ratio` (F,)
    f_free/f; `dominant_ratio` (F,) largest X2 spectral peak / f; `free_peak_ratio`
    (F,) X2 peak off the forcing harmonics / f; `section_rate` (F,) `f log|mu|` of
    the section's affine fit (1/s); `sections` (F, K, 2) the (X2, X2') section,
    NaN-padded; `num_steps` (F,).

    **Raises:** `ValueError` for bad frequencies, times or counts, an unknown forcing
    or bad parameters; `SolverError` when a member runs out of steps.

    **Warns:** `tendax.PlausibilityWarning` naming the frequencies where the window is
    too short to judge the sign of `lambda1` (`lyapunov_verdict` "undecided").
    """
    freqs = np.asarray(freqs, dtype=float)
    _check_sweep_args(freqs, window, transient, n_qr, saves, forcing)
    params = params.check()
    total = int(n_qr) * int(saves)
    periods = np.array(window_periods(freqs, window, total))
    y0 = default_y0(forcing)

    def one(f, n_f, t_tr):
        return lyapunov_spectrum(
            vector_field, y0, (params, f, forcing), t_transient=t_tr,
            t1=t_tr + n_f / f, n_qr=int(n_qr), saves_per_interval=int(saves),
            solver=solver, rtol=rtol, atol=atol, max_steps=max_steps, throw=False,
        )

    spec = jax.vmap(one)(jnp.asarray(freqs), jnp.asarray(periods, dtype=float),
                         jnp.full(freqs.shape, float(transient)))
    raise_if_failed(spec.result, what="tendax.string.lyapunov_sweep", max_steps=max_steps)
    running = np.asarray(spec.running)
    ys = np.asarray(spec.ys)
    half = running.shape[1] // 2
    rows = dict(
        freqs=freqs, periods=periods, window=periods / freqs,
        exponents=np.asarray(spec.exponents), running=running,
        ts_qr=np.asarray(spec.ts_qr), mean_trace=np.asarray(spec.mean_trace),
        num_steps=np.asarray(spec.num_steps),
        # Convergence: the largest change of each estimate over the window's 2nd half.
        spread=np.max(np.abs(running[:, half:] - running[:, -1:]), axis=1),
    )
    rho, locked, dominant, free, ratio, sections, decay = [], [], [], [], [], [], []
    for i, f in enumerate(freqs):
        spp = total // int(periods[i])
        section = ys[i, spp - 1 :: spp][:, [1, 3]]
        extent = np.ptp(section, axis=0)
        centre, mu = section_focus(section)
        r = float(rotation_number(section, centre=centre,
                                  tol=1e-9 * float(np.max(np.abs(ys[i, :, 1])))))
        decay.append(f * np.log(np.max(np.abs(mu))))
        q = locked_period(section, tol=1e-6 * extent + 1e-300,
                          max_period=min(20, len(section) - 1))
        x2 = ys[i, :, 1]
        dt = 1.0 / (f * spp)
        dom = spectral_peak(x2, dt)
        fr = spectral_peak(x2, dt, exclude_harmonics_of=f)
        rho.append(r)
        locked.append(q)
        dominant.append(dom / f)
        free.append(fr / f)
        ratio.append(float(frequency_ratio(r, fr / f)))
        sections.append(section)
    longest = max(len(x) for x in sections)
    padded = np.full((len(freqs), longest, 2), np.nan)
    for i, x in enumerate(sections):
        padded[i, : len(x)] = x
    rows.update(section_rate=np.array(decay), sections=padded, rho=np.array(rho),
                locked_period=np.array(locked, dtype=int),
                dominant_ratio=np.array(dominant), free_ratio=np.array(ratio),
                free_peak_ratio=np.array(free))
    warn_if_undecided(rows)
    return rows
