"""`tendax.string.simulate` and `sweep` against scipy, finite differences and bad input."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, string_reference

import tendax
from tendax.string import StringParams, simulate, sweep

T1 = 4.0  # s: long enough for several X2 oscillations (f_n = 3.46 Hz), cheap for scipy


@pytest.fixture(scope="module")
def params():
    return StringParams.human_tendon()


@pytest.mark.parametrize("freq", [0.25, 1.75, 3.0])
def test_simulate_matches_scipy_radau(params, freq):
    # Issue 2: error relative to the amplitude at most 1e-5 against Radau at rtol 1e-11.
    ts = np.linspace(0.0, T1, 201)
    ref = string_reference(params, freq, T1, ts)
    sol = simulate(params, freq, T1, ts=ts)
    amp = np.max(np.abs(ref), axis=0)
    err = np.max(np.abs(np.asarray(sol.ys) - ref), axis=0) / amp
    assert sol.ys.shape == (201, 4)
    assert np.all(err[:2] <= 1e-5), err
    # Velocities carry the stiff (beta ~ 1e7 1/s) start-up layer; same bound.
    assert np.all(err[2:] <= 1e-5), err


@pytest.mark.parametrize("solver", ["trbdf2", "kvaerno3"])
def test_other_solvers_match_scipy(params, solver):
    # Lower-order methods at the same rtol: looser bound 1e-4 of the amplitude.
    ts = np.linspace(0.0, 2.0, 101)
    ref = string_reference(params, 1.0, 2.0, ts)
    sol = simulate(params, 1.0, 2.0, ts=ts, solver=solver)
    err = np.max(np.abs(np.asarray(sol.ys) - ref), axis=0) / np.max(np.abs(ref), axis=0)
    assert np.all(err[:2] <= 1e-4), err


def test_parametric_forcing_matches_scipy(params):
    # eq. 14 form from a 1 mm transverse offset (the origin is invariant, MODELS.md §1).
    ts = np.linspace(0.0, 2.0, 101)
    y0 = np.array([1e-3, 0.0, 0.0, 0.0])
    ref = string_reference(params, 1.0, 2.0, ts, y0=y0, forcing="parametric")
    # X2 is only ~3e-5 m here: tighten atol so the bound is not atol-limited.
    sol = simulate(params, 1.0, 2.0, ts=ts, forcing="parametric", rtol=1e-10, atol=1e-14)
    err = np.max(np.abs(np.asarray(sol.ys) - ref)[:, :2], axis=0)
    assert np.all(err / np.max(np.abs(ref[:, :2]), axis=0) <= 1e-5), err


def test_parametric_origin_is_invariant(params):
    sol = simulate(params, 1.0, 1.0, ts=np.linspace(0, 1, 11), y0=jnp.zeros(4),
                   forcing="parametric")
    assert float(jnp.max(jnp.abs(sol.ys))) == 0.0


def test_batched_sweep_equals_per_frequency_solves(params):
    freqs = np.array([0.5, 1.75, 3.0])
    res = sweep(params, freqs, n_periods=3, n_transient=1, samples_per_period=16)
    assert res.ys.shape == (3, 4 * 16 + 1, 4)
    assert res.poincare.shape == (3, 3, 4)
    for i, f in enumerate(freqs):
        ts = np.asarray(res.ts[i])
        one = simulate(params, f, ts[-1], ts=ts)
        scale = np.max(np.abs(np.asarray(one.ys)), axis=0)
        # Same algorithm per member, but vmap compiles other float ops: the round-off can
        # flip a step acceptance (Rodas5P at 3 Hz: 301 vs 300 steps) and the trajectories
        # then differ at the tolerance (rtol 1e-8): 1e-6 of the amplitude.
        np.testing.assert_array_less(
            np.max(np.abs(np.asarray(res.ys[i]) - np.asarray(one.ys)), axis=0), 1e-6 * scale
        )
        # Poincaré points are the states at t_k = (n_transient + k)/f.
        np.testing.assert_allclose(res.ts[i][16::16][:3], (1 + np.arange(3)) / f, rtol=1e-14)
        np.testing.assert_allclose(res.poincare[i], res.ys[i][16::16][:3], rtol=0, atol=0)


def test_sweep_params_batch_axis(params):
    E = jnp.array([15e6, 20e6])
    batch = StringParams(E=E)
    freqs = np.array([1.0, 2.0])
    res = sweep(batch, freqs, n_periods=2, n_transient=0, samples_per_period=8)
    assert res.ys.shape == (2, 2, 17, 4)
    assert res.poincare.shape == (2, 2, 2, 4)
    single = sweep(StringParams(E=15e6), freqs, n_periods=2, n_transient=0,
                   samples_per_period=8)
    scale = float(jnp.max(jnp.abs(single.ys)))
    # As above: separately compiled programs agree to the tolerance, not to round-off.
    assert float(jnp.max(jnp.abs(res.ys[0] - single.ys))) <= 1e-6 * scale


def _mean_x2(params, freq, t1=2.0):
    ts = jnp.linspace(t1 / 2, t1, 41)
    # rtol 1e-9: tighter requests stall in the beta ~ 1e7 1/s start-up layer (see
    # tendax.solvers.NEWTON_RTOL_MIN); FD noise ~ 1e-9 / 1e-4 = 1e-5 relative.
    # throw=False under the jit: a failure gives NaN (the comparisons then fail) and the
    # program holds no host callback, so the persistent cache keeps it across runs.
    sol = simulate(params, freq, t1, ts=ts, rtol=1e-9, atol=1e-12, throw=False)
    return jnp.mean(sol.ys[:, 1])


@pytest.fixture(scope="module")
def mean_x2_and_grad():
    # One compiled program for the gradient tests: the value and the gradient with
    # respect to params and freq together (the values feed the finite differences).
    return jax.jit(jax.value_and_grad(_mean_x2, argnums=(0, 1)))


@pytest.mark.parametrize("field", ["E", "eta"])
def test_gradient_wrt_params_matches_finite_difference(params, mean_x2_and_grad, field):
    _, (grad, _) = mean_x2_and_grad(params, 1.75)
    g = float(getattr(grad, field))
    x0 = float(getattr(params, field))

    def fn(x):
        # A Python float, as in `params`: the same (weakly typed) jit input, no recompile.
        return float(mean_x2_and_grad(eqx.tree_at(lambda p: getattr(p, field), params, x),
                                      1.75)[0])

    fd = central_difference(fn, x0, rel_step=1e-4)
    # Adaptive-step noise at rtol 1e-9 over a 1e-4 step: ~1e-5; allow 1e-4 relative.
    np.testing.assert_allclose(g, fd, rtol=1e-4)


def test_gradient_wrt_freq_matches_finite_difference(params, mean_x2_and_grad):
    _, (_, g) = mean_x2_and_grad(params, 1.75)
    fd = central_difference(lambda f: float(mean_x2_and_grad(params, f)[0]), 1.75,
                            rel_step=1e-4)
    np.testing.assert_allclose(float(g), fd, rtol=1e-4)


def test_simulate_under_jit(params):
    # throw=False: a cacheable program (the in-graph raise of throw=True under jit is
    # tested in test_errors_traced.py).
    ts = jnp.linspace(0, 1.0, 11)
    jitted = jax.jit(lambda p, f: simulate(p, f, 1.0, ts=ts, throw=False).ys)
    np.testing.assert_allclose(jitted(params, 1.0), simulate(params, 1.0, 1.0, ts=ts).ys,
                               rtol=1e-12, atol=1e-16)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(freq=0.0), "freq"),
        (dict(freq=-1.0), "freq"),
        (dict(freq=float("nan")), "freq"),
        (dict(t1=0.0), "t1"),
        (dict(t1=-2.0), "t1"),
        (dict(ts=np.array([0.0, 2.0])), r"\[0, t1\]"),
        (dict(ts=np.array([-0.1, 0.5])), r"\[0, t1\]"),
        (dict(forcing="multiplicative"), "forcing"),
        (dict(params=StringParams(E=-1.0)), "E"),
        (dict(params=StringParams(L=float("nan"))), "L"),
        (dict(params=StringParams(M=0.0)), "M"),
        (dict(solver="rk4"), "solver"),
        (dict(solver=diffrax.Tsit5()), "implicit"),
        (dict(y0=np.zeros(3)), "y0"),
    ],
)
def test_bad_input_raises_value_error(params, kwargs, match):
    call = dict(params=params, freq=1.0, t1=1.0, ts=np.linspace(0, 1, 5))
    call.update(kwargs)
    p = call.pop("params")
    f = call.pop("freq")
    t1 = call.pop("t1")
    with pytest.raises(ValueError, match=match):
        simulate(p, f, t1, **call)


def test_out_of_steps_says_so(params):
    with pytest.raises(tendax.SolverError, match="ran out of steps"):
        simulate(params, 1.0, 10.0, ts=np.linspace(0, 10, 5), max_steps=50)
    sol = simulate(params, 1.0, 10.0, ts=np.linspace(0, 10, 5), max_steps=50, throw=False)
    assert sol.result == diffrax.RESULTS.max_steps_reached


@pytest.mark.parametrize(
    "kwargs, match",
    [(dict(freqs=[1.0, 0.0]), "freqs"), (dict(freqs=[[1.0]]), "1-D"),
     (dict(n_periods=0), "n_periods"), (dict(samples_per_period=0), "samples_per_period")],
)
def test_sweep_bad_input(params, kwargs, match):
    call = dict(freqs=[1.0], n_periods=2, n_transient=0)
    call.update(kwargs)
    with pytest.raises(ValueError, match=match):
        sweep(params, call.pop("freqs"), **call)


def test_sweep_inconsistent_param_shapes(params):
    with pytest.raises(ValueError, match="batch shape"):
        sweep(StringParams(E=jnp.ones(2) * 2e7, eta=jnp.ones(3) * 2e8), [1.0], n_periods=1)


@pytest.mark.parametrize("atol", [1e-12, 1e-13])
def test_tight_tolerances_converge(params, atol):
    # Regression: at rtol 1e-10 the stiff stage equations' residual sits at round-off;
    # the Newton tolerance floors (tendax.solvers.NEWTON_RTOL_MIN) keep the solve going.
    # Accuracy then follows rtol: within 1e-7 of the amplitude (measured ~5e-9).
    ts = np.linspace(1.0, 2.0, 21)
    ref = string_reference(params, 1.75, 2.0, ts)
    sol = simulate(params, 1.75, 2.0, ts=ts, rtol=1e-10, atol=atol, max_steps=20_000)
    err = np.max(np.abs(np.asarray(sol.ys) - ref), axis=0) / np.max(np.abs(ref), axis=0)
    assert np.all(err[:2] <= 1e-7), err
