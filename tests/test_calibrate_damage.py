"""Calibrating the fibril failure law (tendax/calibrate/_damage_fit.py): synthetic data from
the Haraldsson et al. (2005) anterior fascicle preset with Gaussian noise, the Weibull
scale, shape and the collagen modulus recovered within their standard errors, an honest
verdict (fit_ok with the true noise; not with an understated one), bad input.

Compile budget: one data size, one residual program shared by both fits.
"""

import numpy as np
import pytest
from scipy import stats

from tendax.calibrate import DamagedTendon, damage_data, fit_failure
from tendax.tendon import TendonParams, WeibullFailure, damage_curve, patellar_fascicle

NOISE = 1e6  # Pa: 1.3 % of the 76 MPa peak
STRAIN = np.linspace(0.01, 0.13, 21)  # toe to near-complete rupture
FREE = ("failure.scale", "failure.shape", "tendon.E_hat")


@pytest.fixture(scope="module")
def truth():
    p, f = patellar_fascicle("anterior")
    clean = np.asarray(damage_curve(p, f, STRAIN).sigma_t)
    noisy = clean + np.random.default_rng(1).normal(0.0, NOISE, STRAIN.size)
    return p, f, noisy, float(np.sum(((noisy - clean) / NOISE) ** 2))


@pytest.fixture(scope="module")
def start():
    return TendonParams.human_patellar(E_hat=2.5e9), WeibullFailure(scale=0.06, shape=6.0)


@pytest.fixture(scope="module")
def result(truth, start):
    return fit_failure(STRAIN, truth[2], *start, free=FREE, noise=NOISE, progress=False)


def test_recovers_the_preset_within_its_standard_errors(truth, result):
    """Each fitted value within 3.5 standard errors of the preset, and the whole vector
    inside the 99.9 % ellipsoid of its covariance (Mahalanobis distance^2 below the
    chi-square(3) quantile); relative errors below 5 %."""
    p, f, _, _ = truth
    want = np.array([float(f.scale), float(f.shape), float(p.E_hat)])
    unc = result.uncertainty
    assert result.converged and list(unc.names) == list(FREE)
    z = (result.values - want) / unc.stderr
    assert np.all(np.abs(z) < 3.5), z
    d = result.values - want
    assert d @ np.linalg.solve(unc.cov, d) < stats.chi2.ppf(0.999, 3)
    assert np.all(unc.stderr / np.abs(want) < 0.05)
    assert isinstance(result.params, DamagedTendon)
    np.testing.assert_allclose(float(result.params.failure.scale), result.values[0], rtol=1e-12)


def test_verdict_is_honest(truth, start, result):
    """With the true noise level the residuals pass (chi-square and runs tests) and the
    fit is at least as good as the truth (its chi-square is the drawn noise's, 6.69 here:
    a low draw); with a noise level three times too small the same data fail."""
    assert result.fit_ok, result.summary()
    assert result.verdict.chi2 <= truth[3]
    under = fit_failure(STRAIN, truth[2], *start, free=FREE, noise=NOISE / 3, progress=False)
    assert under.converged and not under.fit_ok


def test_bad_input(truth, start):
    with pytest.raises(ValueError, match="fractions"):
        damage_data(STRAIN * 100, truth[2])
    with pytest.raises(ValueError, match="one length"):
        damage_data(STRAIN[:-1], truth[2])
    with pytest.raises(ValueError, match="noise"):
        damage_data(STRAIN, truth[2], noise=0.0)
    with pytest.raises(ValueError, match="no field"):
        fit_failure(STRAIN, truth[2], *start, free=("failure.mean",))
