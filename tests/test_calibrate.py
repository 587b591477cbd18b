"""The generic fit machinery on closed-form models: transforms, L-BFGS fit, multi-start,
batched refits and the Gauss--Newton covariance (against OLS and refit spread)."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from tendax import calibrate as cal


class Decay(eqx.Module):
    A: float = 2.0
    k: float = 0.7
    w: float = 3.0


def damped_cosine(p, d):
    """Residuals of `A exp(-k t) cos(w t)` against `d["y"]` (module level: hashable)."""
    return p.A * jnp.exp(-p.k * d["t"]) * jnp.cos(p.w * d["t"]) - d["y"]


T = np.linspace(0.0, 5.0, 60)
TRUE = Decay()
SIGMA = 0.02
CLEAN = np.asarray(damped_cosine(TRUE, {"t": T, "y": 0 * T}))
FREE = ("A", "k", "w")


def noisy(seed, size=None):
    shape = T.shape if size is None else (size,) + T.shape
    return CLEAN + SIGMA * np.random.default_rng(seed).normal(size=shape)


@pytest.mark.parametrize("kind, x", [("positive", [1e-6, 3.0, 2e7]), ("negative", [-0.19]),
                                     ("fraction", [1e-4, 0.5, 0.999]), ((2.0, 6.0), [2.5, 5.9]),
                                     ("real", [-3.0, 0.0, 4.0])])
def test_transforms_round_trip_and_stay_in_domain(kind, x):
    x = jnp.asarray(x)
    back = cal.to_natural(kind, cal.to_unconstrained(kind, x, 2.0), 2.0)
    np.testing.assert_allclose(back, x, rtol=1e-12, atol=1e-15)  # exact up to rounding
    # However far the optimiser steps, the natural value stays in the domain.
    far = cal.to_natural(kind, jnp.array([-30.0, 30.0]), 2.0)
    lo, hi = {"positive": (0, np.inf), "negative": (-np.inf, 0), "fraction": (0, 1),
              "real": (-np.inf, np.inf)}.get(kind, kind) if isinstance(kind, str) else kind
    assert np.all((far > lo) & (far < hi))


def test_fit_recovers_parameters_within_standard_errors():
    data = {"t": T, "y": noisy(0)}
    res = cal.fit(damped_cosine, Decay(A=1.5, k=1.0, w=2.9), data, free=FREE, progress=False)
    assert res.converged
    unc = res.uncertainty
    truth = np.array([TRUE.A, TRUE.k, TRUE.w])
    # 4 standard errors: a false failure has probability ~2e-4 per parameter.
    assert np.all(np.abs(res.values - truth) <= 4 * unc.stderr), (res.values, unc.stderr)
    # Noise level recovered: s^2 = RSS/(n - p) estimates SIGMA^2 within its sampling
    # error (relative sd sqrt(2/57) = 19 %; 3 sd bound).
    assert abs(unc.sigma2 / SIGMA**2 - 1) < 0.56
    assert np.all(np.diff(res.loss_history) <= 1e-12 * res.loss_history[0])  # line search
    assert isinstance(res.params, Decay) and float(res.params.A) == pytest.approx(res.values[0])


def test_covariance_matches_spread_of_refits():
    """Cov from J at one fit vs the sample covariance of 300 refits over noise."""
    B = 300
    batch = {"t": np.broadcast_to(T, (B, T.size)), "y": noisy(1, B)}
    values, losses, converged = cal.fit_batch(damped_cosine, TRUE, batch, free=FREE,
                                              progress=False)
    assert converged.all() and values.shape == (B, 3)
    unc = cal.covariance(damped_cosine, TRUE, {"t": T, "y": CLEAN}, free=FREE,
                         sigma2=SIGMA**2)
    spread = values.std(axis=0, ddof=1)
    # A sample sd of 300 draws has relative sd 1/sqrt(600) = 4 %; 15 % is ~3.5 sd plus
    # room for the curvature the linearisation ignores.
    np.testing.assert_allclose(spread, unc.stderr, rtol=0.15)
    # Sample correlations: sd ~ (1 - rho^2)/sqrt(B) <= 0.06.
    np.testing.assert_allclose(np.corrcoef(values.T), unc.corr, atol=0.15)
    # Mean of the refits is unbiased at the noise level (sd of mean = se/sqrt(B)).
    assert np.all(np.abs(values.mean(0) - [TRUE.A, TRUE.k, TRUE.w]) < 4 * spread / np.sqrt(B))


class Line(eqx.Module):
    a: float = 1.0
    b: float = -2.0


def line(p, d):
    return p.a + p.b * d["t"] - d["y"]


def test_gauss_newton_equals_ols_for_a_linear_model():
    y = 1.0 - 2.0 * T + 0.1 * np.random.default_rng(3).normal(size=T.size)
    res = cal.fit(line, Line(0.0, 1.0), {"t": T, "y": y}, free=("a", "b"),
                  kinds={"a": "real", "b": "real"}, progress=False)
    X = np.stack([np.ones_like(T), T], axis=1)
    beta, rss = np.linalg.lstsq(X, y, rcond=None)[:2]
    cov = rss[0] / (T.size - 2) * np.linalg.inv(X.T @ X)
    # A linear least-squares problem: L-BFGS lands on the OLS solution and the
    # Gauss-Newton covariance is the OLS covariance (to round-off / line-search tol).
    np.testing.assert_allclose(res.values, beta, rtol=1e-7)
    np.testing.assert_allclose(res.uncertainty.cov, cov, rtol=1e-7)


class Product(eqx.Module):
    a: float = 2.0
    b: float = 3.0


def product(p, d):
    return p.a * p.b * d["t"] - d["y"]


def test_unidentifiable_pair_is_reported():
    unc = cal.covariance(product, Product(), {"t": T, "y": 6.0 * T + 0.01 * np.sin(7 * T)},
                         free=("a", "b"))
    # Only a*b is seen: in log space J's columns are equal, J^T J is singular.
    assert np.all(np.isinf(unc.stderr))
    assert set(unc.unidentified()) == {"a", "b"}
    assert unc.condition > 1e12  # s_min is round-off: ~1e-16 relative


def test_positive_parameter_never_leaves_its_range():
    # The data want a negative amplitude; in log space the fit can only shrink A to 0+.
    data = {"t": T, "y": -CLEAN}
    res = cal.fit(damped_cosine, TRUE, data, free=("A",), steps=60, progress=False)
    assert 0 < float(res.params.A) < 1e-3
    assert np.all(np.isfinite(res.loss_history))


def test_bounded_parameter_stays_inside_bounds():
    data = {"t": T, "y": noisy(4)}
    res = cal.fit(damped_cosine, Decay(k=0.9), data, free=("k",), kinds={"k": (0.8, 1.5)},
                  steps=60, progress=False)
    # The optimum k = 0.7 lies below the bound: the fit presses against 0.8 from inside.
    assert 0.8 < float(res.params.k) < 0.8 + 1e-3


class Sine(eqx.Module):
    w: float = 3.0


def sine(p, d):
    return jnp.sin(p.w * d["t"]) - d["y"]


def test_multistart_escapes_a_local_minimum():
    t = np.linspace(0.0, 10.0, 200)
    data = {"t": t, "y": np.sin(3.0 * t)}
    multi = cal.multistart(sine, Sine(w=1.2), data, free=("w",), n_starts=24, spread=0.6,
                           progress=False)
    # Start 0 is params0 itself, i.e. the single fit: it ends in a side lobe.
    assert multi.start_losses[0] > 1.0
    assert abs(float(multi.params.w) - 3.0) < 1e-6  # exact data: the global optimum
    assert multi.start_losses.shape == (24,) and multi.best_start != 0
    assert multi.loss == pytest.approx(np.min(multi.start_losses), abs=1e-12)
    assert multi.loss < 1e-10


def test_other_optax_optimizer_and_scalar_loss():
    data = {"t": T, "y": noisy(5)}
    g = np.exp(-TRUE.k * T) * np.cos(TRUE.w * T)
    best_A = np.sum(g * data["y"]) / np.sum(g * g)  # linear least squares in A

    def loss(p, d):
        return 0.5 * jnp.sum(damped_cosine(p, d) ** 2)

    adam = cal.fit(loss, Decay(A=1.8), data, free=("A",), optimizer=optax.adam(0.02),
                   steps=400, ftol=0.0, gtol=1e-7, progress=False)
    assert adam.uncertainty is None  # a scalar loss has no residual Jacobian
    # Adam reaches the minimiser of this convex 1-D problem to 1e-5 relative.
    assert float(adam.params.A) == pytest.approx(best_A, rel=1e-5)


def test_bad_arguments():
    data = {"t": T, "y": CLEAN}
    with pytest.raises(ValueError, match="has no field 'q'"):
        cal.fit(damped_cosine, TRUE, data, free=("q",), progress=False)
    with pytest.raises(ValueError, match="lists a field twice"):
        cal.fit(damped_cosine, TRUE, data, free=("A", "A"), progress=False)
    with pytest.raises(ValueError, match="outside the domain of kind 'fraction'"):
        cal.fit(damped_cosine, TRUE, data, free=("A",), kinds={"A": "fraction"},
                progress=False)
    with pytest.raises(ValueError, match="must be one of"):
        cal.fit(damped_cosine, TRUE, data, free=("A",), kinds={"A": "log"}, progress=False)
    with pytest.raises(ValueError, match="steps must be"):
        cal.fit(damped_cosine, TRUE, data, free=("A",), steps=0, progress=False)
    with pytest.raises(ValueError, match="not finite"):
        cal.fit(damped_cosine, TRUE, {"t": T, "y": CLEAN * np.nan}, free=("A",),
                progress=False)


def fragile(p, d):
    """A model that raises at run time beyond A = 2.5 (like a solver meeting NaN)."""
    return eqx.error_if(damped_cosine(p, d), p.A > 2.5, "model blew up")


def test_model_failing_at_run_time():
    data = {"t": T, "y": CLEAN}
    # At the start: a clear ValueError, not a crash inside the optimiser.
    with pytest.raises(ValueError, match="loss at the start is not finite"):
        cal.fit(fragile, Decay(A=3.0), data, free=("A",), progress=False)
    # Trial points beyond 2.5 read as +inf: the line search backs off and the fit still
    # reaches the exact optimum A = 2 (noise-free data).
    res = cal.multistart(fragile, Decay(A=1.0), data, free=("A",), n_starts=4, spread=1.5,
                         seed=1, progress=False)
    assert float(res.params.A) == pytest.approx(2.0, rel=1e-6)


def test_importing_calibrate_changes_no_process_wide_logging():
    # The quieting filter of failed-callback logs is installed only while a fit
    # evaluates its model, not by the import (a fresh interpreter: nothing imported yet).
    import subprocess
    import sys

    code = ("import logging, tendax.calibrate; "
            "print(len(logging.getLogger('jax._src.callback').filters))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "0", out.stdout + out.stderr
