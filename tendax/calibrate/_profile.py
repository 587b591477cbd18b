"""Profile likelihood of fitted parameters for `tendax.calibrate`: `profile`.

For a least-squares fit with Gaussian noise the profile of parameter `theta_i` is
`RSS_p(theta_i) = min over the others of RSS`, and the likelihood-ratio statistic

    D(theta_i) = (RSS_p(theta_i) - RSS_min) / sigma^2

is compared with a quantile: `chi^2_1(level)` (3.84 for 95 %) when the noise level is
known (`sigma2` given; residuals already divided by the noise: `sigma2=1`), or
`F(1, n - p; level) = t^2_{n-p}` with `sigma^2 = s^2 = RSS_min / (n - p)` when it is
estimated (the profile-t interval of Bates & Watts, *Nonlinear Regression Analysis*,
1988, §6.1). For a model linear in the parameters the interval is exactly the
classical one, `theta_hat +- z (or t) * se`; for a nonlinear model it follows the
curved valley of the loss where the Gauss--Newton (Wald) interval assumes a
quadratic bowl, so on a near-degenerate direction the two differ.

The profile walks outwards from the fit in each direction in steps of a fraction of
the Gauss--Newton standard error (in the fit's unconstrained coordinate `z`), and at
each point re-optimises the other free parameters by Levenberg--Marquardt on the
compiled `(r, J)` of the fit (`_covariance.Evaluator`), warm-started from the
previous point.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ._covariance import evaluator, host_arrays
from ._transforms import make_spec, natural_values, pack, real_scales


@dataclasses.dataclass(frozen=True)
class Profile:
    """The profile of one parameter (natural units)."""

    name: str
    """The parameter's label (`E`, or `x[1]` for an array field)."""
    value: float
    """Its value at the optimum."""
    grid: np.ndarray
    """Profiled values, increasing `(m,)`; the optimum is among them."""
    statistic: np.ndarray
    """`D = (RSS_p - RSS_min) / sigma^2` at each grid value `(m,)`."""
    others: np.ndarray
    """Re-optimised natural values of all free parameters at each grid value `(m, p)`."""
    threshold: float
    """The quantile `D` is compared with (`chi^2_1` or `F(1, n - p)` at `level`)."""
    interval: tuple
    """Profile-likelihood interval `(lo, hi)`; an end is `-inf`/`inf` where the profile
    stayed below the threshold over the whole walk (the data do not bound it there)."""
    gn_interval: tuple
    """Gauss--Newton (Wald) interval: `z_hat +- q * se_z` in the fit's coordinate, in
    natural units (`q = sqrt(threshold)`)."""
    min_lower: float
    """`min(RSS_p) - RSS_min` over the walk divided by `sigma^2`: below `-1e-6` means
    a profile point fitted better than the optimum (the fit had not converged)."""

    @property
    def width_ratio(self) -> float:
        """Width of the profile interval over that of the Gauss--Newton interval."""
        return (self.interval[1] - self.interval[0]) / (self.gn_interval[1] - self.gn_interval[0])


@dataclasses.dataclass(frozen=True)
class ProfileResult:
    """Profiles of the chosen parameters of a fit."""

    profiles: dict
    """Label -> `Profile`."""
    level: float
    """Confidence level of the intervals."""
    sigma2: float
    """The noise variance used (given, or `s^2 = RSS_min / (n - p)`)."""
    known_noise: bool
    """True when `sigma2` was given (chi-squared threshold), else F / profile-t."""
    dof: int
    """`n - p`."""

    def __getitem__(self, name: str) -> Profile:
        return self.profiles[name]

    def summary(self) -> str:
        """A text table: value, profile interval, Gauss--Newton interval, width ratio."""
        rule = "chi2_1" if self.known_noise else f"F(1, {self.dof})"
        lines = [f"{'parameter':>12} {'value':>12} {'profile ' + f'{self.level:.0%}':>27} "
                 f"{'Gauss-Newton':>27} {'ratio':>6}"]
        for p in self.profiles.values():
            lines.append(
                f"{p.name:>12} {p.value:12.5g} [{p.interval[0]:12.5g}, {p.interval[1]:12.5g}] "
                f"[{p.gn_interval[0]:12.5g}, {p.gn_interval[1]:12.5g}] {p.width_ratio:6.2f}"
            )
            if p.min_lower < -1e-6:
                lines.append(f"{'':>12} warning: a profile point fits better than the "
                             f"optimum (by {-p.min_lower:.3g} sigma^2): refit first.")
        lines.append(f"threshold {rule} at {self.level:.0%}, sigma^2 = {self.sigma2:.4g}")
        return "\n".join(lines)


