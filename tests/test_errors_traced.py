"""Every checked argument of every entry point refuses a bad value with tendax's own
message, called eagerly and inside `jax.jit`, `jax.vmap` and `jax.grad`.

Each entry point is wrapped once as a function of all its checked arguments, so each
transform compiles one program per entry point and every bad value reuses it. Under
`jax.jit` the message reaches the user inside XLA's callback error; the test asserts
that tendax's sentence (argument, rule, unit) is in the text the user sees, whichever
exception class carries it. A bad value must never return numbers.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tendax
from tendax import mtu, muscle, string, tendon

MODES = ("eager", "jit", "vmap", "grad")
TS = np.linspace(0.0, 0.02, 3)


def _string(freq, t1, E):
    p = eqx.tree_at(lambda q: q.E, string.StringParams(), E)
    return string.simulate(p, freq, t1, ts=TS).ys[..., -1, 0]


def _sweep(f0, E):
    p = eqx.tree_at(lambda q: q.E, string.StringParams(), E)
    freqs = jnp.stack([jnp.asarray(1.0), jnp.asarray(f0, float)])
    return string.sweep(p, freqs, n_periods=1, n_transient=0, samples_per_period=2).ys[..., -1, 0]


def _fec(t1, F_max):
    m = eqx.tree_at(lambda q: q.F_max, tendax.MuscleParams.cat_soleus(), F_max)
    return mtu.fixed_end_contraction(m, tendax.TendonParams.cat_soleus(), t1=t1, ts=TS,
                                     tendon_model="linear").tendon_force[..., -1]


def _contraction(t1, F_max):
    m = eqx.tree_at(lambda q: q.F_max, muscle.DeGrooteParams(), F_max)
    unit = mtu.MuscleTendonUnit(m, mtu.DeGrooteTendon())
    return mtu.simulate_contraction(unit, t1=t1, ts=TS, excitation=1.0).tendon_force[..., -1]


def _stress_strain(eps, r_f):
    p = eqx.tree_at(lambda q: q.r_f, tendax.TendonParams.cat_soleus(), r_f)
    return tendon.stress_strain(p, jnp.stack([jnp.asarray(0.01), eps])).sigma_t[..., -1]


def _load_cycle(t1, eta_t):
    p = eqx.tree_at(lambda q: q.eta_t, tendax.TendonParams.cat_soleus(), eta_t)
    return tendon.load_cycle(p, lambda t: 10.0 * t, t1, ts=TS).elongation[..., -1]


#: entry -> (function, good arguments, {argument: (bad value, message fragment)})
ENTRIES = {
    "string.simulate": (_string, {"freq": 1.0, "t1": 0.02, "E": 24e6}, {
        "freq": (0.0, "freq must be finite and > 0 Hz"),
        "t1": (-1.0, "t1 must be finite and > 0 s"),
        "E": (-1.0, "StringParams.E must be finite and > 0 Pa"),
    }),
    "string.sweep": (_sweep, {"f0": 2.0, "E": 24e6}, {
        "f0": (0.0, "freqs must be finite and > 0 Hz"),
        "E": (-1.0, "StringParams.E must be finite and > 0 Pa"),
    }),
    "mtu.fixed_end_contraction": (_fec, {"t1": 0.02, "F_max": 20.0}, {
        "t1": (-1.0, "t1 must be finite and > 0 s"),
        "F_max": (-1.0, "MuscleParams.F_max must be finite and > 0 N"),
    }),
    "mtu.simulate_contraction": (_contraction, {"t1": 0.02, "F_max": 1000.0}, {
        "t1": (-1.0, "t1 must be finite and > 0 s"),
        "F_max": (-1.0, "DeGrooteParams.F_max must be finite and > 0 N"),
    }),
    "tendon.stress_strain": (_stress_strain, {"eps": 0.02, "r_f": 2e-6}, {
        "eps": (-2.0, "eps must be > -1 (a strain of -100 % is zero length)"),
        "r_f": (-1.0, "TendonParams.r_f must be finite and > 0 m"),
    }),
    "tendon.load_cycle": (_load_cycle, {"t1": 0.02, "eta_t": 1.0}, {
        "t1": (-1.0, "t1 must be finite and > 0 s"),
        "eta_t": (-1.0, "TendonParams.eta_t must be finite and >= 0 N s/m"),
    }),
}


def _args(good, name=None, bad=None, batch=False):
    values = dict(good)
    if name is not None:
        values[name] = bad
    if batch:  # member 0 good, member 1 as given
        return {k: jnp.asarray([good[k], v], dtype=float) for k, v in values.items()}
    return {k: jnp.asarray(v, dtype=float) for k, v in values.items()}


class _Programs:
    """One wrapped program per transform, built on first use and reused by every case."""

    def __init__(self, fn):
        self.fn = fn
        self.jit = jax.jit(lambda kw: fn(**kw))
        self.vmap = jax.vmap(lambda kw: fn(**kw))
        self.grad = jax.grad(lambda kw: jnp.sum(fn(**kw)))

    def call(self, mode, good, name, bad):
        if mode == "eager":
            return self.fn(**{k: float(v) for k, v in _args(good, name, bad).items()})
        if mode == "vmap":
            return self.vmap(_args(good, name, bad, batch=True))
        return getattr(self, mode)(_args(good, name, bad))


_PROGRAMS = {}


def _programs(entry):
    if entry not in _PROGRAMS:
        _PROGRAMS[entry] = _Programs(ENTRIES[entry][0])
    return _PROGRAMS[entry]


def _cases(entry):
    return [(entry, name, mode) for name in ENTRIES[entry][2] for mode in MODES]


def _check(entry, name, mode):
    fn, good, bad_values = ENTRIES[entry]
    bad, fragment = bad_values[name]
    programs = _programs(entry)
    with pytest.raises(Exception) as info:  # noqa: PT011 - the class differs by transform
        out = programs.call(mode, good, name, bad)
        jax.block_until_ready(out)
    text = str(info.value)
    assert fragment in text, f"{entry}({name}={bad}) under {mode}: {text[:600]}"


def _good_runs(entry, mode):
    """The good arguments give finite numbers in this mode (the programs are sound)."""
    fn, good, _ = ENTRIES[entry]
    out = _programs(entry).call(mode, good, None, None)
    assert np.all(np.isfinite(np.asarray(jax.tree_util.tree_leaves(out)[0])))


# One class per entry point: `--dist loadscope` sends each to its own worker.
class TestString:
    @pytest.mark.parametrize("entry,name,mode", _cases("string.simulate"))
    def test_bad_value_raises(self, entry, name, mode):
        _check(entry, name, mode)

    @pytest.mark.parametrize("mode", ("eager", "jit", "vmap"))  # grad: test_solvers_sensitivity
    def test_good_values_run(self, mode):
        _good_runs("string.simulate", mode)


    # E = 20 Pa also makes the response tiny (a ToleranceWarning): not the subject here.
    @pytest.mark.filterwarnings("ignore::tendax.ToleranceWarning")
    @pytest.mark.parametrize("mode", MODES)
    def test_unit_mistake_warns(self, mode):
        # E = 20 meant as 20 MPa: a UnitWarning eagerly, and from the host once the
        # traced value is known inside jit, vmap (per member) and grad.
        good = ENTRIES["string.simulate"][1]
        with pytest.warns(tendax.UnitWarning, match=r"StringParams\.E = 20\.0 lies outside"):
            jax.block_until_ready(_programs("string.simulate").call(mode, good, "E", 20.0))


def test_check_units_names_the_batch_members():
    batch = eqx.tree_at(lambda q: q.E, string.StringParams(), jnp.array([24e6, 20.0, 24e6, 9.0]))
    with pytest.warns(tendax.UnitWarning, match=r"StringParams\.E: 2 of 4 batch members "
                                                r"\(\[1\] = 20\.0, \[3\] = 9\.0\) lie"):
        found = tendax.check_units(batch)
    assert len(found) == 1
    unit = mtu.MuscleTendonUnit(eqx.tree_at(lambda m: m.tau_a, muscle.ThelenParams(), 15.0),
                                mtu.ThelenTendon())
    assert [f.split(" =")[0] for f in tendax.check_units(unit, warn=False)] == [
        "ThelenParams.tau_a"]
    assert tendax.check_units(tendax.MuscleParams.cat_soleus(), warn=False) == []
    with pytest.raises(TypeError, match="call check_units on the concrete parameters"):
        jax.jit(lambda E: tendax.check_units(eqx.tree_at(lambda q: q.E, string.StringParams(),
                                                          E)))(1.0)


class TestSweep:
    @pytest.mark.parametrize("entry,name,mode", _cases("string.sweep"))
    def test_bad_value_raises(self, entry, name, mode):
        _check(entry, name, mode)


class TestFixedEnd:
    @pytest.mark.parametrize("entry,name,mode", _cases("mtu.fixed_end_contraction"))
    def test_bad_value_raises(self, entry, name, mode):
        _check(entry, name, mode)


class TestContraction:
    @pytest.mark.parametrize("entry,name,mode", _cases("mtu.simulate_contraction"))
    def test_bad_value_raises(self, entry, name, mode):
        _check(entry, name, mode)


class TestTendon:
    @pytest.mark.parametrize("entry,name,mode", _cases("tendon.stress_strain")
                             + _cases("tendon.load_cycle"))
    def test_bad_value_raises(self, entry, name, mode):
        _check(entry, name, mode)
