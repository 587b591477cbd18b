"""Defaults of the solves: the forward-loop/checkpointed-gradient adjoint of
`tendax.solvers.integrate`, the string model's tolerance warning and NaN on failure."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tendax.solvers import integrate
from tendax.string import StringParams, simulate
from tendax.string._solve import ToleranceWarning


def _objective(k, adjoint):
    # The vector field closes over k (the default adjoint must hoist it into its VJP).
    def field(t, y, a):
        return -k * a * y + jnp.sin(t)

    ys, _, _ = integrate(field, jnp.array([1.0, 2.0]), 1.0, jnp.linspace(0.0, 1.0, 5), 2.0,
                         solver=diffrax.Tsit5(), rtol=1e-10, atol=1e-12, max_steps=10_000,
                         dt0=None, adjoint=adjoint)
    return jnp.sum(ys**2)


# One compiled program per (transform, adjoint), reused for every k: `_objective`
# unjitted would build a new closure, hence a new diffrax program, on every call.
_value = jax.jit(_objective, static_argnums=1)
_grad = jax.jit(jax.grad(_objective), static_argnums=1)


def test_default_adjoint_value_and_gradient():
    checkpointed = diffrax.RecursiveCheckpointAdjoint()
    for k in (1.5, 2.0):
        value = float(_value(k, None))
        assert value == pytest.approx(float(_value(k, diffrax.ForwardMode())), rel=1e-12)
        grad = float(_grad(k, None))
        assert grad == pytest.approx(float(_grad(k, checkpointed)), rel=1e-12)
        # ... and both are the derivative of the value (central difference).
        h = 1e-5
        fd = (float(_value(k + h, None)) - float(_value(k - h, None))) / (2 * h)
        assert grad == pytest.approx(fd, rel=1e-6)
    batched = jax.jit(jax.vmap(jax.grad(_objective), in_axes=(0, None)), static_argnums=1)
    np.testing.assert_allclose(batched(jnp.array([1.5, 2.0]), None),
                               [_grad(k, checkpointed) for k in (1.5, 2.0)],
                               rtol=1e-12)


# E = 1e4 Pa lies below the typical range on purpose (it makes the response tiny).
@pytest.mark.filterwarnings("ignore::tendax.UnitWarning")
def test_tiny_response_warns_and_is_off_at_default_atol():
    # eta = 1e12, E = 1e4: a response of ~4e-10 m, below 1e3 x the default atol 1e-10 m.
    params = StringParams(eta=1e12, E=1e4)
    ts = jnp.linspace(0.0, 2.0, 21)
    with pytest.warns(ToleranceWarning, match="atol"):
        loose = simulate(params, 1.0, 2.0, ts=ts)
    tight = simulate(params, 1.0, 2.0, ts=ts, rtol=1e-10, atol=1e-20)
    amp = np.max(np.abs(np.asarray(tight.ys)[:, :2]), axis=0)
    # The tight solve is what the warning asks for (atol 1e-6 of the response).
    assert np.all(amp < 1e-6)
    err_tight = np.max(np.abs(np.asarray(loose.ys)[:, :2] - tight.ys[:, :2]) / amp)
    assert err_tight > 1e-6  # the loose solve is visibly off: the warning is warranted


def test_failed_solve_reports_result_and_nan_states():
    ts = jnp.linspace(0.0, 2.0, 11)
    sol = simulate(StringParams(), 1.0, 2.0, ts=ts, max_steps=5, throw=False)
    assert sol.result != diffrax.RESULTS.successful
    ys = np.asarray(sol.ys)
    assert np.all(np.isnan(ys[-1])) and not np.any(np.isinf(ys))
