"""Fibril yield before rupture (tendax/tendon/_yield.py, `YieldingFailure`): the no-yield
limits give the brittle law to round-off, the loading path against a scipy quadrature
of the literal double integral over yield and rupture strains, the tangent against
differences, the rupture force (and its gradient) against the curve.

Compile budget: every `damage_curve` call has length `N` (one program per failure type).
"""

import equinox as eqx
import jax
import numpy as np
import pytest
from helpers import assert_grad_matches_fd
from scipy import integrate, stats
from test_tendon_damage import ATOL, scipy_pdf, strain_rhs

from tendax.tendon import (
    GaussianFailure,
    TendonParams,
    WeibullFailure,
    YieldingFailure,
    damage_curve,
    damage_cycle,
    rupture_force,
    rupture_strain,
)

N = 61
EPS = np.linspace(-0.01, 0.12, N)
RUPTURE = WeibullFailure(scale=0.045, shape=6.0)
YIELDS = {  # perfectly plastic, and a bilinear fibril with a third of its tangent
    "plastic": YieldingFailure(RUPTURE, GaussianFailure(mean=0.03, std=0.005), 0.0),
    "bilinear": YieldingFailure(RUPTURE, WeibullFailure(scale=0.032, shape=8.0), 1 / 3),
}


@pytest.fixture(scope="module")
def tendon():
    return TendonParams.human_patellar(eta_t=0.0)


@pytest.fixture(scope="module")
def brittle(tendon):
    return damage_curve(tendon, RUPTURE, EPS)


def test_no_yield_is_the_brittle_law(tendon, brittle):
    """`hardening = 1` or yield strains far beyond reach: the brittle law to round-off
    (1e-14 of the peak stress), no fibril yielded; the rupture force to the solver's
    step-size noise (1e-12: the yield solve has one more state)."""
    peak = float(np.max(brittle.sigma_t))
    for f in (
        YieldingFailure(RUPTURE, GaussianFailure(mean=0.03, std=0.005), 1.0),
        YieldingFailure(RUPTURE, GaussianFailure(mean=0.25, std=0.005), 0.0),
    ):
        c = damage_curve(tendon, f, EPS)
        np.testing.assert_allclose(c.sigma_t, brittle.sigma_t, rtol=0, atol=1e-14 * peak)
        np.testing.assert_allclose(c.E_t, brittle.E_t, rtol=0, atol=1e-14 * np.max(brittle.E_t))
        np.testing.assert_array_equal(c.damage, brittle.damage)
        np.testing.assert_allclose(float(rupture_force(tendon, f)),
                                   float(rupture_force(tendon, RUPTURE)), rtol=1e-12)
    assert np.all(np.asarray(brittle.yielded) == 0)


def reference_curve(p, f: YieldingFailure, eps):
    """The literal fibril integral `int int p(u) q(y) sigma_y(c; y) du dy` over rupture
    strains `u > c` and yield strains `y` (scipy quad / quad_vec) on the scipy DOP853
    strain ODE (dense output, rtol 1e-12); the yield integral after `y = c(e)`."""
    sol = integrate.solve_ivp(lambda e, y: strain_rhs(p, e, y), (0.0, eps[-1]),
                              [0.0, p.r_a * p.L_o, 0.0], method="DOP853", rtol=1e-12,
                              atol=ATOL, dense_output=True)
    p_r, q_y = scipy_pdf(f.rupture), scipy_pdf(f.yielding)
    h = float(f.hardening)
    kw = dict(epsabs=1e-14, epsrel=1e-12, limit=500)
    out = []
    for e in eps:
        sf, _, c = sol.sol(e)
        alive = integrate.quad(p_r, c, np.inf, **kw)[0]
        unyielded = integrate.quad(q_y, c, np.inf, **kw)[0] * sf

        def yielded(s, e=e, sf=sf):  # fibrils that yielded at the strain s * e, c(s e) < c
            sfy, H, cy = sol.sol(s * e)
            dc = strain_rhs(p, s * e, [sfy, H, cy])[2] * e
            return q_y(cy) * (sfy + h * (sf - sfy)) * dc

        post = integrate.quad(yielded, 0.0, 1.0, **kw)[0]
        out.append(p.V_f * alive * (unyielded + post) + (1 - p.V_f) * p.E_m * e)
    return np.array(out)


