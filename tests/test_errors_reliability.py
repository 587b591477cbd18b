"""Reliability findings of the architecture review, one test each: bad values raise
(eagerly or inside jit/vmap/grad), never return numbers; traced inputs work;
obscure failures give clear errors."""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tendax
from tendax import MuscleParams, StringParams, TendonParams
from tendax.mtu import fixed_end_contraction
from tendax.string import simulate, sweep
from tendax.tendon import force, force_stiffness, stress_strain

P, T, M = StringParams(), TendonParams(), MuscleParams()
TS = jnp.linspace(0.0, 0.3, 4)


def _raises_at_run(fn, *args, match):
    """The call raises (at trace or at run time), with `match` in the message."""
    with pytest.raises(Exception, match=match):
        jax.block_until_ready(fn(*args))


@pytest.fixture(scope="module")
def jit_simulate_E():
    return jax.jit(lambda E: simulate(eqx.tree_at(lambda p: p.E, P, E), 1.75, 0.3, ts=TS).ys)


@pytest.mark.parametrize("E", [-20e6, 0.0, jnp.nan])
def test_simulate_under_jit_refuses_bad_modulus(jit_simulate_E, E):
    _raises_at_run(jit_simulate_E, E, match="StringParams.E must be")


def test_simulate_under_jit_runs_good_modulus(jit_simulate_E):
    eager = simulate(P, 1.75, 0.3, ts=TS).ys
    np.testing.assert_allclose(jit_simulate_E(20e6), eager, rtol=1e-12, atol=1e-15)


def test_grad_of_simulate_refuses_negative_modulus():
    def mean_x2(E):
        return jnp.mean(simulate(eqx.tree_at(lambda p: p.E, P, E), 1.75, 0.3, ts=TS).ys[:, 1])

    _raises_at_run(jax.grad(mean_x2), -20e6, match="StringParams.E must be")


@pytest.mark.parametrize("field, value", [("E_hat", jnp.nan), ("V_f", 1.5), ("E_hat", -1e9)])
def test_stress_strain_under_jit_refuses_bad_fields(field, value):
    fn = jax.jit(lambda v: stress_strain(eqx.tree_at(lambda p: getattr(p, field), T, v),
                                         jnp.array([0.02, 0.08])).sigma_t)
    _raises_at_run(fn, value, match=f"TendonParams.{field} must be")


@pytest.mark.parametrize("field, value", [("F_max", 0.0), ("F_max", -36.0), ("v_m", 0.19)])
def test_fixed_end_contraction_under_jit_refuses_bad_muscle(field, value):
    fn = jax.jit(lambda v: fixed_end_contraction(
        eqx.tree_at(lambda p: getattr(p, field), M, v), T, t1=0.05, ts=jnp.linspace(0, .05, 3),
        tendon_model="linear").tendon_force)
    _raises_at_run(fn, value, match=f"MuscleParams.{field} must be")


def test_failed_stress_strain_under_jit_raises_instead_of_inf():
    fn = jax.jit(lambda e: stress_strain(T, e, max_steps=2).sigma_t)
    _raises_at_run(fn, jnp.array([0.02, 0.1]), match="out of steps|max_steps")


