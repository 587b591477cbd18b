"""Profile likelihood (`tendax.calibrate.profile`): exact on a linear-Gaussian problem
(the classical z and t intervals), wider than Gauss--Newton's on the tendon law's
near-degenerate direction, and its inner re-optimisation checked against scipy."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import optimize, stats

import tendax
from tendax import calibrate as cal
from tendax.calibrate._covariance import evaluator, host_arrays
from tendax.calibrate._transforms import make_spec, real_scales


class Line(eqx.Module):
    a: float = 1.0
    b: float = 2.0
    c: float = -0.5


def quadratic(p, d):
    """Residuals of `a + b x + c x^2` in units of the noise level (module level)."""
    x = d["x"]
    return (p.a + p.b * x + p.c * x**2 - d["y"]) / d["sigma"]


N, SIGMA = 20, 0.1
X = np.linspace(0.0, 1.0, N)
DESIGN = np.stack([np.ones(N), X, X**2], axis=1)
Y = DESIGN @ np.array([1.0, 2.0, -0.5]) + SIGMA * np.random.default_rng(0).normal(size=N)
DATA = {"x": X, "y": Y, "sigma": np.asarray(SIGMA)}
REAL = {k: "real" for k in "abc"}  # x = scale * z: linear in z, so the problem stays linear


@pytest.mark.parametrize("known", [True, False])
def test_linear_gaussian_profile_equals_the_analytic_interval(known):
    # Start away from the optimum: profile polishes it first.
    res = cal.profile(quadratic, Line(a=1.3, b=1.5, c=0.2), DATA, free="a,b,c", kinds=REAL,
                      sigma2=1.0 if known else None)
    beta, rss = np.linalg.lstsq(DESIGN, Y, rcond=None)[:2]
    xtx_inv = np.linalg.inv(DESIGN.T @ DESIGN)
    if known:  # beta +- z_0.975 sigma sqrt((X'X)^-1_ii)
        half = stats.norm.ppf(0.975) * SIGMA * np.sqrt(np.diag(xtx_inv))
    else:  # beta +- t_{n-p, 0.975} s sqrt((X'X)^-1_ii)
        s2 = float(rss[0]) / (N - 3)
        half = stats.t.ppf(0.975, N - 3) * np.sqrt(s2 * np.diag(xtx_inv))
        assert res.sigma2 == pytest.approx(s2 / SIGMA**2, rel=1e-9)
    for i, name in enumerate("abc"):
        prof = res[name]
        assert prof.value == pytest.approx(beta[i], abs=1e-9)
        # Interpolating sqrt(D) is exact for a linear model: round-off only.
        np.testing.assert_allclose(prof.interval, [beta[i] - half[i], beta[i] + half[i]],
                                   rtol=1e-6)
        np.testing.assert_allclose(prof.gn_interval, prof.interval, rtol=1e-6)
        # Along the walk D is the exact parabola (theta - beta)^2 / var.
        var = half[i] ** 2 / prof.threshold
        np.testing.assert_allclose(prof.statistic, (prof.grid - beta[i]) ** 2 / var, atol=1e-8)
    assert ("chi2_1" if known else f"F(1, {N - 3})") in res.summary()


def test_unclosed_profile_and_bad_arguments():
    # Two steps of 0.1 se cannot reach D = 3.84: the ends are reported as unbounded.
    res = cal.profile(quadratic, Line(), DATA, free="a,b,c", kinds=REAL, names="b",
                      sigma2=1.0, step=0.1, max_points=2)
    assert res["b"].interval == (-np.inf, np.inf) and len(res["b"].grid) == 5
    with pytest.raises(ValueError, match=r"cannot profile \['d'\]"):
        cal.profile(quadratic, Line(), DATA, free="a,b,c", kinds=REAL, names=["d"])
    with pytest.raises(ValueError, match="level must be in"):
        cal.profile(quadratic, Line(), DATA, free="a,b,c", kinds=REAL, level=95)


# ----------------------------------------------------------------- tendon law


FREE = ("r_a", "r_f", "E_hat")


@pytest.fixture(scope="module")
def tendon_profile():
    # The noise-free record with a stated noise level of 5 % of the stress RMS: the
    # optimum is the truth, so the comparison does not hinge on one noise draw. The
    # record is the residual model's own prediction (r at y = 0, scale 1), through the
    # executable the profile then reuses: one compile of the forward-mode solve
    # (tests/test_calibrate_models.py checks that model against stress_strain).
    true = tendax.TendonParams.cat_soleus()
    eps = np.linspace(0.002, 0.06, 30)
    residuals = cal.TendonResiduals(kind="stress")
    spec = make_spec(true, FREE)
    ctx = host_arrays((true, real_scales(true, spec), jnp.asarray(1.0)))
    rj = evaluator(residuals, spec, None).rj
    z_true = np.log([true.r_a, true.r_f, true.E_hat])
    clean = np.asarray(rj(z_true, ctx, {"x": eps, "y": 0 * eps, "scale": np.asarray(1.0)})[0])
    sig = 0.05 * np.sqrt(np.mean(clean**2))
    kind, data = cal.tendon_data({"strain": eps, "stress": clean}, noise=sig)
    assert kind == "stress"
    res = cal.profile(residuals, true, data, free=FREE, names=["E_hat"], sigma2=1.0,
                      step=1.0, max_points=6)
    return true, lambda z: rj(z, ctx, data), res


def test_tendon_profile_is_wider_than_gauss_newton(tendon_profile):
    true, _, res = tendon_profile
    prof = res["E_hat"]
    assert prof.value == pytest.approx(true.E_hat, rel=1e-6)  # noise-free: optimum = truth
    assert prof.min_lower > -1e-6
    # Along the valley (r_a, r_f, E_hat correlated at 0.99) the loss is flatter towards
    # stiff fibrils than the quadratic bowl of Gauss--Newton. Measured: profile
    # [6.58e8, 2.26e9] Pa against Gauss--Newton [5.83e8, 1.72e9] Pa, width ratio 1.41,
    # upper end 1.32x higher. Margins: ratio >= 1.25, upper end >= 1.2x.
    assert prof.width_ratio >= 1.25, res.summary()
    assert prof.interval[1] >= 1.2 * prof.gn_interval[1], res.summary()


def test_tendon_profile_end_reoptimised_by_scipy(tendon_profile):
    # Independent inner optimiser: at the profile's upper end, scipy's least_squares
    # (trust-region reflective) re-optimises log r_a, log r_f from the truth (not from
    # the walk) and must find D = chi2_1(0.95) = 3.84, up to the linear interpolation
    # of sqrt(D) between grid points 1 se apart (measured |error| < 0.05).
    true, rj, res = tendon_profile
    log_e = np.log(res["E_hat"].interval[1])

    def r_and_j(w):
        r, jac = rj(np.array([w[0], w[1], log_e]))
        return np.asarray(r), np.asarray(jac)[:, :2]

    sol = optimize.least_squares(lambda w: r_and_j(w)[0], np.log([true.r_a, true.r_f]),
                                 jac=lambda w: r_and_j(w)[1], xtol=1e-12, ftol=1e-12,
                                 gtol=1e-12)
    d = float(np.sum(sol.fun**2))  # RSS_min = 0 for the noise-free record
    assert d == pytest.approx(stats.chi2.ppf(0.95, 1), abs=0.1), d