def _threshold(level, dof, known):
    from scipy import stats

    return float(stats.chi2.ppf(level, 1) if known else stats.f.ppf(level, 1, dof))


class _Problem:
    """`(r, J)` of the fit at any `z` (host arrays; a model failure reads as NaN)."""

    def __init__(self, ev, ctx, data):
        self.ev, self.ctx, self.data = ev, ctx, data

    def __call__(self, z):
        try:
            r, jac = self.ev.rj(np.asarray(z, dtype=float), self.ctx, self.data)
        except Exception:  # noqa: BLE001 - the model failing at an extreme trial point
            return None, None
        r, jac = np.asarray(r), np.asarray(jac)
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(jac))):
            return None, None
        return r, jac


def _minimise(problem, z, move, *, iters=100, rtol=1e-13):
    """Levenberg--Marquardt over the coordinates `move` (bool `(p,)`) from `z`.

    Returns `(z, rss)`. Stops when a step lowers RSS by less than `rtol * RSS` (or
    the predicted Gauss--Newton decrease is that small).
    """
    r, jac = problem(z)
    if r is None:
        return z, np.inf
    rss, lam = float(r @ r), 1e-3
    for _ in range(iters):
        jm = jac[:, move]
        g = jm.T @ r
        h = jm.T @ jm
        d = np.diag(h).copy()
        d[d <= 0] = 1.0
        # Predicted decrease of the full Gauss--Newton step: below tolerance, done.
        dz_gn = np.linalg.lstsq(jm, -r, rcond=None)[0]
        if -(2 * g @ dz_gn + dz_gn @ h @ dz_gn) <= rtol * max(rss, 1e-300):
            # At the minimum to the loss's precision: one last plain Gauss--Newton step
            # puts the parameters there too (exactly, for a linear model).
            trial = z.copy()
            trial[move] += dz_gn
            r_t, _ = problem(trial)
            if r_t is not None and float(r_t @ r_t) <= rss:
                z, rss = trial, float(r_t @ r_t)
            break
        while lam < 1e12:
            dz = np.linalg.solve(h + lam * np.diag(d), -g)
            trial = z.copy()
            trial[move] += dz
            r_t, jac_t = problem(trial)
            rss_t = np.inf if r_t is None else float(r_t @ r_t)
            if rss_t < rss:
                z, r, jac, lam = trial, r_t, jac_t, max(lam / 3, 1e-9)
                decrease, rss = rss - rss_t, rss_t
                break
            lam *= 4
        else:
            break  # no step lowers RSS: a minimum to machine precision
        if decrease <= rtol * rss:
            break
    return z, rss