def test_traced_y0_and_ts_in_simulate():
    eager = simulate(P, 1.75, 0.3, ts=TS, y0=jnp.zeros(4)).ys
    by_y0 = jax.jit(lambda y0: simulate(P, 1.75, 0.3, ts=TS, y0=y0).ys)(jnp.zeros(4))
    by_ts = jax.jit(lambda ts: simulate(P, 1.75, 0.3, ts=ts).ys)(TS)
    np.testing.assert_allclose(by_y0, eager, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(by_ts, eager, rtol=1e-12, atol=1e-15)


def test_traced_ts_in_fixed_end_contraction():
    ts = jnp.linspace(0.0, 0.05, 3)
    eager = fixed_end_contraction(M, T, t1=0.05, ts=ts, tendon_model="linear").tendon_force
    traced = jax.jit(lambda s: fixed_end_contraction(M, T, t1=0.05, ts=s,
                                                     tendon_model="linear").tendon_force)(ts)
    np.testing.assert_allclose(traced, eager, rtol=1e-10, atol=1e-12)


def test_callable_command():
    ts = jnp.linspace(0.0, 0.2, 5)
    res = fixed_end_contraction(M, T, t1=0.2, ts=ts, tendon_model="linear",
                                u=lambda t: jnp.where(t < 0.1, 1.0, 0.0))
    assert res.tendon_force.shape == (5,) and float(res.tendon_force[2]) > 1.0


def test_batched_muscle_through_fixed_end_contraction():
    ts = jnp.linspace(0.0, 0.1, 3)
    batch = eqx.tree_at(lambda p: p.F_max, M, jnp.array([30.0, 36.0]))
    res = fixed_end_contraction(batch, T, t1=0.1, ts=ts, tendon_model="linear")
    assert res.tendon_force.shape == (2, 3)
    one = fixed_end_contraction(MuscleParams(F_max=30.0), T, t1=0.1, ts=ts,
                                tendon_model="linear")
    np.testing.assert_allclose(res.tendon_force[0], one.tendon_force, rtol=1e-10, atol=1e-12)


def test_wrong_order_muscle_and_tendon_is_a_type_error():
    with pytest.raises(TypeError, match="muscle must be a MuscleParams, got TendonParams"):
        fixed_end_contraction(T, M, t1=0.1)


@pytest.mark.parametrize("kwargs", [dict(rtol=-1.0), dict(rtol=0.0), dict(atol=-1e-10)])
def test_bad_tolerances_are_refused(kwargs):
    with pytest.raises(ValueError, match="rtol|atol"):
        stress_strain(T, [0.08], **kwargs)
    with pytest.raises(ValueError, match="rtol|atol"):
        simulate(P, 1.75, 0.3, ts=TS, **kwargs)


@pytest.mark.parametrize("d_eps", [-1e-4, 0.0])
def test_bad_strain_increment_is_refused(d_eps):
    with pytest.raises(ValueError, match="d_eps"):
        stress_strain(T, [0.08], method="increment", d_eps=d_eps)


def test_bad_lengths_and_strains_are_refused():
    with pytest.raises(ValueError, match="tendon length"):
        force(T, [0.0, -0.01])
    with pytest.raises(ValueError, match="must be > -1"):
        stress_strain(T, [-2.0])
    with pytest.raises(ValueError, match="at least one"):
        force_stiffness(T, [])


def test_nan_initial_state_is_refused_before_solving():
    with pytest.raises(ValueError, match="y0"):
        simulate(P, 1.75, 0.3, ts=TS, y0=jnp.array([jnp.nan, 0.0, 0.0, 0.0]))


@pytest.mark.parametrize("max_steps", [0, -5, 10.5])
def test_bad_max_steps_is_refused(max_steps):
    with pytest.raises(ValueError, match="max_steps"):
        simulate(P, 1.75, 0.3, ts=TS, max_steps=max_steps)


def test_batched_and_list_fields_follow_the_batching_convention():
    sol = simulate(StringParams(E=[18e6, 22e6]), 1.75, 0.3, ts=TS)
    assert sol.ys.shape == (2, 4, 4)
    one = simulate(StringParams(E=22e6), 1.75, 0.3, ts=TS)
    # Batched and single runs are different XLA programs: equal to the solver tolerance
    # (Rodas5P's adaptive steps carry the round-off up to ~rtol), not bitwise.
    np.testing.assert_allclose(sol.ys[1], one.ys, rtol=0, atol=1e-6 * np.max(np.abs(one.ys)))
    with pytest.raises(ValueError, match="batch shape"):
        simulate(StringParams(E=[18e6, 22e6], eta=[1e8, 2e8, 3e8]), 1.75, 0.3, ts=TS)


def test_wrong_params_class_is_a_type_error():
    with pytest.raises(TypeError, match="must be a StringParams"):
        simulate({"E": 20e6}, 1.75, 0.3, ts=TS)
    with pytest.raises(TypeError, match="must be a StringParams"):
        simulate(T, 1.75, 0.3, ts=TS)


def test_failed_simulate_without_throw_gives_nan_and_a_result_code():
    sol = simulate(P, 1.75, 0.3, ts=TS, max_steps=3, throw=False)
    assert sol.result != diffrax.RESULTS.successful
    assert np.all(np.isnan(np.asarray(sol.ys[1:])))
    res = sweep(P, [1.0, 2.0], n_periods=1, n_transient=0, samples_per_period=4,
                max_steps=3, throw=False)
    assert np.all(np.asarray(res.result != diffrax.RESULTS.successful))
    with pytest.raises(tendax.SolverError, match="max_steps"):
        sweep(P, [1.0, 2.0], n_periods=1, n_transient=0, samples_per_period=4, max_steps=3)
