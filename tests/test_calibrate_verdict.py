"""Goodness-of-fit verdict, convergence reasons and start designs on closed-form models
(cheap): the runs test and chi-square tail against independent computations, the
verdict of a right, a wrong and an exact fit."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from tendax import calibrate as cal


def test_runs_test_by_hand_and_under_the_null():
    # + + - - - + -: 4 runs, n1 = 3, n2 = 4, n = 7: E = 1 + 24/7, Var = 24 (24 - 7)/(49 * 6).
    runs, z, p = cal.runs_test([np.array([1.0, 2.0, -1.0, -3.0, -0.5, 4.0, -2.0])])
    mean, var = 1 + 24 / 7, 24 * 17 / (49 * 6)
    assert runs == 4 and z == pytest.approx((4 - mean) / np.sqrt(var), rel=1e-12)
    # Under the null the z statistic is ~N(0, 1): 2000 white-noise records of 200, with two
    # channels each. Mean sd 1/sqrt(2000) = 0.022 (5 sd bound); sd within 10 %.
    rng = np.random.default_rng(0)
    zs = np.array([cal.runs_test(rng.normal(size=(2, 200)))[1] for _ in range(2000)])
    assert abs(zs.mean()) < 0.11 and abs(zs.std() - 1) < 0.1
    # A smooth misfit (a sine) has far too few runs.
    assert cal.runs_test([np.sin(np.linspace(0, 6, 200))])[2] < 1e-20


def test_chi2_tail_matches_scipy():
    from scipy import stats

    for x, dof in [(3.0, 2), (401.0, 401), (480.0, 401), (20.0, 5)]:
        assert cal._verdict.chi2_sf(x, dof) == pytest.approx(stats.chi2.sf(x, dof), rel=1e-9)


class Decay(eqx.Module):
    A: float = 2.0
    k: float = 0.7
    w: float = 3.0


def scaled(p, d):
    """`A exp(-k t) cos(w t)` residuals divided by the noise level (module level)."""
    return (p.A * jnp.exp(-p.k * d["t"]) * jnp.cos(p.w * d["t"]) - d["y"]) / d["sigma"]


T = np.linspace(0.0, 5.0, 120)
SIGMA = 0.02
CLEAN = 2.0 * np.exp(-0.7 * T) * np.cos(3.0 * T)


def test_verdict_of_right_wrong_and_exact_fits():
    y = CLEAN + SIGMA * np.random.default_rng(1).normal(size=T.size)
    data = {"t": T, "y": y, "sigma": np.float64(SIGMA)}
    good = cal.fit(scaled, Decay(A=1.6, k=0.9), data, free=("A", "k"), noise_known=True,
                   progress=False)
    assert good.converged and good.fit_ok, good.summary()
    v = good.verdict
    # chi^2 = sum r^2 of residuals divided by sigma: the loss times 2.
    assert v.chi2 == pytest.approx(2 * good.loss, rel=1e-9) and v.n == T.size and v.p == 2
    assert v.reduced_chi2 == pytest.approx(v.chi2 / (T.size - 2))
    # w held 10 % off: the optimiser converges, the residuals say the model is wrong.
    wrong = cal.fit(scaled, Decay(A=1.6, k=0.9, w=3.3), data, free=("A", "k"),
                    noise_known=True, progress=False)
    assert wrong.converged and not wrong.fit_ok
    assert wrong.verdict.reduced_chi2 > 10 and "chi^2" in wrong.verdict.reason
    # Noise level not stated: relative RMS and R^2; exact data fit to ~0.
    exact = cal.fit(scaled, Decay(A=1.6, k=0.9), {"t": T, "y": CLEAN, "sigma": np.float64(1)},
                    free=("A", "k"), progress=False)
    # Converged once the Gauss-Newton step is below xtol = 1e-6 (relative, in log A, log
    # k): the residuals are then ~1e-6 of the data or less (measured 3e-8).
    assert exact.converged and exact.fit_ok and exact.verdict.rel_rms < 1e-6
    assert exact.verdict.chi2 is None and "exact" in exact.verdict.reason
    # The summary names both questions.
    assert "converged: True" in exact.summary() and "fit_ok: True" in exact.summary()


def test_start_design_fills_the_box_in_log_space():
    spec = cal._transforms.make_spec(Decay(), ("A", "k"))
    scales = cal._transforms.real_scales(Decay(), spec)
    z0 = np.asarray(cal._transforms.pack(Decay(), spec, scales))
    zs = cal.start_design(spec, scales, z0, 9, bounds={"A": (0.5, 8.0)}, seed=3)
    assert zs.shape == (9, 2) and np.array_equal(zs[0], z0)
    # Latin hypercube: one start in each of 8 equal slices of log A in [log 0.5, log 8].
    u = (zs[1:, 0] - np.log(0.5)) / (np.log(8.0) - np.log(0.5))
    assert sorted(np.floor(u * 8).astype(int)) == list(range(8))
    # k unbounded: z0 +- 2 spread (spread = 1).
    assert np.all(np.abs(zs[1:, 1] - z0[1]) <= 2.0)
    sob = cal.start_design(spec, scales, z0, 8, bounds={"A": (0.5, 8.0)}, design="sobol")
    assert np.all((sob[1:, 0] > np.log(0.5)) & (sob[1:, 0] < np.log(8.0)))
    with pytest.raises(ValueError, match="design must be one of"):
        cal.start_design(spec, scales, z0, 4, design="grid")
    with pytest.raises(ValueError, match="inside the domain"):
        cal.start_design(spec, scales, z0, 4, bounds={"A": (-1.0, 2.0)})


def test_verdict_refuses_empty_or_ragged_residuals():
    with pytest.raises(ValueError, match="non-empty residual vector"):
        cal.fit_verdict(np.zeros(0), 1, noise_known=True)
    with pytest.raises(ValueError, match="multiple of n_channels = 2; got 5"):
        cal.fit_verdict(np.ones(5), 1, noise_known=True, n_channels=2)
