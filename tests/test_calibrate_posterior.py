"""NUTS posterior (`tendax.calibrate.sample_posterior`) against analytic posteriors of
linear-Gaussian problems: one declared forward-mode (the custom-VJP gradient path of the
ready-made residual models), one with the noise level integrated out (multivariate t);
the gradient of the potential through a diffrax solve; and the corner plot."""

import dataclasses

import diffrax
import equinox as eqx
import jax.numpy as jnp
import numpy as np
import numpyro  # noqa: F401 - the `bayes` extra, part of the `test` extra: CI runs this
import pytest

from tendax import calibrate as cal


class Rates(eqx.Module):
    a: float = 1.0
    b: float = 2.0
    c: float = -0.5


N, SIGMA = 20, 0.1
T = np.linspace(0.05, 1.0, N)
# y' = a + b t + c t^2, y(0) = 0  =>  y(t) = a t + b t^2/2 + c t^3/3: linear in (a, b, c).
DESIGN = np.stack([T, T**2 / 2, T**3 / 3], axis=1)
TRUE = np.array([1.0, 2.0, -0.5])
Y = DESIGN @ TRUE + SIGMA * np.random.default_rng(3).normal(size=N)
DATA = {"t": T, "y": Y, "sigma": np.asarray(SIGMA)}
REAL = {k: "real" for k in "abc"}  # z = x / |x0|: flat in z is flat in x
DRAWS, CHAINS = 500, 2


@dataclasses.dataclass(frozen=True)
class ODEResiduals(cal.AbstractResiduals):
    """Residuals of the diffrax solve of `y' = a + b t + c t^2` in noise units."""

    jac_mode = "forward"

    def __call__(self, p, d):
        # Tsit5 (order 5) integrates a cubic exactly: the model is linear up to round-off.
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(lambda t, y, q: q.a + q.b * t + q.c * t**2), diffrax.Tsit5(),
            0.0, 1.0, 0.05, jnp.asarray(0.0), args=p, saveat=diffrax.SaveAt(ts=d["t"]),
            adjoint=diffrax.ForwardMode(),
        )
        return (sol.ys - d["y"]) / d["sigma"]


def quadratic_noise_free_units(p, d):
    """The same closed-form model, residuals in data units (the noise is unknown)."""
    t = d["t"]
    return p.a * t + p.b * t**2 / 2 + p.c * t**3 / 3 - d["y"]


@dataclasses.dataclass(frozen=True)
class ForwardResiduals(cal.AbstractResiduals):
    """The closed-form model in noise units, declared forward-mode like the ready-made
    residuals: NUTS differentiates it by the custom VJP (`J^T ct`, `J` by
    `jax.linearize`), as it does through their diffrax solves."""

    jac_mode = "forward"

    def __call__(self, p, d):
        return quadratic_noise_free_units(p, d) / d["sigma"]


def _check(post, mean, cov):
    # Monte-Carlo error: the mean of ESS effective draws has sd sd/sqrt(ESS), a sample
    # sd a relative sd of ~0.8/sqrt(ESS) (0.71 for a normal, a little more for the
    # t_17 tails); 4-sigma bounds with numpyro's ESS (measured 800-1100 of 1000).
    sd = np.sqrt(np.diag(cov))
    assert post.divergences == 0 and np.all(post.r_hat < 1.02), post.summary()
    assert np.all(post.ess > 300), post.summary()
    assert np.all(np.abs(post.mean - mean) <= 4 * sd / np.sqrt(post.ess)), post.summary()
    np.testing.assert_allclose(post.sd, sd, rtol=4 * 0.8 / np.sqrt(post.ess.min()))
    corr = cov / np.outer(sd, sd)
    # Correlations (|rho| up to 0.98 here): sample error (1 - rho^2)/sqrt(ESS) < 0.04.
    np.testing.assert_allclose(np.corrcoef(post.flat.T), corr, atol=0.1)


def test_nuts_matches_the_gaussian_posterior():
    post = cal.sample_posterior(ForwardResiduals(), Rates(), DATA, free="a,b,c", kinds=REAL,
                                num_warmup=300, num_samples=DRAWS, num_chains=CHAINS,
                                progress=False)
    # Flat prior, known noise: N(beta_hat, sigma^2 (X'X)^-1).
    beta = np.linalg.lstsq(DESIGN, Y, rcond=None)[0]
    cov = SIGMA**2 * np.linalg.inv(DESIGN.T @ DESIGN)
    assert post.samples.shape == (CHAINS, DRAWS, 3) and post.known_noise
    _check(post, beta, cov)
    q = post.quantile([0.025, 0.975])
    assert q.shape == (2, 3) and "divergences" in post.summary()


