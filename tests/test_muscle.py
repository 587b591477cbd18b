"""Hill-type muscle functions [M12 eqs. 12-18], commands and activation [eqs. 13-14]."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference

import tendax
from tendax.muscle import (
    MuscleParams,
    Pulse,
    Ramp,
    Samples,
    activation,
    force_length,
    force_velocity,
    force_velocity_slope,
    passive_force,
    tetanus,
    twitch,
)

P = MuscleParams.cat_soleus()


def test_table2_preset():
    # [M12, Table 2] values, and l_o = l_opt as assumed in [M12] §4.1 (exact).
    p = MuscleParams.cat_soleus()
    assert (p.F_max, p.l_opt, p.eta_m, p.v_m) == (36.0, 0.0408, 8.0, -0.19)
    assert (p.C_s, p.C_l, p.C_m, p.C_sh, p.C_pe, p.C_pm) == (0.15, 0.0734, 1.5, 0.35,
                                                              10.0, 0.55)
    assert p.l_o == p.l_opt and (p.T_ne, p.T_a) == (0.035, 0.01)
    assert tendax.MuscleParams is MuscleParams


def test_force_velocity_anchor_values():
    # f_v(0) = 1 and f_v(v_m) = 0 exactly from eq. 18 (round-off only: 1e-15).
    np.testing.assert_allclose(force_velocity(P, 0.0), 1.0, atol=1e-15)
    np.testing.assert_allclose(force_velocity(P, P.v_m), 0.0, atol=1e-15)
    np.testing.assert_allclose(force_velocity(P, 2 * P.v_m), 0.0, atol=0)
    # Fast lengthening tends to C_m: f_v(v) - C_m = O(C_l v_m / v) -> 1e-8 at 1e6 m/s.
    np.testing.assert_allclose(force_velocity(P, 1e6), P.C_m, rtol=1e-7)


@pytest.mark.parametrize("v0", [0.0, -0.19])
def test_force_velocity_continuous(v0):
    # One-sided values 1e-10 m/s apart differ by slope * 2e-10 < 1e-8 (slopes ~40 s/m).
    left, right = force_velocity(P, v0 - 1e-10), force_velocity(P, v0 + 1e-10)
    assert abs(float(left) - float(right)) < 1e-8


def test_force_velocity_monotone_and_slope():
    v = jnp.linspace(-0.3, 0.5, 2001)
    f = force_velocity(P, v)
    assert float(jnp.min(jnp.diff(f))) >= 0.0  # non-decreasing, exactly (no tolerance)
    # The analytic slope used by Newton against central differences (rtol 1e-7, the
    # FD truncation at h = 1e-7 m/s), on points away from the kinks at v_m and 0.
    fv = jax.jit(lambda s: force_velocity(P, s))
    for x in (-0.15, -0.05, -0.001, 0.002, 0.1, 2.0):
        fd = central_difference(lambda s: float(fv(s)), x, abs_step=1e-7)
        np.testing.assert_allclose(force_velocity_slope(P, x), fd, rtol=1e-7)
    # jax.grad is finite everywhere, kinks included (the branches are clipped).
    g = jax.jit(jax.vmap(jax.grad(lambda s: force_velocity(P, s))))(v)
    assert bool(jnp.all(jnp.isfinite(g)))


def test_force_length():
    # f_l(l_opt) = 1 exactly; f_l(l_opt (1 +- C_sh)) = 1/e (eq. 17, round-off 1e-15).
    np.testing.assert_allclose(force_length(P, P.l_opt), 1.0, rtol=1e-15)
    for s in (1.0, -1.0):
        np.testing.assert_allclose(force_length(P, P.l_opt * (1 + s * P.C_sh)),
                                   math.exp(-1.0), rtol=1e-14)


def test_passive_force():
    # F_km(l_o (1 + C_pm)) = F_max by eq. 16 (round-off 1e-14); zero below l_o;
    # continuous at l_o.
    np.testing.assert_allclose(passive_force(P, P.l_o * (1 + P.C_pm)), P.F_max, rtol=1e-14)
    assert float(passive_force(P, 0.9 * P.l_o)) == 0.0
    assert float(passive_force(P, P.l_o)) == 0.0
    assert float(passive_force(P, P.l_o * (1 + 1e-12))) < 1e-9
    x = 0.1 * P.l_o
    expect = 36.0 * math.expm1(10.0 / 0.55 * 0.1) / math.expm1(10.0)
    np.testing.assert_allclose(passive_force(P, P.l_o + x), expect, rtol=1e-14)


def _step_response(p, t):
    """Closed form of eqs. 13-14 for u = h(t), n_e(0) = n_a(0) = 0."""
    t = np.maximum(t, 0.0)
    Tn, Ta = p.T_ne, p.T_a
    n_e = 1 - np.exp(-t / Tn)
    n_a = 1 - (Tn * np.exp(-t / Tn) - Ta * np.exp(-t / Ta)) / (Tn - Ta)
    return n_e, n_a


def test_activation_tetanus_closed_form():
    # The system is linear: the pulse response is S(t) - S(t - 0.5). The solve runs at
    # rtol 1e-10 with the jump handed to the controller, so 1e-8 absolute holds.
    ts = jnp.linspace(0.0, 1.0, 401)
    n_e, n_a = activation(P, tetanus(), ts)
    t = np.asarray(ts)
    e1, a1 = _step_response(P, t)
    e2, a2 = _step_response(P, t - 0.5)
    e2, a2 = np.where(t >= 0.5, e2, 0.0), np.where(t >= 0.5, a2, 0.0)
    np.testing.assert_allclose(n_e, e1 - e2, atol=1e-8)
    np.testing.assert_allclose(n_a, a1 - a2, atol=1e-8)


def test_commands():
    # Values exactly as defined (exact comparisons of simple arithmetic).
    u = tetanus()
    assert [float(u(t)) for t in (0.0, 0.25, 0.4999, 0.5, 0.7)] == [1, 1, 1, 0, 0]
    np.testing.assert_array_equal(u.jump_ts(), [0.0, 0.5])
    tw = twitch(t_on=0.1, width=0.01)
    assert float(tw(0.105)) == 1.0 and float(tw(0.111)) == 0.0
    r = Ramp(t_start=0.1, t_end=0.3, amplitude=0.8)
    np.testing.assert_allclose([r(0.0), r(0.2), r(0.5)], [0.0, 0.4, 0.8], rtol=1e-15)
    s = Samples([0.0, 0.1, 0.3], [0.0, 1.0, 0.5])
    np.testing.assert_allclose([s(0.05), s(0.2), s(1.0)], [0.5, 0.75, 0.5], rtol=1e-15)
    z = Samples([0.0, 0.1, 0.3], [0.0, 1.0, 0.5], hold="zero")
    np.testing.assert_allclose([z(0.05), z(0.1), z(0.2), z(1.0)], [0.0, 1.0, 1.0, 0.5])


def test_spline_samples_are_scipys_natural_spline():
    # Independent: scipy's natural cubic spline of the same samples, to 1e-14; ends held,
    # only the two ends are jump times; M records: record m is the spline of row m.
    from scipy.interpolate import CubicSpline

    t = np.array([0.0, 0.05, 0.12, 0.2, 0.31, 0.4])
    v = np.array([[0.1, 0.5, 0.9, 0.4, 0.6, 0.2], [0.3, 0.2, 0.25, 0.8, 0.7, 0.9]])
    tq = np.linspace(0.0, 0.4, 57)
    for m in range(2):
        u = Samples(t, v[m], hold="spline")
        np.testing.assert_allclose(jax.vmap(u)(tq), CubicSpline(t, v[m], bc_type="natural")(tq),
                                   rtol=0, atol=1e-14)
        np.testing.assert_allclose([u(-1.0), u(0.5)], [v[m, 0], v[m, -1]], rtol=1e-15)
    records = Samples(t, v, hold="spline")
    assert records.n_records == 2 and records.coefficients.shape == (2, 3, 5)
    np.testing.assert_array_equal(records.jump_ts(), [0.0, 0.4])
    one = jax.tree.map(lambda x: x[1] if x.ndim >= 2 else x, records)
    np.testing.assert_allclose(one(0.17), Samples(t, v[1], hold="spline")(0.17), rtol=1e-15)
    with pytest.raises(ValueError, match="at least 3"):
        Samples([0.0, 0.1], [0.0, 1.0], hold="spline")
    with pytest.raises(ValueError, match="'spline'"):
        Samples(t, v[0], hold="cubic")


@pytest.mark.parametrize(
    "field,value,match",
    [("F_max", -1.0, "F_max"), ("F_max", 0.0, "F_max"), ("T_ne", 0.0, "T_ne"),
     ("T_a", -0.01, "T_a"), ("l_opt", 0.0, "l_opt"), ("l_o", -1.0, "l_o"),
     ("v_m", 0.0, "v_m"), ("v_m", 0.19, "v_m"), ("C_sh", 0.0, "C_sh"),
     ("eta_m", float("nan"), "eta_m")],
)
def test_bad_muscle_params(field, value, match):
    with pytest.raises(ValueError, match=match):
        MuscleParams(**{field: value}).check()


def test_bad_commands():
    with pytest.raises(ValueError, match="duration"):
        Pulse(duration=0.0)
    with pytest.raises(ValueError, match="t_end"):
        Ramp(t_start=0.2, t_end=0.1)
    with pytest.raises(ValueError, match="increasing"):
        Samples([0.0, 0.2, 0.1], [0.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="ts"):
        activation(P, tetanus(), jnp.array([0.0, 0.5, 0.2]))
