"""Goodness of fit: does a fitted model explain the data, or only sit at a minimum?

An optimiser that stops at a stationary point (`FitResult.converged`) may have found a
local minimum: an oscillatory record fitted with the wrong phase is stationary too.
`fit_verdict` judges the residuals themselves:

- noise level known (residuals divided by it): `chi^2 = sum r^2` against the
  chi-square law with `n - p` degrees of freedom, upper-tail p-value;
- noise level unknown (residuals divided by each channel's RMS): the relative RMS
  `sqrt(mean r^2)` and `R^2 = 1 - SS_res / SS_tot`;
- either way the Wald--Wolfowitz runs test on the signs of the residuals of each
  channel (too few sign changes = a systematic misfit; Wald & Wolfowitz, *Ann. Math.
  Stat.* 11, 1940), summed over channels.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

ALPHA = 1e-3
"""Significance level of the chi-square and runs tests: a correct fit of white noise
is called bad with probability ~`2 * ALPHA`."""

REL_RMS_EXACT = 1e-4
"""A fit of data without a stated noise level whose relative RMS residual is below
this is an exact fit (noise-free data, solver error only)."""


@dataclasses.dataclass(frozen=True)
class Verdict:
    """Goodness of fit of a least-squares fit (see the module docstring)."""

    fit_ok: bool
    """True when the residuals are consistent with the noise (noise known: chi-square
    and runs tests pass) or, noise unknown, the fit is exact (relative RMS below
    `REL_RMS_EXACT`) or the residuals show no systematic pattern (runs test)."""
    reason: str
    """One line saying why."""
    n: int
    """Number of residuals."""
    p: int
    """Number of free parameters."""
    noise_known: bool
    """Whether the residuals were divided by a stated noise level."""
    chi2: float | None
    """`sum r^2` (noise known), else None."""
    reduced_chi2: float | None
    """`chi2 / (n - p)` (noise known), else None."""
    chi2_p: float | None
    """Upper-tail probability of `chi2` under the chi-square law with `n - p` degrees of
    freedom (noise known), else None."""
    rel_rms: float
    """`sqrt(mean r^2)`: RMS residual in units of the residual scale (the channel RMS
    when the noise is unknown, i.e. the relative RMS; the noise level when known)."""
    r2: float | None
    """Coefficient of determination `1 - SS_res/SS_tot` (None when the residual
    function does not expose its observations)."""
    runs: int
    """Number of runs of equal sign in the residuals, summed over channels."""
    runs_z: float
    """`(runs - E[runs]) / sd[runs]` under independent signs (negative: too few)."""
    runs_p: float
    """Two-sided p-value of the runs test."""

    def summary(self) -> str:
        """One or two lines: the statistics and the verdict."""
        if self.noise_known:
            stats = (f"chi^2 = {self.chi2:.4g} (reduced {self.reduced_chi2:.3g}, "
                     f"dof {self.n - self.p}, p = {self.chi2_p:.2g})")
        else:
            stats = f"relative RMS = {self.rel_rms:.3g}"
            if self.r2 is not None:
                stats += f", R^2 = {self.r2:.6f}"
        stats += f", runs test p = {self.runs_p:.2g} (z = {self.runs_z:+.2f})"
        return f"{stats}\nfit_ok: {self.fit_ok} ({self.reason})"

    def to_dict(self) -> dict:
        """JSON-ready dictionary."""
        out = dataclasses.asdict(self)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in out.items()}


def runs_test(signs_by_channel) -> tuple[int, float, float]:
    """Wald--Wolfowitz runs test summed over channels.

    For one channel with `n1` positive and `n2` negative residuals (zeros dropped),
    `E[R] = 1 + 2 n1 n2 / n`, `Var[R] = 2 n1 n2 (2 n1 n2 - n) / (n^2 (n - 1))`; the
    channels are independent under the null, so means and variances add.

    **Arguments:** `signs_by_channel` a sequence of 1-D arrays of residuals.

    **Returns:** `(runs, z, p)` with the two-sided normal p-value (1 when there are
    too few residuals of either sign to test).
    """
    runs, mean, var = 0, 0.0, 0.0
    for r in signs_by_channel:
        s = np.sign(np.asarray(r, dtype=float))
        s = s[s != 0]
        n1, n2 = int(np.sum(s > 0)), int(np.sum(s < 0))
        n = n1 + n2
        if n1 == 0 or n2 == 0 or n < 3:
            continue
        runs += 1 + int(np.sum(s[1:] != s[:-1]))
        mean += 1 + 2 * n1 * n2 / n
        var += 2 * n1 * n2 * (2 * n1 * n2 - n) / (n * n * (n - 1))
    if var <= 0:
        return runs, 0.0, 1.0
    z = (runs - mean) / math.sqrt(var)
    return runs, float(z), float(math.erfc(abs(z) / math.sqrt(2)))


def chi2_sf(x: float, dof: int) -> float:
    """Upper-tail probability `P(chi^2_dof >= x)` (regularised incomplete gamma)."""
    import jax.scipy.special as jss

    return float(jss.gammaincc(0.5 * dof, 0.5 * max(float(x), 0.0)))


def fit_verdict(r, p: int, *, noise_known: bool, observed=None, n_channels: int = 1,
                alpha: float = ALPHA, rel_rms_exact: float = REL_RMS_EXACT) -> Verdict:
    """Judge the residuals of a fit (module docstring).

    **Arguments:**

    - `r`: scaled residuals `(n,)` at the fit, channel-interleaved when
      `n_channels > 1` (the layout of `(N, C).reshape(-1)`).
    - `p`: number of free parameters.
    - `noise_known`: the residuals are divided by the stated noise level.
    - `observed`: the observations in the same scaled layout (for `R^2`), or None.
    - `n_channels`: channels interleaved in `r` (runs are counted per channel).
    - `alpha`: significance level of the tests; `rel_rms_exact`: see `REL_RMS_EXACT`.

    **Returns:** a `Verdict`.

    **Raises:** `ValueError` when there are no residuals, or their number is not a
    multiple of `n_channels`.
    """
    r = np.asarray(r, dtype=float).reshape(-1)
    n = r.size
    if n == 0 or n_channels < 1 or n % n_channels:
        raise ValueError(f"fit_verdict needs a non-empty residual vector whose length is a "
                         f"multiple of n_channels = {n_channels}; got {n} residuals.")
    rss = float(r @ r)
    rel_rms = math.sqrt(rss / n) if n else float("nan")
    by_channel = r.reshape(-1, n_channels).T if n_channels > 1 else [r]
    runs, z, runs_p = runs_test(by_channel)
    r2 = None
    if observed is not None:
        y = np.asarray(observed, dtype=float).reshape(-1, n_channels)
        ss_tot = float(np.sum(np.square(y - y.mean(axis=0))))
        r2 = 1.0 - rss / ss_tot if ss_tot > 0 else None
    dof = n - p
    chi2 = reduced = chi2_p = None
    if not np.isfinite(rss):
        ok, reason = False, "the residuals are not finite"
    elif noise_known and dof > 0:
        chi2, reduced, chi2_p = rss, rss / dof, chi2_sf(rss, dof)
        if chi2_p < alpha:
            ok, reason = False, (f"chi^2 is {reduced:.3g} times its expected value: the "
                                 "model does not explain the data to the stated noise level")
        elif runs_p < alpha:
            ok, reason = False, "chi^2 is plausible but the residuals are systematic (runs test)"
        else:
            ok, reason = True, "residuals consistent with the stated noise level"
    elif rel_rms <= rel_rms_exact:
        ok, reason = True, f"exact fit: relative RMS below {rel_rms_exact:g}"
    elif runs_p < alpha:
        ok, reason = False, (f"relative RMS {rel_rms:.3g} with systematic residuals (runs "
                             "test): a misfit, not noise")
    else:
        ok, reason = True, (f"residuals look like noise (runs test) at relative RMS "
                            f"{rel_rms:.3g}; pass the noise level for a chi^2 test")
    return Verdict(fit_ok=bool(ok), reason=reason, n=n, p=int(p), noise_known=bool(noise_known),
                   chi2=chi2, reduced_chi2=reduced, chi2_p=chi2_p, rel_rms=rel_rms, r2=r2,
                   runs=runs, runs_z=z, runs_p=runs_p)
