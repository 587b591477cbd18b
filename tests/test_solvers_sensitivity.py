"""`tendax.solvers.ForwardSensitivity`: forward-mode derivatives from the sensitivity
equations, checked against a closed-form derivative, finite differences and
`diffrax.ForwardMode` (differentiation through the solver)."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference

from tendax.solvers import ForwardSensitivity, Rodas5P, integrate
from tendax.string import StringParams, simulate

TS = jnp.linspace(0.0, 2.0, 9)


def _decay(theta, adjoint, solver=None):
    """y' = -a y + b, y(0) = y0: y(t) = b/a + (y0 - b/a) exp(-a t)."""
    a, b, y0 = theta

    def field(t, y, args):
        return -args[0] * y + args[1]

    ys, _, _ = integrate(
        field,
        y0,
        2.0,
        TS,
        (a, b),
        solver=solver or Rodas5P(),
        rtol=1e-10,
        atol=1e-12,
        max_steps=10_000,
        dt0=None,
        adjoint=adjoint,
    )
    return ys


def _decay_exact(theta):
    a, b, y0 = theta
    return b / a + (y0 - b / a) * jnp.exp(-a * TS)


THETA = jnp.array([1.7, 0.6, 2.0])


def test_jacobian_of_a_linear_decay_is_the_closed_form():
    jac = jax.jit(jax.jacfwd(lambda th: _decay(th, ForwardSensitivity())))(THETA)
    exact = jax.jacfwd(_decay_exact)(THETA)
    # The tangent of the exact solution, integrated at rtol 1e-10.
    np.testing.assert_allclose(jac, exact, rtol=0, atol=1e-8 * float(jnp.max(jnp.abs(exact))))
    # The value is the plain solve's (same steps: the controller watches y alone).
    value = jax.jvp(lambda th: _decay(th, ForwardSensitivity()), (THETA,), (THETA,))[0]
    np.testing.assert_array_equal(value, _decay(THETA, None))


def test_jvp_works_with_an_implicit_runge_kutta_solver():
    tangent = jnp.array([1.0, 0.0, 0.0])
    _, t_out = jax.jvp(
        lambda th: _decay(th, ForwardSensitivity(), diffrax.Kvaerno5()), (THETA,), (tangent,)
    )
    _, exact = jax.jvp(_decay_exact, (THETA,), (tangent,))
    np.testing.assert_allclose(t_out, exact, rtol=0, atol=1e-7)


def test_differentiating_the_end_time_is_refused():
    def end_value(t1):
        ys, _, _ = integrate(
            lambda t, y, a: -y,
            jnp.array(1.0),
            t1,
            jnp.array([0.5]),
            None,
            solver=Rodas5P(),
            rtol=1e-8,
            atol=1e-10,
            max_steps=1000,
            dt0=None,
            adjoint=ForwardSensitivity(),
        )
        return ys[0]

    with pytest.raises(ValueError, match="t0, t1, the save times"):
        jax.jvp(end_value, (jnp.array(1.0),), (jnp.array(1.0),))


@pytest.fixture(scope="module")
def string_jacobians():
    """d mean(X2 over [1, 2] s) / d(E, eta) of the [P14] string model at 1.75 Hz."""
    ts = jnp.linspace(1.0, 2.0, 51)

    def objective(theta, adjoint):
        params = StringParams.human_tendon(E=theta[0], eta=theta[1])
        return jnp.mean(
            simulate(params, 1.75, 2.0, ts=ts, adjoint=adjoint, rtol=1e-10, atol=1e-12).ys[:, 1]
        )

    p = StringParams.human_tendon()
    theta = jnp.array([p.E, p.eta])
    sens = jax.jit(jax.jacfwd(lambda th: objective(th, ForwardSensitivity())))(theta)
    return objective, theta, sens


def test_string_gradient_matches_finite_differences(string_jacobians):
    objective, theta, sens = string_jacobians
    for i in range(2):

        def along(x, i=i):
            return float(objective(theta.at[i].set(x), None))

        fd = central_difference(along, float(theta[i]), rel_step=1e-4)
        assert float(sens[i]) == pytest.approx(fd, rel=1e-5), i


def test_string_gradient_matches_forward_mode_through_the_solver(string_jacobians):
    objective, theta, sens = string_jacobians
    through = jax.jit(jax.jacfwd(lambda th: objective(th, diffrax.ForwardMode())))(theta)
    # Two discretisations of the same derivative: equal to about the tolerance.
    np.testing.assert_allclose(sens, through, rtol=1e-6)
