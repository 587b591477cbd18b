"""The one door to diffrax (issue 8): `tendax.solvers` presets and input checks, the
stiff error filter as a diffrax wrapped solver, forward-mode derivatives through every
public solve, traced inputs under the caller's `jax.jit`, and no private diffrax API."""

from __future__ import annotations

import io
import pathlib
import tokenize

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest
from helpers import ROOT, assert_close_rel

import tendax
from tendax import MuscleParams, StringParams, TendonParams
from tendax._internal._errors import raise_if_failed, result_code
from tendax.mtu import fixed_end_contraction
from tendax.solvers import (
    PRESETS,
    SmallDenseSolver,
    StiffErrorFilter,
    default_root_finder,
    integrate,
    make_solver,
)
from tendax.string import simulate
from tendax.tendon import load_cycle, running_force, stress_strain

P, M, T = StringParams(), MuscleParams(), TendonParams()
TS = jnp.linspace(0.0, 0.3, 4)  # s: the string model, short and cheap
FEC_TS = jnp.linspace(0.0, 0.1, 5)  # s: the muscle-tendon unit, inside the tetanus
FORWARD = diffrax.ForwardMode()
# One setting for the eager, traced and forward-mode solves below, so that the eager
# solves share one compiled program (the tests compare against them).
KW = dict(rtol=1e-10, atol=1e-12, adjoint=FORWARD)
# Central differences against forward-mode Jacobians: relative error of the Jacobian
# at most 1e-4 of its largest entry (per output component for the string model).
FD_RTOL = 1e-4


def _central(fn, x, rel_step):
    h = rel_step * abs(float(x))
    return (np.asarray(fn(x + h)) - np.asarray(fn(x - h))) / (2 * h)


# --------------------------------------------------------------- stiff error filter


def test_filter_is_a_transparent_wrapped_solver():
    inner = make_solver("kvaerno5")
    wrapped = StiffErrorFilter(inner)
    assert isinstance(wrapped, diffrax.AbstractWrappedSolver)
    assert isinstance(wrapped, diffrax.AbstractImplicitSolver)
    assert isinstance(wrapped, diffrax.AbstractAdaptiveSolver)
    assert isinstance(wrapped, diffrax.AbstractRungeKutta)
    assert wrapped.root_finder is inner.root_finder
    assert wrapped.scan_kind is inner.scan_kind
    # make_solver passes an instance through, so a filtered solver is accepted as one.
    assert make_solver(wrapped) is wrapped


def _stiff(t, y, k):
    # A stiff (-1e4 1/s) component slaved to k cos t, driving a slow one: dy/dk = O(y).
    return jnp.stack([y[1] - y[0], -1e4 * (y[1] - k * jnp.cos(t))])


def _filtered_solve(k, adjoint=None):
    ys, _, result = integrate(
        _stiff, jnp.array([1.0, 0.0]), 1.0, jnp.array([0.5, 1.0]), k, solver=make_solver(),
        rtol=1e-10, atol=1e-12, max_steps=10_000, dt0=1e-4, filter_error=True,
        adjoint=adjoint,
    )
    return ys


def test_forward_mode_through_the_filter_matches_finite_differences():
    # Before the filter was a wrapped solver diffrax could not switch its stage loop
    # to a lax scan, and jvp hit a custom_vjp. Relative error <= 1e-4 (FD noise at
    # rtol 1e-10 over a 1e-3 step is ~1e-7).
    k = jnp.asarray(2.0)
    jac = jax.jacfwd(lambda kk: _filtered_solve(kk, FORWARD))(k)
    fd = _central(_filtered_solve, k, 1e-3)
    assert_close_rel(jac, fd, FD_RTOL, "d y / d k through StiffErrorFilter")


# ------------------------------------------------------------------------ presets


@pytest.mark.parametrize(
    "preset, finder_cls, kappa",
    [("chord", diffrax.VeryChord, 0.1), ("fit", diffrax.VeryChord, 0.01),
     ("nonstiff", diffrax.VeryChord, 0.1), ("newton", optx.Newton, None),
     ("lyapunov", optx.Newton, None)],
)
def test_presets_by_name(preset, finder_cls, kappa):
    solver = make_solver(None, preset=preset)
    assert isinstance(solver, diffrax.Kvaerno5)
    finder = solver.root_finder
    assert isinstance(finder, finder_cls)
    if kappa is not None:
        assert finder.kappa == kappa
    if preset == "lyapunov":
        # lineax's default linear solver, no Cauchy test (measured, see the preset).
        assert finder.cauchy_termination is False
    else:
        assert isinstance(finder.linear_solver, SmallDenseSolver)
    # A method by name gets the preset's root finder too; equal settings hash equal.
    assert type(make_solver("trbdf2", preset=preset).root_finder) is type(finder)
    assert hash(make_solver(None, preset=preset)) == hash(solver)


