"""Ready-made fits: synthetic data from known parameters plus noise, fitted from a
perturbed start, must come back within the reported standard errors; the tendon fit's
covariance is checked against the spread of refits over noise realisations."""

import equinox as eqx
import numpy as np
import pytest

import tendax
from tendax import calibrate as cal

NOISE = 0.01  # noise sd as a fraction of each channel's RMS
K_SE = 4.0  # |fit - truth| <= 4 se: a false failure has probability ~6e-5 per parameter


def _noisy(clean, seed, frac=NOISE):
    sig = frac * np.sqrt(np.mean(np.square(clean), axis=0))
    return clean + sig * np.random.default_rng(seed).normal(size=clean.shape), sig


def _within_se(res, truth):
    unc = res.uncertainty
    err = np.abs(res.values - np.asarray(truth))
    assert np.all(err <= K_SE * unc.stderr), (unc.summary(), truth)
    # Noise passed in: the scaled residual variance estimates 1. sd of s^2 is
    # sqrt(2/dof) (<= 0.3 here); 3 sd bound.
    assert abs(unc.sigma2 - 1) < 3 * np.sqrt(2 / unc.dof)


# ----------------------------------------------------------------- string


@pytest.fixture(scope="module")
def string_case():
    true = tendax.StringParams()
    ts = np.linspace(0.0, 1.0, 41)
    sol = tendax.string.simulate(true, 1.5, 1.0, ts=ts)  # rtol 1e-8, atol 1e-10
    clean = np.asarray(sol.ys[:, :2])
    obs, sig = _noisy(clean, 0)
    return true, ts, clean, {"t": ts, "X1": obs[:, 0], "X2": obs[:, 1]}, sig


def test_string_residual_model_matches_simulate(string_case):
    true, ts, clean, _, _ = string_case
    d = cal.string_data({"t": ts, "X1": clean[:, 0], "X2": clean[:, 1]}, freq=1.5)
    pred = np.asarray(cal.StringResiduals(rtol=1e-8, atol=1e-10).predict(true, d))
    # The forward-mode solve is simulate's: equal to the solver tolerance (measured
    # 8.7e-8 of the peak at rtol 1e-8).
    np.testing.assert_allclose(pred, clean, atol=1e-6 * np.max(np.abs(clean)))


def test_string_fit_recovers_E_and_eta(string_case):
    true, _, _, data, sig = string_case
    start = tendax.StringParams(E=26e6, eta=15e7)  # +30 %, -25 %
    res = cal.fit_string(data, start, free=("E", "eta"), freq=1.5, noise=sig, progress=False)
    assert res.converged and res.loss < 1e-3 * res.loss_history[0]
    _within_se(res, [true.E, true.eta])
    assert isinstance(res.params, tendax.StringParams) and float(res.params.M) == 2.0


# ----------------------------------------------------------------- tendon


@pytest.fixture(scope="module")
def tendon_case():
    true = tendax.TendonParams.cat_soleus()
    eps = np.linspace(0.002, 0.06, 30)
    clean = np.asarray(tendax.tendon.stress_strain(true, eps).sigma_t)
    return true, eps, clean


TENDON_START = dict(r_a=0.09, r_f=3e-6, E_hat=1.3e9)


def test_tendon_stress_strain_fit_and_refit_spread(tendon_case):
    true, eps, clean = tendon_case
    truth = np.array([true.r_a, true.r_f, true.E_hat])
    obs, sig = _noisy(clean, 1)
    res = cal.fit_tendon({"strain": eps, "stress": obs},
                         tendax.TendonParams.cat_soleus(**TENDON_START), noise=sig,
                         progress=False)
    assert res.converged
    _within_se(res, truth)
    # Refits over 16 noise realisations: their spread is the sampling distribution the
    # Gauss-Newton covariance claims. (r_a, r_f, E_hat are correlated at |rho| ~ 0.99
    # here, and along that thin valley the linearisation is least exact; measured
    # sample correlations come out 0.96-0.99, so they get a loose 0.1 bound.)
    fits = []
    for seed in range(100, 116):
        obs_k, _ = _noisy(clean, seed)
        fits.append(cal.fit_tendon({"strain": eps, "stress": obs_k}, res.params, noise=sig,
                                   uncertainty=False, progress=False).values)
    fits = np.asarray(fits)
    # sd of a 16-sample sd is ~18 %: a 3-sd bound is 55 %.
    np.testing.assert_allclose(fits.std(axis=0, ddof=1), res.uncertainty.stderr, rtol=0.55)
    np.testing.assert_allclose(np.corrcoef(fits.T), res.uncertainty.corr, atol=0.1)
    # The refits scatter around the truth: mean within 4 sd of the mean.
    assert np.all(np.abs(fits.mean(0) - truth) < 4 * res.uncertainty.stderr / 4)


# The force--stiffness fit ([M12, Fig. 2] data) runs in notebooks/04_calibration.ipynb,
# executed by tests/test_calibrate_cli.py, with the same 4-se check.


