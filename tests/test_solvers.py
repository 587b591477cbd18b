"""`tendax.solvers`: TR-BDF2 order and error estimate, Kvaerno5 order, the unrolled
Newton linear solver and `make_solver` errors."""

import diffrax
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx
import pytest

from tendax.solvers import (
    TRBDF2,
    SmallDenseSolver,
    integrate,
    make_solver,
    small_lu,
    small_lu_solve,
)

T_END = 2.0


def _linear(t, y, args):
    # y' = lam (y - cos t) - sin t, y(0) = 1: solution cos t for any lam (Prothero-Robinson).
    lam = args
    return lam * (y - jnp.cos(t)) - jnp.sin(t)


def _nonlinear(t, y, args):
    # y' = lam (y^3 - cos^3 t) - sin t, y(0) = 1: solution cos t; Jacobian 3 lam y^2.
    lam = args
    return lam * (y**3 - jnp.cos(t) ** 3) - jnp.sin(t)


def _exact(t):
    return jnp.cos(t)


def _tight(solver_cls):
    # Full Newton with tolerances far below the discretisation errors measured here.
    # (diffrax's VeryChord flags some of these nonlinear stages as divergent through
    # its rate test even when they converge; the order is the tableau's either way.)
    return solver_cls(root_finder=optx.Newton(rtol=1e-11, atol=1e-11,
                                              linear_solver=SmallDenseSolver()))


def _global_error_fn(solver, field, lam):
    ts = jnp.linspace(0.0, T_END, 9)

    @jax.jit
    def err(dt):
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(field), solver, 0.0, T_END, dt, jnp.array([1.0]), args=lam,
            saveat=diffrax.SaveAt(ts=ts), stepsize_controller=diffrax.ConstantStepSize(),
            max_steps=4096,
        )
        # Max over the trajectory: the end-point error alone can pass near zero.
        return jnp.max(jnp.abs(sol.ys[:, 0] - _exact(ts)))

    return err


def _fitted_order(hs, errs):
    return np.polyfit(np.log(hs), np.log(np.asarray(errs)), 1)[0]


@pytest.mark.parametrize("field, lam", [(_linear, -10.0), (_nonlinear, -5.0)])
def test_trbdf2_global_order_two(field, lam):
    # TR-BDF2 is 2nd order: global error ~ h^2. Fitted slope within 2 +- 0.15.
    err = _global_error_fn(_tight(TRBDF2), field, lam)
    hs = T_END / np.array([40, 80, 160, 320])  # multiples of 8: ts on the step grid
    errs = [float(err(h)) for h in hs]
    assert _fitted_order(hs, errs) == pytest.approx(2.0, abs=0.15), errs


def test_kvaerno5_global_order_five():
    # Kvaerno5 is 5th order; slope within 5 +- 0.3 (coarse steps keep the error
    # above round-off: 1e-6..1e-9 here).
    err = _global_error_fn(_tight(diffrax.Kvaerno5), _linear, -2.0)
    hs = T_END / np.array([8, 16, 32])
    errs = [float(err(h)) for h in hs]
    assert _fitted_order(hs, errs) == pytest.approx(5.0, abs=0.3), errs


@pytest.fixture(scope="module")
def trbdf2_one_step():
    solver = _tight(TRBDF2)
    terms = diffrax.ODETerm(_nonlinear)
    lam, t0 = -5.0, jnp.asarray(0.3)
    y0 = jnp.array([float(_exact(t0))])

    @jax.jit
    def step(h):
        h = jnp.asarray(h, dtype=float)
        state = solver.init(terms, t0, t0 + h, y0, lam)
        y1, y_err, _, _, _ = solver.step(terms, t0, t0 + h, y0, lam, state, False)
        return y1[0] - _exact(t0 + h), y_err[0]

    return step


