"""diffrax-style control of the string model's solve: `saveat=` and `stepsize_controller=`."""

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest

import tendax
from tendax.string import simulate

PARAMS = tendax.StringParams()
FREQ, T1 = 1.75, 2.0
TS = np.linspace(0.0, T1, 41)


@pytest.fixture(scope="module")
def plain():
    return simulate(PARAMS, FREQ, T1, ts=TS)


def test_saveat_ts_is_ts(plain):
    sol = simulate(PARAMS, FREQ, T1, saveat=diffrax.SaveAt(ts=TS))
    np.testing.assert_array_equal(sol.ts, plain.ts)
    np.testing.assert_array_equal(sol.ys, plain.ys)


def test_saveat_t1_is_the_last_state(plain):
    sol = simulate(PARAMS, FREQ, T1, saveat=diffrax.SaveAt(t0=True, t1=True))
    assert sol.ys.shape == (2, 4)
    np.testing.assert_array_equal(sol.ys[0], np.zeros(4))
    # A different save grid is a different compiled program: equal to the tolerance.
    amp = np.max(np.abs(plain.ys[:, :2]), axis=0)
    np.testing.assert_allclose(sol.ys[1, :2], plain.ys[-1, :2], rtol=0, atol=1e-6 * amp.max())


def test_a_user_controller_is_used(plain):
    ctrl = diffrax.PIDController(rtol=1e-10, atol=1e-12)
    sol = simulate(PARAMS, FREQ, T1, ts=TS, stepsize_controller=ctrl)
    # diffrax's I controller at a tighter tolerance: other steps, the same trajectory.
    assert int(sol.num_steps) != int(plain.num_steps)
    amp = np.max(np.abs(plain.ys[:, :2]))
    np.testing.assert_allclose(sol.ys[:, :2], plain.ys[:, :2], rtol=0, atol=1e-5 * amp)


@pytest.mark.parametrize("saveat", [diffrax.SaveAt(steps=True), diffrax.SaveAt(dense=True),
                                    diffrax.SaveAt(ts=TS, fn=lambda t, y, a: y[0])])
def test_unsupported_saveat_is_refused(saveat):
    with pytest.raises(ValueError, match="saveat must be a diffrax.SaveAt of save times"):
        simulate(PARAMS, FREQ, T1, saveat=saveat)


def test_bad_or_missing_control_is_refused():
    with pytest.raises(ValueError, match="pass ts=... .s. or saveat"):
        simulate(PARAMS, FREQ, T1)
    with pytest.raises(ValueError, match="pass ts=... .s. or saveat"):
        simulate(PARAMS, FREQ, T1, ts=TS, saveat=diffrax.SaveAt(ts=TS))
    with pytest.raises(ValueError, match="stepsize_controller must be None or a diffrax"):
        simulate(PARAMS, FREQ, T1, ts=TS, stepsize_controller=1e-8)


def test_sweep_takes_a_controller():
    ctrl = diffrax.PIDController(rtol=1e-9, atol=1e-11)
    res = tendax.string.sweep(PARAMS, jnp.array([1.5]), n_periods=2, n_transient=0,
                              samples_per_period=16, stepsize_controller=ctrl)
    assert res.ys.shape == (1, 33, 4) and bool(jnp.all(jnp.isfinite(res.ys)))
