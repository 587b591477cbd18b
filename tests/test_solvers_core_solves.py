"""The public core solves (`tendax.string.solve`, `tendax.mtu.solve_contraction`) are what the
checked entry points run: vmapped by hand they give the entry points' numbers."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import tendax
from tendax.mtu import MTUParams

TS = jnp.linspace(0.0, 0.3, 5)


def test_string_solve_vmapped_equals_batched_simulate():
    E = jnp.array([18e6, 22e6])
    batch = tendax.StringParams(E=E)
    by_hand = jax.jit(jax.vmap(
        lambda e: tendax.string.solve(eqx.tree_at(lambda p: p.E, tendax.StringParams(), e),
                                      1.75, 0.3, TS).ys))(E)
    checked = tendax.string.simulate(batch, 1.75, 0.3, ts=TS).ys
    # Two XLA programs (vmap by hand vs the entry point's batching): round-off differs,
    # and with Rodas5P (the default) it can flip a step acceptance, after which the two
    # agree to the solver's tolerance (rtol 1e-8), not to round-off: 1e-6 of the amplitude.
    amp = np.max(np.abs(np.asarray(checked)), axis=(0, 1))
    assert np.all(np.abs(np.asarray(by_hand) - np.asarray(checked)) <= 1e-6 * amp)


def _fixed_end_by_hand(params, ts):
    unit, path = tendax.mtu.fixed_end_unit(params, "linear")
    return tendax.mtu.solve_contraction(unit, path, ts, 0.1, initial="slack_tendon")


def test_mtu_solve_vmapped_equals_batched_fixed_end_contraction():
    ts = jnp.linspace(0.0, 0.1, 3)
    F_max = jnp.array([30.0, 36.0])
    base = MTUParams.cat_soleus()
    by_hand = jax.jit(jax.vmap(lambda f: _fixed_end_by_hand(
        eqx.tree_at(lambda p: p.muscle.F_max, base, f), ts).tendon_force))(F_max)
    muscles = eqx.tree_at(lambda p: p.F_max, tendax.MuscleParams(), F_max)
    checked = tendax.mtu.fixed_end_contraction(muscles, tendax.TendonParams(), t1=0.1, ts=ts,
                                               tendon_model="linear").tendon_force
    np.testing.assert_allclose(by_hand, checked, rtol=1e-8, atol=1e-10)