def test_trbdf2_error_estimate_order_three(trbdf2_one_step):
    # The embedded 3rd-order solution makes the estimate ~ h^3: slope 3 +- 0.15.
    hs = np.array([0.02, 0.01, 0.005, 0.0025])
    est = [abs(float(trbdf2_one_step(h)[1])) for h in hs]
    assert _fitted_order(hs, est) == pytest.approx(3.0, abs=0.15), est


def test_trbdf2_error_estimate_is_the_local_error(trbdf2_one_step):
    # y_err = y1 - y1_embedded and y1_embedded is one order more accurate, so the
    # estimate equals the true local error of y1 up to O(h): within 5% at h = 5e-3.
    true, est = (float(x) for x in trbdf2_one_step(5e-3))
    assert est == pytest.approx(true, rel=0.05), (true, est)


def test_trbdf2_adaptive_meets_tolerance():
    # Adaptive TR-BDF2 at rtol 1e-6 on the stiff linear problem (lam = -1e4): the
    # global error stays within 100 x rtol (local control, ~1e3 steps).
    ys, n, res = integrate(_linear, jnp.array([1.0]), T_END, jnp.array([T_END]), -1e4,
                           solver=make_solver("trbdf2"), rtol=1e-6, atol=1e-9,
                           max_steps=100_000, dt0=1e-3)
    assert res == diffrax.RESULTS.successful
    assert abs(float(ys[-1, 0] - _exact(T_END))) <= 1e-4


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6, 8])
def test_small_lu_matches_numpy(n):
    # Random matrices with a zero leading entry (pivoting needed) and their
    # transposes; relative error 1e-10 (condition numbers here are < 1e3).
    rng = np.random.default_rng(n)
    a = rng.standard_normal((n, n)) + (0 if n > 1 else 2.0)
    if n > 1:
        a[0, 0] = 0.0
    b = rng.standard_normal(n)
    lu, perm = small_lu(jnp.asarray(a))
    for transpose, want in ((False, np.linalg.solve(a, b)), (True, np.linalg.solve(a.T, b))):
        got = np.asarray(small_lu_solve(lu, perm, jnp.asarray(b), transpose=transpose))
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)


def test_small_dense_solver_vmapped_and_fallback():
    # Through lineax, under vmap (the batched Newton systems), and n > max_size (LU).
    rng = np.random.default_rng(0)
    for n in (4, 10):
        a = rng.standard_normal((5, n, n)) + 3 * np.eye(n)
        b = rng.standard_normal((5, n))

        def solve(a_, b_):
            return lx.linear_solve(lx.MatrixLinearOperator(a_), b_, SmallDenseSolver()).value

        got = np.asarray(jax.vmap(solve)(jnp.asarray(a), jnp.asarray(b)))
        np.testing.assert_allclose(got, np.linalg.solve(a, b[..., None])[..., 0],
                                   rtol=1e-10, atol=1e-12)


def test_singular_system_is_not_finite():
    # A singular Newton matrix must not give a finite (wrong) answer silently.
    lu, perm = small_lu(jnp.array([[1.0, 2.0], [2.0, 4.0]]))
    x = small_lu_solve(lu, perm, jnp.array([1.0, 1.0]))
    assert not bool(jnp.all(jnp.isfinite(x)))


def test_make_solver_names_and_defaults():
    s = make_solver(None)
    assert isinstance(s, diffrax.Kvaerno5)
    assert isinstance(s.root_finder.linear_solver, SmallDenseSolver)
    assert isinstance(make_solver("Kvaerno-3"), diffrax.Kvaerno3)
    assert isinstance(make_solver("TR_BDF2"), TRBDF2)
    mine = diffrax.Kvaerno4()
    assert make_solver(mine) is mine
    # Equal settings hash equal, so jitted callers with `solver` static hit the cache.
    assert make_solver(None) == make_solver("kvaerno5")
    assert hash(make_solver(None)) == hash(make_solver("kvaerno5"))


def test_make_solver_errors():
    with pytest.raises(ValueError, match="unknown solver 'rk45'"):
        make_solver("rk45")
    with pytest.raises(ValueError, match="not an implicit solver"):
        make_solver(diffrax.Tsit5())
