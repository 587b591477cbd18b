"""DeGroote–Fregly 2016 muscle [DeGroote 2016]: curves and activation against OpenSim 4.6.

Each curve is evaluated by OpenSim's own `DeGrooteFregly2016Muscle` (its `calc*`
methods) on a grid, for non-default curve parameters, and compared at 1e-12
relative. The activation rate is read from an OpenSim model's state derivative. The
tests that need `opensim` skip without it; CI installs it (the `opensim` extra).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import opensim_one_muscle

from tendax.muscle import (
    DeGrooteParams,
    degroote_activation_rate,
    degroote_active_force_length,
    degroote_force_velocity,
    degroote_force_velocity_inverse,
    degroote_force_velocity_slope,
    degroote_passive_force_length,
    degroote_tendon_force_length,
    degroote_tendon_force_length_slope,
)

L_NORM = np.linspace(0.25, 1.85, 41)
V_NORM = np.linspace(-1.3, 1.3, 53)
LT_NORM = np.linspace(0.97, 1.08, 23)


def _rel(actual, expected):
    actual, expected = np.asarray(actual), np.asarray(expected)
    return np.max(np.abs(actual - expected) / np.maximum(np.abs(expected), 1e-3))


@pytest.fixture(scope="module")
def osim_muscle():
    osim = pytest.importorskip("opensim")
    osim.Logger.removeFileSink()  # no opensim.log in the working directory
    m = osim.DeGrooteFregly2016Muscle()
    m.set_active_force_width_scale(1.4)
    m.set_passive_fiber_strain_at_one_norm_force(0.45)
    m.set_tendon_strain_at_one_norm_force(0.037)
    m.finalizeFromProperties()
    return m


def test_curves_match_opensim(osim_muscle):
    m = osim_muscle
    pairs = {
        "active force-length": (degroote_active_force_length(L_NORM, 1.4),
                                [m.calcActiveForceLengthMultiplier(x) for x in L_NORM]),
        "force-velocity": (degroote_force_velocity(V_NORM),
                           [m.calcForceVelocityMultiplier(x) for x in V_NORM]),
        "passive": (degroote_passive_force_length(L_NORM, 0.45),
                    [m.calcPassiveForceMultiplier(x) for x in L_NORM]),
        "tendon": (degroote_tendon_force_length(LT_NORM, 0.037),
                   [m.calcTendonForceMultiplier(x) for x in LT_NORM]),
        "tendon slope": (degroote_tendon_force_length_slope(LT_NORM, 0.037),
                         [m.calcTendonForceMultiplierDerivative(x) for x in LT_NORM]),
        "active slope": (jax.vmap(jax.grad(lambda x: degroote_active_force_length(x, 1.4)))(
            jnp.asarray(L_NORM)),
            [m.calcActiveForceLengthMultiplierDerivative(x) for x in L_NORM]),
        "passive slope": (jax.vmap(jax.grad(lambda x: degroote_passive_force_length(x, 0.45)))(
            jnp.asarray(L_NORM)), [m.calcPassiveForceMultiplierDerivative(x) for x in L_NORM]),
    }
    f = np.linspace(0.02, 1.6, 31)
    pairs["force-velocity inverse"] = (degroote_force_velocity_inverse(f),
                                       [m.calcForceVelocityInverseCurve(x) for x in f])
    for name, (ours, theirs) in pairs.items():
        err = _rel(ours, theirs)
        assert err < 1e-12, f"{name}: relative error {err:.2e} against OpenSim"


def test_activation_rate_matches_opensim():
    """da/dt read from an OpenSim model state, at OpenSim's default constants (OpenSim 4.6
    caches the time constants in function statics: the first muscle evaluated in a
    process fixes them for every later one, so every check here uses the defaults)."""
    osim = pytest.importorskip("opensim")
    model, m = opensim_one_muscle(osim, "m")
    s = model.initSystem()
    p = DeGrooteParams()
    for a, e in [(0.02, 1.0), (0.1, 0.9), (0.5, 0.2), (0.9, 0.0), (0.3, 0.3), (0.7, 0.75)]:
        m.setActivation(s, a)
        model.realizeVelocity(s)
        model.setControls(s, osim.Vector(1, e))
        model.markControlsAsValid(s)
        model.realizeAcceleration(s)
        theirs = m.getStateVariableDerivativeValue(s, "activation")
        ours = float(degroote_activation_rate(p, e, a))
        assert abs(ours - theirs) <= 1e-12 * max(abs(theirs), 1.0), (a, e, ours, theirs)


def test_curve_anchor_values():
    """Independent of OpenSim: the defining values of each curve."""
    assert float(degroote_active_force_length(1.0)) == pytest.approx(1.0, abs=1e-12)
    assert float(degroote_force_velocity(0.0)) == pytest.approx(1.0, abs=1e-14)
    assert float(degroote_force_velocity(-1.0)) == pytest.approx(0.0, abs=1e-14)
    assert float(degroote_passive_force_length(1.6, 0.6)) == pytest.approx(1.0, rel=1e-14)
    assert float(degroote_passive_force_length(0.2, 0.6)) == pytest.approx(0.0, abs=1e-15)
    assert float(degroote_tendon_force_length(1.049, 0.049)) == pytest.approx(1.0, rel=1e-14)
    assert float(degroote_tendon_force_length(1.0, 0.049)) == pytest.approx(0.0, abs=1e-15)
    v = jnp.linspace(-1.5, 1.5, 31)
    np.testing.assert_allclose(degroote_force_velocity_inverse(degroote_force_velocity(v)), v,
                               atol=1e-12)
    slope = jax.vmap(jax.grad(degroote_force_velocity))(v)
    np.testing.assert_allclose(degroote_force_velocity_slope(v), slope, rtol=1e-13)
    assert np.all(np.asarray(slope) > 0)


def test_fiber_force_and_checks():
    p = DeGrooteParams(F_max=500.0, l_opt=0.08, v_max=12.0, beta=0.01)
    got = float(p.fiber_force(0.6, 0.09, -0.2))
    vn = -0.2 / (12.0 * 0.08)
    want = 500.0 * (0.6 * float(degroote_active_force_length(0.09 / 0.08))
                    * float(degroote_force_velocity(vn))
                    + float(degroote_passive_force_length(0.09 / 0.08)) + 0.01 * vn)
    assert got == pytest.approx(want, rel=1e-14)
    with pytest.raises(ValueError, match="DeGrooteParams.l_opt"):
        DeGrooteParams(l_opt=-0.1).check()
    with pytest.raises(ValueError, match="DeGrooteParams.a_0"):
        DeGrooteParams(a_0=0.0).check()