@pytest.mark.parametrize("kind", list(YIELDS))
def test_against_scipy_double_integral(tendon, brittle, kind):
    """At 7 strains through toe, yield, peak and rupture: 1e-8 of the peak stress."""
    f = YIELDS[kind]
    c = damage_curve(tendon, f, EPS)
    idx = np.searchsorted(EPS, [0.005, 0.03, 0.04, 0.05, 0.06, 0.08, 0.11])
    ref = reference_curve(tendon, f, EPS[idx])
    peak = float(np.max(c.sigma_t))
    np.testing.assert_allclose(c.sigma_t[idx], ref, rtol=0, atol=1e-8 * peak)
    # Softer than brittle once fibrils yield; the same where none has.
    assert np.all(c.sigma_t[EPS > 0.04] < brittle.sigma_t[EPS > 0.04])
    assert peak < 0.97 * float(np.max(brittle.sigma_t))
    np.testing.assert_allclose(c.sigma_t[EPS < 0.01], brittle.sigma_t[EPS < 0.01], rtol=1e-6)
    # The yielded fraction is the yield CDF at the collagen strain.
    tension = EPS >= 0
    cy = np.asarray(c.collagen_strain)[tension]
    want = (stats.norm.cdf(cy, 0.03, 0.005) - stats.norm.cdf(0, 0.03, 0.005)) / stats.norm.sf(
        0, 0.03, 0.005) if kind == "plastic" else stats.weibull_min(8.0, scale=0.032).cdf(cy)
    np.testing.assert_allclose(c.yielded[tension], want, rtol=1e-10, atol=1e-15)
    # The tangent is the derivative of the stress (central differences, step 1e-6;
    # the yield solve's noise 1e-10 relative over 1e-6 gives ~1e-4 of the stress scale).
    dh = 1e-6
    fd = (damage_curve(tendon, f, EPS + dh).sigma_t - damage_curve(tendon, f, EPS - dh).sigma_t)
    fd = np.asarray(fd) / (2 * dh)
    inside = np.abs(EPS) > 2 * dh
    np.testing.assert_allclose(c.E_t[inside], fd[inside], rtol=0, atol=1e-4 * np.max(np.abs(fd)))


def test_rupture_force_with_yield(tendon):
    """The rupture force equals `A_t sigma_t` of the curve at the rupture strain (1e-8),
    and its gradient with respect to `E_hat`, `V_f` and the hardening matches central
    differences (1e-5 relative)."""
    f = YIELDS["bilinear"]
    e_r = float(rupture_strain(tendon, f))
    c = damage_curve(tendon, f, np.full(N, e_r))
    np.testing.assert_allclose(c.damage[0], 0.5, rtol=1e-8)
    F0 = float(rupture_force(tendon, f))
    np.testing.assert_allclose(c.sigma_t[0] * tendon.A_t, F0, rtol=1e-8)
    assert F0 < 0.95 * float(rupture_force(tendon, RUPTURE))

    def F(v):
        p = eqx.tree_at(lambda q: (q.E_hat, q.V_f), tendon, (v["E_hat"], v["V_f"]))
        return rupture_force(p, eqx.tree_at(lambda g: g.hardening, f, v["h"]))

    values = {"E_hat": float(tendon.E_hat), "V_f": float(tendon.V_f), "h": 1 / 3}
    assert_grad_matches_fd(F, values, jax.grad(F)(values), rtol=1e-5)


def test_bad_input(tendon):
    with pytest.raises(ValueError, match="hardening must be in"):
        YieldingFailure(hardening=1.5)
    with pytest.raises(ValueError, match="not percent"):
        YieldingFailure(yielding=GaussianFailure(mean=3.0, std=0.5))
    with pytest.raises(ValueError, match="brittle fibrils only"):
        damage_cycle(tendon, YIELDS["plastic"], np.zeros(3), np.arange(3.0))