def test_models_use_their_presets():
    from tendax.dynamics._lyapunov import default_solver

    assert tendax.mtu.DEFAULT_SOLVER == make_solver(None, preset="newton")
    assert default_solver() == make_solver(None, preset="lyapunov")
    assert make_solver(None) == diffrax.Kvaerno5(root_finder=default_root_finder())
    # None is the method DEFAULT_METHOD names; its old name says where it went
    assert make_solver(None) == make_solver(tendax.solvers.DEFAULT_METHOD)
    with pytest.raises(AttributeError, match="DEFAULT_METHOD"):
        tendax.solvers.DEFAULT_SOLVER  # noqa: B018


def test_explicit_solver_only_by_the_nonstiff_preset():
    assert isinstance(make_solver("tsit5", preset="nonstiff"), diffrax.Tsit5)
    mine = diffrax.Tsit5()
    assert make_solver(mine, preset="nonstiff") is mine
    with pytest.raises(ValueError, match="unknown solver 'tsit5'"):
        make_solver("tsit5")
    with pytest.raises(ValueError, match="not an implicit solver"):
        make_solver(mine, preset="chord")


def test_unknown_preset_lists_the_choices():
    with pytest.raises(ValueError, match="unknown solver preset 'stiff'") as info:
        make_solver(None, preset="stiff")
    for name in PRESETS:
        assert repr(name) in str(info.value)


# ------------------------------------------------------------------- input checks


BAD_SETTINGS = [
    (dict(rtol=-1.0), "rtol"), (dict(rtol=0.0), "rtol"), (dict(rtol=float("nan")), "rtol"),
    (dict(atol=-1e-9), "atol"), (dict(atol=0.0), "atol"), (dict(atol=float("inf")), "atol"),
    (dict(max_steps=0), "max_steps"), (dict(max_steps=-5), "max_steps"),
    (dict(max_steps=10.5), "max_steps"),
]


@pytest.mark.parametrize("kwargs, name", BAD_SETTINGS)
def test_bad_solver_settings_raise_for_simulate(kwargs, name):
    with pytest.raises(ValueError, match=f"{name} must be"):
        simulate(P, 1.75, 0.3, ts=TS, **kwargs)


@pytest.mark.parametrize("kwargs, name", BAD_SETTINGS)
def test_bad_solver_settings_raise_for_stress_strain(kwargs, name):
    # rtol=-1 used to return wrong stresses without an error.
    with pytest.raises(ValueError, match=f"{name} must be"):
        stress_strain(T, jnp.array([0.01, 0.03]), **kwargs)


@pytest.mark.parametrize("kwargs, name", BAD_SETTINGS)
def test_bad_solver_settings_raise_for_fixed_end_contraction(kwargs, name):
    with pytest.raises(ValueError, match=f"{name} must be"):
        fixed_end_contraction(M, T, t1=0.1, ts=FEC_TS, tendon_model="linear", **kwargs)


def test_bad_adjoint_raises():
    with pytest.raises(ValueError, match="adjoint must be"):
        simulate(P, 1.75, 0.3, ts=TS, adjoint="forward")


# ----------------------------------------------------- traced inputs, forward mode


@pytest.fixture(scope="module")
def string_eager():
    return np.asarray(simulate(P, 1.75, 0.3, ts=TS, **KW).ys)


# integrate's optimization barrier keeps XLA from folding the caller's constants into
# the solve, so traced and eager solves run the same arithmetic: 1e-12 of the amplitude
# (without it, 1e-7: round-off carried by the adaptive steps up to the tolerance).
TRACED_RTOL = 1e-12


def test_traced_y0_under_jit_matches_eager(string_eager):
    # Used to crash (TracerArrayConversionError): the eager/traced decision ignored y0.
    ys = jax.jit(lambda y0: simulate(P, 1.75, 0.3, ts=TS, y0=y0, **KW).ys)(jnp.zeros(4))
    for i in range(4):
        assert_close_rel(ys[:, i], string_eager[:, i], TRACED_RTOL, f"component {i}")


def test_traced_ts_under_jit_matches_eager(string_eager):
    ys = jax.jit(lambda ts: simulate(P, 1.75, 0.3, ts=ts, **KW).ys)(TS)
    for i in range(4):
        assert_close_rel(ys[:, i], string_eager[:, i], TRACED_RTOL, f"component {i}")


def _fec(muscle, ts):
    return fixed_end_contraction(muscle, T, t1=0.1, ts=ts, tendon_model="linear", **KW).tendon_force


def test_fixed_end_contraction_traced_ts_under_jit_matches_eager():
    traced = jax.jit(lambda ts: _fec(M, ts))(FEC_TS)
    assert_close_rel(traced, _fec(M, FEC_TS), TRACED_RTOL, "FEC force")


def _string_E(E):
    return simulate(eqx.tree_at(lambda q: q.E, P, E), 1.75, 0.3, ts=TS, **KW).ys


