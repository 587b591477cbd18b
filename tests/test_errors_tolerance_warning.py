"""`ToleranceWarning` for every model: `tendax.solvers.integrate` warns when called
eagerly on a solution that stays below `ATOL_MARGIN * atol`, and so do the entry
points that call it (here `tendax.dynamics.poincare_section`, a damped forced
oscillator whose response is 1e-9 of the forcing)."""

import warnings

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest

import tendax
from tendax._internal._errors import ATOL_MARGIN, ToleranceWarning, warn_if_below_atol
from tendax.solvers import integrate


def _decay(t, y, args):
    return -y


def _solve(y0, atol):
    ts = jnp.linspace(0.0, 1.0, 5)
    return integrate(
        _decay,
        jnp.asarray(y0),
        1.0,
        ts,
        None,
        solver=diffrax.Tsit5(),
        rtol=1e-6,
        atol=atol,
        max_steps=1000,
        dt0=1e-3,
    )


def test_integrate_warns_when_the_solution_stays_below_atol():
    with pytest.warns(ToleranceWarning, match="atol"):
        ys, _, _ = _solve([1e-9, 2e-9], atol=1e-10)
    # The warning's threshold is the stated margin: 1e3 x atol = 1e-7 > 2e-9.
    assert float(jnp.max(jnp.abs(ys))) < ATOL_MARGIN * 1e-10
    with warnings.catch_warnings():
        warnings.simplefilter("error", ToleranceWarning)
        _solve([1e-9, 2e-9], atol=1e-15)  # atol small enough: no warning
        _solve([1.0, 2.0], atol=1e-10)
    assert tendax.ToleranceWarning is ToleranceWarning
    assert tendax.string.ToleranceWarning is ToleranceWarning


def test_warning_ignores_traced_and_failed_solutions():
    with warnings.catch_warnings():
        warnings.simplefilter("error", ToleranceWarning)
        warn_if_below_atol(np.full((3, 2), np.nan), 1e-10, "x")  # failed: NaN
        warn_if_below_atol(np.zeros(3), 1e-10, "x")  # no time axis
        # An identically zero trajectory (an invariant equilibrium) is exact at any atol.
        warn_if_below_atol(np.zeros((3, 2)), 1e-10, "x")
        _solve([0.0, 0.0], atol=1e-10)
    with pytest.warns(ToleranceWarning, match="below 1e-12"):
        warn_if_below_atol(np.array([[1e-12, 5.0]]), 1e-10, "x", components=(0,))


def _forced(t, y, args):
    x, v = y
    return jnp.stack([v, -x - 0.5 * v + 1e-9 * jnp.cos(t)])


def test_poincare_section_of_another_model_warns():
    with pytest.warns(ToleranceWarning, match="poincare|integrate"):
        tendax.dynamics.poincare_section(
            _forced, jnp.zeros(2), None, period=2 * np.pi, n_periods=2, solver="rodas5p", atol=1e-10
        )