def test_tendon_fit_bad_columns():
    with pytest.raises(ValueError, match="strain \\[-\\], stress"):
        cal.fit_tendon({"x": np.arange(3.0), "y": np.arange(3.0)}, progress=False)


# ----------------------------------------------------------------- muscle-tendon unit


@pytest.fixture(scope="module")
def mtu_case():
    true = cal.MTUParams.cat_soleus()
    ts = np.linspace(0.0, 1.0, 41)
    fec = tendax.mtu.fixed_end_contraction(true.muscle, true.tendon, t1=1.0, ts=ts)
    return true, ts, np.asarray(fec.tendon_force)


def test_mtu_residual_model_matches_fixed_end_contraction(mtu_case):
    true, ts, clean = mtu_case
    # Residuals of the noise-free trace at the true parameters, in units of 1e-5 of the
    # peak (the first loss of a one-step fit reuses the fit's compiled model): the
    # forward-mode solve of the same unit with the fit's solver agrees with
    # fixed_end_contraction to their rtol (1e-8), far below 1e-5 of the peak.
    unit = 1e-5 * np.max(clean)
    res = cal.fit_mtu({"t": ts, "force": clean}, true, noise=unit, steps=1,
                      uncertainty=False, progress=False)
    rms = np.sqrt(2 * res.loss_history[0] / ts.size)
    assert rms < 1.0, rms


def test_mtu_fit_recovers_F_max_and_eta_t(mtu_case):
    true, ts, clean = mtu_case
    obs, sig = _noisy(clean, 3)
    start = eqx.tree_at(lambda p: (p.muscle.F_max, p.tendon.eta_t), true, (30.0, 6.0))
    res = cal.fit_mtu({"t": ts, "force": obs}, start, noise=sig, progress=False)
    assert res.converged
    _within_se(res, [true.muscle.F_max, true.tendon.eta_t])
    assert res.free == ("muscle.F_max", "tendon.eta_t")
    assert isinstance(res.params, cal.MTUParams)


def test_mtu_fit_without_a_noise_level_from_a_2x_bad_start(mtu_case):
    # Issue 25: fits must find the truth without a stated noise level. One channel, so
    # the RMS scaling only sets the units of chi^2; from half the truth in both fields.
    true, ts, clean = mtu_case
    obs, _ = _noisy(clean, 3)
    start = eqx.tree_at(lambda p: (p.muscle.F_max, p.tendon.eta_t), true, (18.0, 2.0))
    res = cal.fit_mtu({"t": ts, "force": obs}, start, progress=False)
    assert res.converged and res.fit_ok, res.summary()
    # Measured: 36.0004 +- 0.076 N and 3.95 +- 1.28 N s/m (truth 36, 4).
    err = np.abs(res.values - np.array([true.muscle.F_max, true.tendon.eta_t]))
    assert np.all(err <= K_SE * res.uncertainty.stderr), res.summary()


def test_string_fit_needs_a_frequency(string_case):
    with pytest.raises(ValueError, match="forcing frequency"):
        cal.fit_string(string_case[3], progress=False)


def test_mtu_fit_of_noise_free_trace_reads_converged(mtu_case):
    """Issue 11: the noise-free fit reached the truth but read "converged: False": at the
    solver's noise floor no line search finds a decrease and the standard errors are
    round-off, so only the Gauss-Newton step test (xtol) can see the stationary point."""
    true, ts, clean = mtu_case
    start = eqx.tree_at(lambda p: (p.muscle.F_max, p.tendon.eta_t), true, (32.0, 5.0))
    res = cal.fit_mtu({"t": ts, "force": clean}, start, uncertainty=False, progress=False)
    assert res.converged, res.summary()
    # Noise level not stated: an exact fit (relative RMS at the solver's tolerance).
    assert res.fit_ok and res.verdict.rel_rms < 1e-4, res.summary()
    np.testing.assert_allclose(res.values, [true.muscle.F_max, true.tendon.eta_t], rtol=1e-4)


def test_mtu_multiple_shooting_recovers_F_max_and_eta_t(mtu_case):
    """`fit_mtu(method="shooting")`: 2 segments whose second start state (eps_t, n_e,
    n_a) is free, from the solve at the start; the polish is the module's plain fit
    (same compiled model) and the segment guess reuses the fixture's FEC solve."""
    true, ts, clean = mtu_case
    obs, sig = _noisy(clean, 3)
    start = eqx.tree_at(lambda p: (p.muscle.F_max, p.tendon.eta_t), true, (30.0, 6.0))
    res = cal.fit_mtu({"t": ts, "force": obs}, start, noise=sig, method="shooting",
                      n_segments=2, progress=False)
    assert res.method == "multiple shooting" and res.converged and res.fit_ok, res.summary()
    _within_se(res, [true.muscle.F_max, true.tendon.eta_t])
    stage = res.stages[0].params.model  # the shooting stage reached the basin (5 %)
    np.testing.assert_allclose([stage.muscle.F_max, stage.tendon.eta_t],
                               [true.muscle.F_max, true.tendon.eta_t], rtol=0.05)