def test_jacfwd_simulate_wrt_E_matches_finite_differences():
    # Used to fail: "can't apply forward-mode autodiff (jvp) to a custom_vjp function".
    E = jnp.asarray(float(P.E))
    jac = jax.jacfwd(_string_E)(E)
    # A 1e-3 step: the stiff velocity X1' carries ~1e-10/1e-4 step noise at 1e-4.
    fd = _central(_string_E, E, 1e-3)
    for i in range(4):
        assert_close_rel(jac[:, i], fd[:, i], FD_RTOL, f"d y_{i} / d E")


def _fec_F_max(F_max):
    return _fec(eqx.tree_at(lambda q: q.F_max, M, F_max), FEC_TS)


def test_jacfwd_fixed_end_contraction_wrt_F_max_matches_finite_differences():
    F_max = jnp.asarray(float(M.F_max))
    jac = jax.jacfwd(_fec_F_max)(F_max)
    assert_close_rel(jac, _central(_fec_F_max, F_max, 1e-4), FD_RTOL, "d F / d F_max")


def _stress_E_hat(E_hat):
    t = eqx.tree_at(lambda q: q.E_hat, T, E_hat)
    return stress_strain(t, jnp.array([0.01, 0.03, 0.05]), adjoint=FORWARD).sigma_t


def test_jacfwd_stress_strain_wrt_E_hat_matches_finite_differences():
    E_hat = jnp.asarray(float(T.E_hat))
    jac = jax.jacfwd(_stress_E_hat)(E_hat)
    assert_close_rel(jac, _central(_stress_E_hat, E_hat, 1e-4), FD_RTOL, "d sigma / d E_hat")


def _cycle_E_hat(E_hat):
    t = eqx.tree_at(lambda q: q.E_hat, T, E_hat)
    return load_cycle(t, running_force, 0.35, ts=jnp.linspace(0.0, 0.35, 5),
                      adjoint=FORWARD).elongation


def test_jacfwd_load_cycle_wrt_E_hat_matches_finite_differences():
    # Forward mode reaches the tendon table built inside load_cycle too.
    E_hat = jnp.asarray(float(T.E_hat))
    jac = jax.jacfwd(_cycle_E_hat)(E_hat)
    assert_close_rel(jac, _central(_cycle_E_hat, E_hat, 1e-4), FD_RTOL, "d x / d E_hat")


# ------------------------------------------------------------------ result codes


def _results(codes):
    R = diffrax.RESULTS
    return jax.vmap(lambda i: R.where(i == 0, R.successful, R.where(
        i == 1, R.max_steps_reached, R.singular)))(jnp.asarray(codes))


def test_result_code_from_public_comparisons():
    np.testing.assert_array_equal(result_code(_results([0, 1, 2, 0])), [0, 1, 2, 0])
    assert int(result_code(diffrax.RESULTS.successful)) == 0


def test_raise_if_failed_names_the_member_and_lets_traced_results_through():
    with pytest.raises(tendax.SolverError, match="out of steps .* batch member 1"):
        raise_if_failed(_results([0, 1]), what="x", max_steps=3)
    with pytest.raises(tendax.SolverError, match="batch member 2"):
        raise_if_failed(_results([0, 0, 2]), what="x", max_steps=3)
    # Traced (the caller's jit): nothing to read now, no TracerArrayConversionError.
    jax.jit(lambda c: raise_if_failed(_results(c), what="x", max_steps=3))(jnp.array([1]))


# ------------------------------------------------------------- public diffrax only


def _private_uses(path: pathlib.Path, module: str, attr_prefix: str = "_"):
    """Lines where code (not comments or strings) reads `module.<private name>`."""
    tokens = list(tokenize.generate_tokens(io.StringIO(path.read_text()).readline))
    code = [t for t in tokens if t.type in (tokenize.NAME, tokenize.OP)]
    return [a.start[0] for a, dot, b in zip(code, code[1:], code[2:], strict=False)
            if a.string == module and dot.string == "." and b.type == tokenize.NAME
            and b.string.startswith(attr_prefix)]


def test_package_uses_only_public_diffrax():
    # `grep -rn "diffrax\._" tendax`, on the tokens: a comment that names a private
    # module to say why it is avoided is fine; an import or attribute access is not.
    files = sorted((ROOT / "tendax").rglob("*.py"))
    assert files
    found = {str(p.relative_to(ROOT)): lines for p in files
             if (lines := _private_uses(p, "diffrax"))}
    assert not found, f"private diffrax API used at {found}"


def test_package_reads_no_private_result_codes():
    # Result codes through public comparisons (`result == diffrax.RESULTS.successful`),
    # never the enumeration's private `_value`.
    found = {}
    for p in sorted((ROOT / "tendax").rglob("*.py")):
        tokens = [t for t in tokenize.generate_tokens(io.StringIO(p.read_text()).readline)
                  if t.type in (tokenize.NAME, tokenize.OP)]
        lines = [b.start[0] for dot, b in zip(tokens, tokens[1:], strict=False)
                 if dot.string == "." and b.string == "_value"]
        if lines:
            found[str(p.relative_to(ROOT))] = lines
    assert not found, f"`._value` read at {found}"
