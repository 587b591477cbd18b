"""Kelvin--Voigt load cycle of the tendon [M12 §2.2, Fig. 3]: hysteresis against
eta_t, energy balance of the loop, scipy reference, gradients."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate

from tendax.tendon import TendonParams, force_table, hysteresis, load_cycle, running_force
from tendax.tendon._figures import ETAS, T_LOOP

# The CLI's cycle (0.35 s, 701 samples) and eta grid, so the compiled solves are shared.
T1 = T_LOOP
TS = np.linspace(0.0, T1, 701)


@pytest.fixture(scope="module")
def cat():
    return TendonParams.cat_soleus()


@pytest.fixture(scope="module")
def table(cat):
    return force_table(cat)


@pytest.fixture(scope="module")
def cycle(cat, table):
    return load_cycle(cat, running_force, T1, ts=TS, table=table)


def with_eta(p, eta):
    return eqx.tree_at(lambda q: q.eta_t, p, jnp.asarray(eta, dtype=float))


def test_hysteresis_increases_with_eta(cat, table):
    etas = jnp.asarray(ETAS[1:])  # 0.5, 1, ..., 8 N s/m
    h = jax.vmap(lambda e: load_cycle(with_eta(cat, e), running_force, T1,
                                      ts=jnp.array([0.0, T1]), table=table).hysteresis)(etas)
    h = np.asarray(h)
    assert np.all(np.diff(h) > 0), h
    # Physiological 10-30 % for eta_t in (2, 6) N s/m [M12, Fig. 3b] with the 0.15 s
    # running pulse (the profile is ours; see running_force).
    at = lambda e: h[int(np.argmin(np.abs(ETAS[1:] - e)))]
    assert 0.10 < at(2.0) < at(6.0) < 0.30, h
    # h -> 0 linearly as eta_t -> 0 (dissipation ~ eta_t x'^2 with x' -> elastic
    # rate): h(0.5)/h(1) = 1/2 up to the O(eta_t) lag of x behind the force (10 %).
    np.testing.assert_allclose(at(0.5) / at(1.0), 0.5, rtol=0.1)
    # hysteresis() is the same number.
    np.testing.assert_allclose(hysteresis(cat, table=table), at(4.0), rtol=1e-12)


def test_zero_hysteresis_without_dashpot(cat, table):
    p0 = TendonParams.cat_soleus(eta_t=0.0)
    c = load_cycle(p0, running_force, T1, ts=TS[::5], table=table)
    assert float(c.hysteresis) == 0.0 and float(np.max(c.loading_work)) > 0
    # The elastic path is the static curve: F_kt(x(t)) = F(t) to table accuracy.
    np.testing.assert_allclose(table.force(cat.x_o + c.elongation), c.force, atol=1e-7)


def test_energy_balance(cat, cycle):
    # Work in = stored elastic energy + dissipated: integrated in the same solve
    # (rtol 1e-9): 1e-7 of the work scale.
    scale = float(np.max(cycle.loading_work))
    np.testing.assert_allclose(cycle.work - cycle.stored, cycle.dissipated, rtol=0,
                               atol=1e-7 * scale)
    # From the saved samples only (trapezoid, h = 5e-4 s): loop area oint F dx and
    # int eta x'^2 dt against the ODE's dissipated energy, 2e-4 relative (the
    # trapezoid error measured 4e-5).
    x, F, v = (np.asarray(a) for a in (cycle.elongation, cycle.force, cycle.velocity))
    loop = np.trapezoid(F, x)
    visc = np.trapezoid(cat.eta_t * v**2, TS)
    D = float(cycle.dissipated[-1])
    assert abs(float(x[-1])) < 1e-9 * float(np.max(x))  # the loop is closed at t1
    np.testing.assert_allclose(loop, D, rtol=2e-4)
    np.testing.assert_allclose(visc, D, rtol=2e-4)
    np.testing.assert_allclose(cycle.hysteresis, D / float(cycle.loading_work[-1]),
                               rtol=1e-15)


def test_against_scipy(cat, table, cycle):
    # Same equation x' = (F - F_kt(x)) / eta_t with scipy Radau (rtol 1e-10), the
    # force table's nodes re-interpolated in numpy (cubic Hermite): elongation to
    # 1e-6 of its peak.
    nodes_s, nodes_m = np.asarray(table.sigma), np.asarray(table.slope)
    e_max = float(table.eps_max)
    h = e_max / (nodes_s.size - 1)

    def fk(x):
        e = x / cat.x_o - 1
        if e < 0:
            return cat.A_t * float(table.matrix_modulus) * e
        i = min(int(e / h), nodes_s.size - 2)
        t = e / h - i
        s = ((2 * t**3 - 3 * t**2 + 1) * nodes_s[i] + (t**3 - 2 * t**2 + t) * h * nodes_m[i]
             + (-2 * t**3 + 3 * t**2) * nodes_s[i + 1] + (t**3 - t**2) * h * nodes_m[i + 1])
        return cat.A_t * s

    def rhs(t, y):
        f = 10.0 * np.sin(np.pi * min(t / 0.15, 1.0)) ** 2
        return [(f - fk(cat.x_o + y[0])) / cat.eta_t]

    sol = integrate.solve_ivp(rhs, (0, T1), [0.0], method="Radau", t_eval=TS[::50],
                              rtol=1e-10, atol=1e-14)
    assert sol.success
    peak = float(np.max(cycle.elongation))
    np.testing.assert_allclose(cycle.elongation[::50], sol.y[0], rtol=0, atol=1e-6 * peak)


def test_samples_match_callable(cat, table, cycle):
    # Linearly interpolated samples (h = 5e-4 s) of the same pulse: interpolation
    # error ~h^2 F''/8 ~ 1e-4 of the peak force; elongation to 1e-4 of its peak
    # (measured 6e-5).
    samples = running_force(TS)
    c = load_cycle(cat, samples, T1, ts=TS, table=table)
    peak = float(np.max(cycle.elongation))
    np.testing.assert_allclose(c.elongation, cycle.elongation, rtol=0, atol=1e-4 * peak)
    c2 = load_cycle(cat, (TS, samples), T1, ts=TS, table=table)
    # Same samples, times from linspace(0, 1) * t1 against TS (rounding), but the
    # adaptive steps meet the interpolation kinks differently: 1e-6 of the peak.
    np.testing.assert_allclose(c2.elongation, c.elongation, rtol=0, atol=1e-6 * peak)


def test_hysteresis_gradient_wrt_eta(cat, table):
    # d hysteresis / d eta_t (table fixed; the elastic fields' gradients are tested in
    # test_tendon.py) against a central difference. Step 1e-3 relative: truncation
    # ~1e-7; the adaptive step selection (not differentiated) leaves the gradient
    # O(rtol / step) ~ 1e-5 off the smooth derivative. Tolerance 5e-4 relative.
    # throw=False: under jax.grad a failure gives NaN (the comparison then fails) and
    # the program holds no host callback, so the persistent cache keeps it.
    h_of = lambda e: hysteresis(with_eta(cat, e), table=table, throw=False)
    g = float(jax.grad(h_of)(4.0))
    fd = (float(h_of(4.0 + 4e-3)) - float(h_of(4.0 - 4e-3))) / 8e-3
    np.testing.assert_allclose(g, fd, rtol=5e-4)


def test_bad_input(cat):
    with pytest.raises(ValueError, match="t1"):
        load_cycle(cat, running_force, 0.0, ts=TS)
    with pytest.raises(ValueError, match="ts"):
        load_cycle(cat, running_force, T1, ts=TS[::-1])
    with pytest.raises(ValueError, match="eta_t"):
        load_cycle(TendonParams.cat_soleus(eta_t=-1.0), running_force, T1, ts=TS)
    with pytest.raises(ValueError, match="samples"):
        load_cycle(cat, np.array([0.0, np.nan, 1.0]), T1, ts=TS)
