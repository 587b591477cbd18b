"""Compile latency: new values of the same shapes reuse the compiled program, and the
compiled solves are callback-free so that JAX's persistent cache stores them.

Each case calls an entry point twice: the second call has other parameter values,
other tolerances and other times or frequencies of the same shapes, and must neither
trace nor compile (counted from `jax.monitoring` events, `helpers.CompileEvents`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import CompileEvents

import tendax
from tendax.mtu import DeGrooteTendon, MuscleTendonUnit, fixed_end_contraction, simulate_contraction
from tendax.muscle import DeGrooteParams, MuscleParams
from tendax.string import simulate, sweep
from tendax.tendon import stress_strain


def _simulate(scale, rtol):
    p = tendax.StringParams(E=20e6 * scale)
    t1 = 1.0 * scale
    return simulate(p, 1.5 * scale, t1, ts=jnp.linspace(0.0, t1, 11), rtol=rtol, atol=rtol * 1e-2)


def _sweep(scale, rtol):
    return sweep(tendax.StringParams(eta=1.5e3 * scale), np.array([1.0, 1.5]) * scale,
                 n_periods=2, n_transient=1, samples_per_period=8, rtol=rtol, atol=rtol * 1e-2)


def _fec(scale, rtol):
    m = MuscleParams.cat_soleus(F_max=36.0 * scale)
    return fixed_end_contraction(m, tendax.TendonParams.cat_soleus(), t1=0.2 * scale,
                                 ts=jnp.linspace(0.0, 0.2 * scale, 21), tendon_model="linear",
                                 rtol=rtol, atol=rtol * 1e-2)


def _contraction(scale, rtol):
    unit = MuscleTendonUnit(DeGrooteParams(F_max=1000.0 * scale), DeGrooteTendon())
    return simulate_contraction(unit, t1=0.1 * scale, ts=jnp.linspace(0.0, 0.1 * scale, 11),
                                rtol=rtol, atol=rtol * 1e-2)


def _stress_strain(scale, rtol):
    p = tendax.TendonParams.cat_soleus(E_hat=1e9 * scale)
    return stress_strain(p, jnp.linspace(0.0, 0.06 * scale, 17), rtol=rtol, atol=rtol * 1e-2)


CASES = {"simulate": _simulate, "sweep": _sweep, "fixed_end_contraction": _fec,
         "simulate_contraction": _contraction, "stress_strain": _stress_strain}


@pytest.mark.parametrize("case", sorted(CASES))
def test_new_values_and_tolerances_reuse_the_program(case):
    run = CASES[case]
    run(1.0, 1e-8)  # may trace and compile (or find the program compiled by another test)
    with CompileEvents() as ev:
        run(1.1, 1e-7)
    assert (ev.traces, ev.compiles) == (0, 0), f"{case}: {ev.traces} traces, {ev.compiles} compiles"


_CHILD = """
import json, jax
import tendax
from tendax.string import simulate
hits = []
jax.monitoring.register_event_listener(
    lambda name, **kw: hits.append(name) if name.endswith("cache_hits") else None)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
sol = simulate(tendax.StringParams(), 1.25, 0.5, ts=jax.numpy.linspace(0, 0.5, 6))
print(json.dumps({"hits": len(hits), "x": float(sol.ys[-1, 0]),
                  "dir": jax.config.jax_compilation_cache_dir}))
"""


def _child(env_extra):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("TENDAX_", "JAX_COMP"))}
    env.update(env_extra)
    out = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True,
                         text=True, timeout=600, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_persistent_cache_serves_a_fresh_process(tmp_path):
    """A second process reads the solve from the cache tendax turned on (no callback
    kept it out), and gets the same answer; TENDAX_NO_COMPILE_CACHE turns it off."""
    env = {"TENDAX_CACHE_DIR": str(tmp_path)}
    first = _child(env)
    assert first["dir"] == str(tmp_path / "jax")
    stored = list((tmp_path / "jax").glob("*-cache"))
    assert stored, "nothing was written to the persistent cache"
    second = _child(env)
    assert second["hits"] >= 1
    assert second["x"] == first["x"]
    off = _child({**env, "TENDAX_NO_COMPILE_CACHE": "1"})
    assert off["dir"] is None and off["hits"] == 0


def test_programs_hold_callbacks_only_where_the_caller_asks_to_raise():
    """Inside the caller's jit, throw=False compiles without host callbacks (cacheable);
    throw=True keeps the in-graph raise, even after the NaN-mode trace of the same check."""
    import jax

    ts = jnp.linspace(0.0, 0.2, 3)

    def program(throw):
        return jax.jit(lambda f: simulate(tendax.StringParams(), f, 0.2, ts=ts, throw=throw).ys)

    assert "callback" not in program(False).lower(1.0).as_text()
    assert "callback" in program(True).lower(1.0).as_text()
    assert np.all(np.isnan(program(False)(0.0)))  # a zero frequency: NaN, no exception
    with pytest.raises(Exception, match="freq must be finite and > 0"):
        jax.block_until_ready(program(True)(0.0))


def test_sweep_progress_bar_is_drawn_on_the_host(capsys):
    """An eager sweep's bar advances between chunks of frequencies (one program, no
    host callback): same shapes and, to the tolerance, the same numbers as one call."""
    p = tendax.StringParams(eta=np.array([1.5e3, 1.65e3]))
    freqs = np.array([1.0, 1.25, 1.5])
    kw = dict(n_periods=2, n_transient=1, samples_per_period=8)
    plain = sweep(p, freqs, **kw)
    with CompileEvents() as ev:
        shown = sweep(p, freqs, progress=True, **kw)
    err = capsys.readouterr().err
    assert "3/3" in err
    # The first chunk also compiles: the bar says so before it moves.
    assert "0/3" in err and "compiling (first chunk)" in err.split("1/3")[0]
    assert ev.compiles <= 1  # the chunk's batch width may be new; never one per chunk
    assert shown.ys.shape == plain.ys.shape == (2, 3, 25, 4)
    np.testing.assert_array_equal(shown.ts, plain.ts)
    amp = np.max(np.abs(np.asarray(plain.ys[..., :2])))
    np.testing.assert_allclose(shown.ys[..., :2], plain.ys[..., :2], rtol=0, atol=1e-6 * amp)