def profile(residuals, params, data, *, free, names=None, kinds=None, sigma2=None,
            level: float = 0.95, step: float = 0.5, max_points: int = 24,
            jac_mode: str | None = None, progress: bool = True) -> ProfileResult:
    """Profile-likelihood intervals of fitted parameters, next to the Gauss--Newton ones.

    The optimum is first polished by Levenberg--Marquardt on all free parameters;
    then for each parameter in `names` the walk goes outwards from it in steps of
    `step` Gauss--Newton standard errors of `z` (the fit's coordinate, module
    docstring), re-optimising the others at each point, until the statistic passes
    the threshold or `max_points` points were taken per side. The interval ends are
    interpolated linearly in `sqrt(D)` (exact for a model linear in the parameters).

    **Arguments:**

    - `residuals`, `data`, `free`, `kinds`, `jac_mode`: as `tendax.calibrate.fit`.
    - `params`: the fit (e.g. `FitResult.params`).
    - `names`: labels to profile (default all free ones; `x[1]` for an array field).
    - `sigma2`: the noise variance of the residuals if known (1 for residuals divided
      by the noise level, as the ready-made fits do when given `noise=`); None
      estimates `s^2 = RSS_min / (n - p)` and uses the F threshold.
    - `level`: confidence level of the intervals (0.95).
    - `step`, `max_points`: walk step (in standard errors) and its length per side.
    - `progress`: a progress bar (one tick per re-optimised point).

    **Returns:** a `ProfileResult` (one `Profile` per name and a `summary()`).

    **Raises:** `ValueError` for a scalar loss, fewer residuals than parameters, an
    unknown name, `level` outside (0, 1), bad `step`/`max_points`, `sigma2 <= 0`,
    `sigma2=None` with residuals that vanish at the optimum, or a model that fails
    at the optimum.
    """
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}.")
    if not (step > 0 and int(max_points) == max_points and max_points >= 1):
        raise ValueError(f"step must be > 0 and max_points an integer >= 1, got {step!r}, "
                         f"{max_points!r}.")
    if sigma2 is not None and not float(sigma2) > 0:
        raise ValueError(f"sigma2 must be > 0 (or None to estimate it), got {sigma2!r}.")
    spec = make_spec(params, free, kinds)
    params = jax.tree.map(lambda x: jnp.asarray(x, dtype=float), params)
    scales = real_scales(params, spec)
    labels = spec.labels()
    names = labels if names is None else (
        [n.strip() for n in names.split(",")] if isinstance(names, str) else list(names))
    unknown = [n for n in names if n not in labels]
    if unknown:
        raise ValueError(f"cannot profile {unknown}: the free parameters are {labels}.")
    ctx = host_arrays((params, scales, jnp.asarray(1.0)))
    problem = _Problem(evaluator(residuals, spec, jac_mode), ctx, data)
    z0 = np.asarray(pack(params, spec, scales), dtype=float)
    r, jac = problem(z0)
    if r is None:
        raise ValueError("the residuals are not finite at params; profile needs a fit.")
    if r.ndim == 0:
        raise ValueError("profile needs a vector of residuals, not a scalar loss.")
    n, p = jac.shape
    if n <= p:
        raise ValueError(f"need more residuals than free parameters, got n={n}, p={p}.")
    z_hat, rss_min = _minimise(problem, z0, np.ones(p, bool))
    r, jac = problem(z_hat)
    known = sigma2 is not None
    s2 = float(sigma2) if known else rss_min / (n - p)
    if not s2 > 0:
        raise ValueError("the residuals vanish at the optimum, so the noise level cannot be "
                         "estimated from them; pass sigma2= (1 for residuals in noise units).")
    crit = _threshold(level, n - p, known)
    # Gauss--Newton standard errors of z at the polished optimum.
    cov_z = s2 * np.linalg.pinv(jac.T @ jac)
    se_z = np.sqrt(np.abs(np.diag(cov_z)))

    def natural(z):
        return np.asarray(natural_values(jnp.asarray(z), spec, scales))

    from .._internal._progress import progress_bar

    out = {}
    bar = progress_bar(2 * int(max_points) * len(names), "profile", progress, leave=False)
    for name in names:
        i = labels.index(name)
        move = np.arange(p) != i
        h = step * se_z[i] if np.isfinite(se_z[i]) and se_z[i] > 0 else step
        points = [(z_hat[i], 0.0, z_hat.copy())]
        ends = []
        for sign in (-1.0, 1.0):
            z, end = z_hat.copy(), sign * np.inf
            prev_t, prev_d = z_hat[i], 0.0
            for k in range(1, int(max_points) + 1):
                z = z.copy()
                z[i] = z_hat[i] + sign * k * h
                z, rss = _minimise(problem, z, move)
                bar.update(1)
                bar.set_postfix(name=name, D=f"{(rss - rss_min) / s2:.3g}")
                d = (rss - rss_min) / s2
                points.append((z[i], d, z.copy()))
                if d >= crit:
                    # sqrt(D) is linear in theta for a linear model: interpolate there.
                    a, b = np.sqrt(max(prev_d, 0.0)), np.sqrt(d)
                    end = prev_t + (z[i] - prev_t) * (np.sqrt(crit) - a) / (b - a)
                    break
                prev_t, prev_d = z[i], d
            ends.append(end)
        points.sort(key=lambda q: q[0])
        zs = np.array([q[2] for q in points])
        nat = np.array([natural(zz) for zz in zs])
        lo_hi = []
        for e in ends:
            zz = z_hat.copy()
            zz[i] = e
            lo_hi.append(float(natural(zz)[i]))  # an infinite end maps to its bound
        gn = []
        for sign in (-1.0, 1.0):
            zz = z_hat.copy()
            zz[i] += sign * np.sqrt(crit) * se_z[i]
            gn.append(float(natural(zz)[i]))
        stat = np.array([q[1] for q in points])
        out[name] = Profile(
            name=name, value=float(natural(z_hat)[i]), grid=nat[:, i], statistic=stat,
            others=nat, threshold=crit, interval=tuple(sorted(lo_hi)),
            gn_interval=tuple(sorted(gn)), min_lower=float(np.min(stat)),
        )
    bar.close()
    return ProfileResult(profiles=out, level=float(level), sigma2=s2, known_noise=known,
                         dof=n - p)
