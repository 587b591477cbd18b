"""A force-controlled load cycle with damage (tendax/tendon/_force_cycle.py): strains
against scipy brentq inversions of the damaged law at sample forces, damage conservation,
the round trip through the strain-controlled `damage_cycle`, the peak (rupture) force,
the gradient against central differences, bad input.

Compile budget: every `damage_force_cycle` call has `M` samples (one program, one
gradient program); the brentq references call `stress_strain` on one strain.
"""

import equinox as eqx
import jax
import numpy as np
import pytest
from helpers import assert_grad_matches_fd
from scipy.optimize import brentq

from tendax.tendon import (
    TendonParams,
    WeibullFailure,
    YieldingFailure,
    damage_curve,
    damage_cycle,
    damage_force_cycle,
    stress_strain,
)

M = 41
TS = np.linspace(0.0, 4.0, M)
# Up to 2.5 kN (past yield: 2 % of the fibrils break), down to rest, up to 2.8 kN (past
# the first maximum), down to a small compression.
FORCE = np.interp(TS, [0, 1, 2, 3, 4], [0.0, 2500.0, 0.0, 2800.0, -1.0])
FAILURE = WeibullFailure(scale=0.045, shape=6.0)


@pytest.fixture(scope="module")
def tendon():
    return TendonParams.human_patellar(eta_t=0.0)


@pytest.fixture(scope="module")
def cycle(tendon):
    return damage_force_cycle(tendon, FAILURE, FORCE, TS)


def _law(p, e):
    s = stress_strain(p, np.array([e]))
    return float(s.sigma_f[0]), float(s.collagen_strain[0])


def test_against_brentq(tendon, cycle):
    """At 8 samples (loading, unloading, reloading below and past the old maximum,
    unloading): the largest strain so far from brentq on the virgin force, the strain
    from brentq on that damage's elastic branch (both xtol 1e-15 on the ODE law): 1e-8
    relative (the table's interpolation error is ~1e-10)."""
    p, f = tendon, FAILURE
    m = (1 - p.V_f) * p.E_m

    def virgin(e):
        sf, c = _law(p, e)
        return p.A_t * (p.V_f * float(f.surviving(c)) * sf + m * e)

    f_max = np.maximum.accumulate(np.maximum(FORCE, 0.0))
    for i in (3, 8, 12, 15, 22, 27, 31, 36):
        e_max = brentq(lambda e, i=i: virgin(e) - f_max[i], 0.0, 0.0614, xtol=1e-15, rtol=1e-14)
        S = float(f.surviving(_law(p, e_max)[1]))
        e = brentq(lambda e, i=i, S=S: p.A_t * (p.V_f * S * _law(p, e)[0] + m * e) - FORCE[i],
                   0.0, e_max * (1 + 1e-9), xtol=1e-15, rtol=1e-14)
        np.testing.assert_allclose(float(cycle.eps_max[i]), e_max, rtol=1e-8, err_msg=str(i))
        np.testing.assert_allclose(float(cycle.eps[i]), e, rtol=1e-8, err_msg=str(i))
        np.testing.assert_allclose(float(cycle.damage[i]), float(f.broken(_law(p, e_max)[1])),
                                   rtol=1e-7, err_msg=str(i))
    np.testing.assert_allclose(float(cycle.eps[-1]), -1.0 / (p.A_t * m), rtol=1e-14)


def test_damage_accumulates_and_stays(tendon, cycle):
    """D never decreases, is constant while the force is below its running maximum, and
    the reload is softer: at equal force the strain is larger than on the first loading.
    Fed back as a strain history, `damage_cycle` returns the forces (1e-8 of the peak)."""
    D, e = np.asarray(cycle.damage), np.asarray(cycle.eps)
    assert np.all(np.diff(D) >= 0) and not np.any(cycle.ruptured)
    below = FORCE < np.asarray(cycle.force_max)
    first_max = np.flatnonzero(TS == 1.0)[0]
    np.testing.assert_array_equal(D[below & (TS < 3.0)], D[first_max])
    assert 0.01 < D[first_max] < 0.05 and D[-1] > 2 * D[first_max]
    up1, up2 = slice(1, first_max), slice(21, 28)  # first loading, reload below 2.5 kN
    assert np.all(np.interp(FORCE[up2], FORCE[up1], e[up1]) < e[up2])
    back = damage_cycle(tendon, FAILURE, e, TS)
    np.testing.assert_allclose(back.force, FORCE, rtol=0, atol=1e-8 * FORCE.max())
    np.testing.assert_array_equal(np.asarray(back.eps_max) > 0, np.asarray(cycle.eps_max) > 0)


def test_rupture_above_the_peak_force(tendon, cycle):
    """The peak force is the maximum of `damage_curve` (its tangent's root by brentq:
    1e-9); a force above it ruptures the tendon for good."""
    e_pk = brentq(lambda e: float(damage_curve(tendon, FAILURE, np.full(M, e)).E_t[0]),
                  0.05, 0.07, xtol=1e-14)
    F_pk = float(damage_curve(tendon, FAILURE, np.full(M, e_pk)).sigma_t[0]) * tendon.A_t
    np.testing.assert_allclose(float(cycle.peak_strain), e_pk, rtol=1e-7)
    np.testing.assert_allclose(float(cycle.peak_force), F_pk, rtol=1e-9)
    over = np.interp(TS, [0, 2, 4], [0.0, 1.02 * F_pk, 0.0])
    c = damage_force_cycle(tendon, FAILURE, over, TS)
    gone = np.asarray(c.ruptured)
    assert gone.any() and np.all(gone[np.argmax(gone):]) and not gone[over < F_pk][:10].any()
    assert np.all(np.isnan(np.asarray(c.eps)[gone])) and np.all(np.asarray(c.damage)[gone] == 1)


def test_gradient_against_central_differences(tendon):
    """`jax.grad` of the strain at the end of the second loading (reload past the first
    maximum: through `eps_max` and the branch) plus that on the unloading after it, with
    respect to `E_hat` and the Weibull scale: 1e-5 relative."""

    def strains(v):
        p = eqx.tree_at(lambda q: q.E_hat, tendon, v["E_hat"])
        f = eqx.tree_at(lambda g: g.scale, FAILURE, v["scale"])
        eps = damage_force_cycle(p, f, FORCE, TS).eps
        return eps[30] + eps[36]

    values = {"E_hat": float(tendon.E_hat), "scale": float(FAILURE.scale)}
    assert_grad_matches_fd(strains, values, jax.grad(strains)(values), rtol=1e-5)


def test_bad_input(tendon):
    with pytest.raises(ValueError, match="one shape"):
        damage_force_cycle(tendon, FAILURE, FORCE[:-1], TS)
    with pytest.raises(ValueError, match="brittle fibrils only"):
        damage_force_cycle(tendon, YieldingFailure(), FORCE, TS)
    with pytest.raises(ValueError, match="n .table nodes"):
        damage_force_cycle(tendon, FAILURE, FORCE, TS, n=2)
    with pytest.raises(ValueError, match="finite"):
        damage_force_cycle(tendon, FAILURE, np.full(M, np.nan), TS)
