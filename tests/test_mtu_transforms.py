"""Fixed-end contraction under jax transforms: gradients vs finite differences, vmap vs
a loop, the implicit velocity solve, and bad input [M12 §3.3]."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize

import tendax
from tendax.mtu import fiber_velocity_root, fixed_end_contraction

RTOL, ATOL = 1e-10, 1e-12  # same settings as test_mtu_reference: one forward compile
TS = np.linspace(0.0, 1.0, 1001)
THETA0 = np.array([36.0, 4.0, 0.5, 0.075])  # F_max (N), eta_t (N s/m), V_f, r_a
NAMES = ("F_max", "eta_t", "V_f", "r_a")


def _outputs(theta):
    F_max, eta_t, V_f, r_a = theta[0], theta[1], theta[2], theta[3]
    muscle = tendax.MuscleParams(F_max=F_max)
    tendon = tendax.TendonParams.cat_soleus(eta_t=eta_t, V_f=V_f, r_a=r_a)
    res = fixed_end_contraction(muscle, tendon, ts=TS, rtol=RTOL, atol=ATOL)
    return jnp.stack([res.peak_force(), res.time_to_fraction(0.5)])


def test_gradients_against_finite_differences():
    # d(peak force, time to half peak)/d(F_max, eta_t, V_f, r_a) by reverse mode
    # through diffrax and the implicit-function-theorem velocity solve, against
    # central differences with a relative step 1e-4. At rtol 1e-10 the FD noise is
    # ~1e-10/1e-4 = 1e-6 and the truncation ~1e-8, so 1e-4 of the largest entry of
    # each row is a safe bound that a wrong derivative (any missing term) exceeds.
    jac = np.asarray(jax.jacrev(_outputs)(jnp.asarray(THETA0)))
    fd = np.empty_like(jac)
    for j in range(4):
        h = 1e-4 * THETA0[j]
        up, down = THETA0.copy(), THETA0.copy()
        up[j] += h
        down[j] -= h
        fd[:, j] = (np.asarray(_outputs(jnp.asarray(up)))
                    - np.asarray(_outputs(jnp.asarray(down)))) / (2 * h)
    for row, what in enumerate(("peak force", "time to half peak")):
        scale = np.max(np.abs(fd[row] * THETA0))  # compare elasticities d out / d ln p
        err = np.abs(jac[row] - fd[row]) * THETA0
        assert np.all(err <= 1e-4 * scale), (what, dict(zip(NAMES, jac[row], strict=True)),
                                             dict(zip(NAMES, fd[row], strict=True)))
    # Physics signs: a stronger muscle pulls harder; a stiffer tendon (more collagen)
    # raises the plateau force (less muscle shortening, f_l closer to 1).
    assert jac[0, 0] > 0 and jac[0, 2] > 0


def test_vmap_equals_loop():
    # A 3-member grid over (F_max, eta_t, r_a) in one vmapped call against three
    # separate calls. Batched, the members' step sequences may differ from the
    # unbatched ones in the last bits (batched linear algebra rounds differently and
    # an accept/reject decision can flip), so they agree to the solvers' global error,
    # ~1e-8 of the force at rtol 1e-10 (measured: 7e-9); bound 3e-8 of F_max. The fiber
    # length (the state l / l_opt, error-controlled at rtol 1e-10): measured 1.0e-9
    # relative, bound 3e-9.
    F = jnp.array([30.0, 36.0, 42.0])
    eta = jnp.array([2.0, 4.0, 6.0])
    ra = jnp.array([0.06, 0.075, 0.09])

    def one(F_max, eta_t, r_a):
        res = fixed_end_contraction(
            tendax.MuscleParams(F_max=F_max),
            tendax.TendonParams.cat_soleus(eta_t=eta_t, r_a=r_a),
            ts=TS, rtol=RTOL, atol=ATOL,
        )
        return res.tendon_force, res.fiber_length

    forces, lengths = jax.vmap(one)(F, eta, ra)
    for i in range(3):
        f_i, l_i = one(float(F[i]), float(eta[i]), float(ra[i]))
        np.testing.assert_allclose(forces[i], f_i, rtol=0, atol=3e-8 * float(F[i]))
        np.testing.assert_allclose(lengths[i], l_i, rtol=3e-9)


def test_m12_fiber_velocity_root_and_ift():
    # The bracketed Newton root against brentq (1e-14 m/s, round-off), and its
    # implicit-function-theorem derivatives against central differences (rtol 1e-6).
    muscle = tendax.MuscleParams.cat_soleus()
    f_v = jax.jit(lambda s: tendax.muscle.force_velocity(muscle, s))
    solve = jax.jit(lambda A, G, c: fiber_velocity_root(A, G, c, muscle))
    grad = jax.jit(jax.grad(lambda A, G, c: fiber_velocity_root(A, G, c, muscle),
                            argnums=(0, 1, 2)))
    cases = [(30.0, -5.0, 12.0), (30.0, 3.0, 12.0), (0.5, -20.0, 12.0), (0.0, -2.0, 12.0),
             (20.0, -0.1, 8.0)]
    for A, G, c in cases:
        v = float(solve(A, G, c))
        ref = scipy.optimize.brentq(
            lambda s, A=A, G=G, c=c: A * float(f_v(s)) + G + c * s, -10.0, 10.0,
            xtol=1e-16,
        )
        assert abs(v - ref) < 1e-14, (A, G, c, v, ref)
    for A, G, c in cases[:3]:
        g = grad(A, G, c)
        for k, x in enumerate((A, G, c)):
            h = 1e-6 * max(abs(x), 1.0)
            up, dn = [A, G, c], [A, G, c]
            up[k] += h
            dn[k] -= h
            fd = (float(solve(*up)) - float(solve(*dn))) / (2 * h)
            np.testing.assert_allclose(g[k], fd, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize(
    "muscle_kw,tendon_kw,call_kw,match",
    [
        (dict(F_max=0.0), {}, {}, "F_max"),
        (dict(F_max=-36.0), {}, {}, "F_max"),
        (dict(T_ne=0.0), {}, {}, "T_ne"),
        (dict(T_a=-1.0), {}, {}, "T_a"),
        (dict(l_opt=0.0), {}, {}, "l_opt"),
        (dict(v_m=0.0), {}, {}, "v_m"),
        (dict(v_m=0.2), {}, {}, "v_m"),
        ({}, dict(x_o=0.0), {}, "x_o"),
        ({}, dict(A_t=-1e-6), {}, "A_t"),
        (dict(eta_m=0.0), dict(eta_t=0.0), {}, "eta_m"),
        ({}, {}, dict(t1=0.0), "t1"),
        ({}, {}, dict(t1=-1.0), "t1"),
        ({}, {}, dict(t1=0.5, ts=np.linspace(0, 1, 11)), "ts"),
        ({}, {}, dict(tendon_model="elastic"), "tendon_model"),
        ({}, {}, dict(u=3.0), r"u must lie in \[0, 1\]"),
        ({}, {}, dict(u="tetanus"), "u must be None"),
    ],
)
def test_bad_input(muscle_kw, tendon_kw, call_kw, match):
    muscle = tendax.MuscleParams(**muscle_kw)
    tendon = tendax.TendonParams.cat_soleus(**tendon_kw)
    with pytest.raises(ValueError, match=match):
        fixed_end_contraction(muscle, tendon, **{"ts": None, **call_kw})
