"""`tendax.solvers.Rodas4` / `Rodas5P`: convergence order on problems with known
solutions, the string model against scipy Radau, `jax.vmap`, and gradients against
finite differences."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import ROOT, central_difference

from tendax.solvers import Rodas4, Rodas5P, make_solver
from tendax.string import StringParams, simulate

T_END = 2.0
STEPS = (10, 20, 40)


def _field(t, y, lam):
    # A harmonic oscillator (y0, y1) and Prothero-Robinson y2' = lam (y2 - cos t) - sin t:
    # exact solution (cos t, -sin t, cos t); lam = -1e6 makes y2 stiff.
    return jnp.stack([y[1], -y[0], lam * (y[2] - jnp.cos(t)) - jnp.sin(t)])


def _exact(t):
    return np.array([np.cos(t), -np.sin(t), np.cos(t)])


@pytest.fixture(scope="module", params=[(Rodas4, 4), (Rodas5P, 5)], ids=["rodas4", "rodas5p"])
def fixed_step_errors(request):
    solver_cls, order = request.param

    @jax.jit
    def run(dt, lam):
        # Save just before the end (dense output) and at the end (step solution).
        ts = jnp.stack([T_END - 0.7 * dt, T_END])
        return diffrax.diffeqsolve(
            diffrax.ODETerm(_field), solver_cls(), 0.0, T_END, dt, jnp.array([1.0, 0.0, 1.0]),
            args=lam, saveat=diffrax.SaveAt(ts=ts),
            stepsize_controller=diffrax.ConstantStepSize()).ys

    out = {}
    for lam in (-1.0, -1e6):
        ends, dense = [], []
        for n in STEPS:
            dt = T_END / n
            ys = np.asarray(run(jnp.asarray(dt), jnp.asarray(lam)))
            ends.append(np.max(np.abs(ys[1] - _exact(T_END))))
            dense.append(np.max(np.abs(ys[0] - _exact(T_END - 0.7 * dt))))
        out[lam] = (np.array(ends), np.array(dense))
    return order, out


def test_global_order_nonstiff(fixed_step_errors):
    order, out = fixed_step_errors
    ends, _ = out[-1.0]
    measured = np.log2(ends[:-1] / ends[1:])
    assert np.all(np.abs(measured - order) < 0.25), measured


def test_dense_output_order(fixed_step_errors):
    # Dense output of order 3 (Rodas4) and 4 (Rodas5P): local error h^4 resp. h^5.
    order, out = fixed_step_errors
    _, dense = out[-1.0]
    measured = np.log2(dense[:-1] / dense[1:])
    assert np.all(measured > order - 1 - 0.25), measured


def test_stiff_prothero_robinson_no_order_collapse(fixed_step_errors):
    # h |lam| up to 2e5: L-stable and stiffly accurate, so the stiff component is as
    # accurate as the non-stiff ones (no order reduction to O(1/|lam|) noise).
    order, out = fixed_step_errors
    ends, _ = out[-1e6]
    assert ends[-1] < 1e-8 and ends[0] < 5e-5, ends


def test_make_solver_names():
    assert isinstance(make_solver("rodas5p"), Rodas5P)
    assert isinstance(make_solver("Rodas4", preset="newton"), Rodas4)
    solver = Rodas5P()
    assert make_solver(solver) is solver


# --------------------------------------------------------------------------- string
FREQS = (0.25, 1.75)
T_STRING = 2.0


@pytest.fixture(scope="module")
def radau_reference():
    # scipy Radau, analytic Jacobian, rtol 1e-11, atol 1e-13, every 0.1 s (the cached
    # reference of benchmarks/string_sweep.py).
    data = np.load(ROOT / "benchmarks" / "results" / "string_sweep_reference.npz")
    idx = [int(np.argmin(np.abs(data["freqs"] - f))) for f in FREQS]
    n = int(round(T_STRING / 0.1))
    return data["ts"][: n + 1], data["ys"][idx, : n + 1]


def test_string_model_matches_radau(radau_reference):
    ts, ref = radau_reference
    run = jax.jit(jax.vmap(lambda f: simulate(
        StringParams(), f, T_STRING, ts=jnp.asarray(ts), y0=jnp.zeros(4), solver="rodas5p",
        rtol=1e-11, atol=1e-13, throw=False).ys))
    ys = np.asarray(run(jnp.asarray(FREQS)))
    amp = np.max(np.abs(ref[..., :2]), axis=1, keepdims=True)
    err = np.max(np.abs(ys[..., :2] - ref[..., :2]) / amp)
    assert err < 1e-8, err


@pytest.fixture(scope="module")
def objective():
    ts = jnp.linspace(0.0, 1.0, 51)

    def value(E, solver="rodas5p", adjoint=None, rtol=1e-10):
        sol = simulate(StringParams(E=E), 1.75, 1.0, ts=ts, solver=solver, rtol=rtol,
                       atol=1e-13, adjoint=adjoint, throw=False)
        return jnp.mean(sol.ys[25:, 1])

    return value


def test_vmap_over_parameters_matches_single_solves():
    Es = jnp.array([15e6, 25e6])
    ts = jnp.linspace(0.0, 0.5, 11)
    batched = simulate(StringParams(E=Es), 1.75, 0.5, ts=ts, solver="rodas5p").ys
    for i, E in enumerate((15e6, 25e6)):
        single = simulate(StringParams(E=E), 1.75, 0.5, ts=ts, solver="rodas5p").ys
        # Two compiled programs differ by round-off, which the adaptive steps carry up
        # to the tolerance (rtol 1e-8): compare at 100 rtol of each component's amplitude.
        amp = np.max(np.abs(single), axis=0)
        assert np.all(np.abs(np.asarray(batched[i]) - single) <= 1e-6 * amp)


def test_gradient_matches_finite_differences(objective):
    E = 20e6
    grad = float(jax.jit(jax.grad(objective))(E))
    # Forward mode through the same solve (ForwardMode adjoint); its primal output is
    # the value for the differences (one compiled program for both, not two).
    value_and_tangent = jax.jit(
        lambda e: jax.jvp(lambda x: objective(x, adjoint=diffrax.ForwardMode()), (e,), (1.0,)))
    fd = central_difference(lambda e: float(value_and_tangent(e)[0]), E, rel_step=1e-4)
    assert abs(grad - fd) <= 1e-5 * abs(fd), (grad, fd)
    # ... and forward mode agrees with reverse.
    _, tangent = value_and_tangent(E)
    assert abs(float(tangent) - grad) <= 1e-8 * abs(grad)