def test_potential_gradient_through_diffrax():
    """NUTS sees the model only through `-log p` and its gradient: through the diffrax
    solve (custom VJP of the forward-mode solve) both equal the closed form's, off the
    optimum, so the sampler above, run on the closed form, samples the diffrax model's
    posterior. (A NUTS run through the solve itself costs minutes of compilation on CPU:
    measured 218 s for 30 + 30 draws at load ~12 on 2 cores, against 105 s for the
    2 x 800 draws of the closed-form run.)"""
    import jax

    from tendax._internal._errors import runtime_checks
    from tendax.calibrate import _posterior as po
    from tendax.calibrate import _transforms as tr

    spec = tr.make_spec(Rates(), ("a", "b", "c"), REAL)
    params = jax.tree.map(lambda x: jnp.asarray(x, dtype=float), Rates())
    scales = tr.real_scales(params, spec)
    data = jax.tree.map(jnp.asarray, DATA)
    z = tr.pack(params, spec, scales) * 1.3  # off the optimum in every coordinate

    def value_and_grad(model):
        _, r = po._residual_fn(model, spec, params, scales, data, "forward")
        # Traced as `sample_posterior` traces its potential (checks as NaN): no host
        # callback, so the persistent cache keeps the program.
        with runtime_checks(False):
            return jax.jit(jax.value_and_grad(lambda zz: 0.5 * r(zz) @ r(zz)))(z)

    v_ode, g_ode = value_and_grad(ODEResiduals())
    v_ref, g_ref = value_and_grad(ForwardResiduals())
    # Tsit5 integrates the cubic exactly: equal up to round-off.
    np.testing.assert_allclose(v_ode, v_ref, rtol=1e-10)
    np.testing.assert_allclose(g_ode, g_ref, rtol=1e-9, atol=1e-9 * np.max(np.abs(g_ref)))


def test_nuts_with_the_noise_integrated_out_matches_the_t_posterior():
    post = cal.sample_posterior(quadratic_noise_free_units, Rates(), DATA, free="a,b,c",
                                kinds=REAL, sigma2=None, num_warmup=300,
                                num_samples=DRAWS, num_chains=CHAINS, seed=1,
                                progress=False)
    # Jeffreys prior on sigma: multivariate t_nu(beta_hat, s^2 (X'X)^-1), nu = n - p,
    # covariance nu / (nu - 2) s^2 (X'X)^-1.
    beta, rss = np.linalg.lstsq(DESIGN, Y, rcond=None)[:2]
    nu = N - 3
    cov = nu / (nu - 2) * float(rss[0]) / nu * np.linalg.inv(DESIGN.T @ DESIGN)
    assert not post.known_noise
    _check(post, beta, cov)


def test_bad_arguments():
    with pytest.raises(ValueError, match="num_samples must be an integer >= 1"):
        cal.sample_posterior(quadratic_noise_free_units, Rates(), DATA, free="a", kinds=REAL,
                             num_samples=0)
    with pytest.raises(ValueError, match="sigma2 must be > 0"):
        cal.sample_posterior(quadratic_noise_free_units, Rates(), DATA, free="a", kinds=REAL,
                             sigma2=-1.0)


def test_corner_plot(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from tendax.plot import plot_corner, plot_profile

    rng = np.random.default_rng(0)
    draws = rng.normal(size=(2, 50, 2))
    post = cal.Posterior(names=["a", "b"], samples=draws, z_samples=draws,
                         r_hat=np.ones(2), ess=np.full(2, 100.0), divergences=0,
                         accept_prob=0.9, known_noise=True)
    grid = np.linspace(-2.0, 2.0, 9)
    prof = cal.Profile(name="a", value=0.0, grid=grid, statistic=grid**2,
                       others=np.zeros((9, 2)), threshold=3.84, interval=(-1.96, 1.96),
                       gn_interval=(-1.96, 1.96), min_lower=0.0)
    result = cal.ProfileResult(profiles={"a": prof}, level=0.95, sigma2=1.0,
                               known_noise=True, dof=10)
    unc = cal.covariance_from_jacobian(np.zeros(5), np.eye(5, 2), np.ones(2), np.zeros(2),
                                       ["a", "b"], log_scale=[False, False], sigma2=1.0)
    fig = plot_corner(post, uncertainty=unc, profile=result, truths=[0.0, 0.0],
                      path=tmp_path / "corner.png")
    assert len(fig.axes) == 4 and (tmp_path / "corner.png").stat().st_size > 0
    fig = plot_profile(result, path=tmp_path / "profile.png")
    assert len(fig.axes) == 1 and (tmp_path / "profile.png").stat().st_size > 0
