"""Fixed-end contraction [M12 §3.3, eqs. 19-22] against an independent scipy reference.

`scipy_fec` below is the reference (also used by `benchmarks/mtu_fec.py`): plain
Python floats, `scipy.optimize.brentq` for `l'` on the bracket that `0 <= f_v <=
max(1, C_m)` gives, and `scipy.integrate.solve_ivp` (Radau) integrated piecewise
between the command's jumps, so the discontinuity is handled by restarting rather
than by diffrax's `jump_ts`.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.interpolate
import scipy.optimize

import tendax
from tendax.mtu import fixed_end_contraction

RTOL, ATOL = 1e-10, 1e-12  # tests' solver tolerances (one compile shared by all tests)
N_TS = 1001


def _floats(module, names):
    return {k: float(getattr(module, k)) for k in names}


MUSCLE_FIELDS = ("F_max", "l_opt", "l_o", "eta_m", "v_m", "C_s", "C_l", "C_m", "C_sh",
                 "C_pe", "C_pm", "T_ne", "T_a")


def linear_tendon_force(tendon):
    """`eps -> F_kt` of the linear tendon [M12, eq. 11], written out again here."""
    k = float(tendon.A_t / tendon.x_o * (tendon.V_f * tendon.E_hat
                                          + (1 - tendon.V_f) * tendon.E_m))
    x_o = float(tendon.x_o)
    return lambda eps: k * x_o * eps


LAW_EPS = np.linspace(0.0, 0.24, 2001)  # reference grid, finer than the FEC table's


def multiscale_tendon_force(tendon, eps=LAW_EPS):
    """`eps -> F_kt` of the multiscale law: `tendax.tendon.stress_strain` on a uniform
    grid finer than (and different from) the FEC's table, cubic Hermite between
    (checked against scipy's `CubicHermiteSpline` on first use), written with plain
    floats so that the scipy reference stays fast."""
    ss = tendax.tendon.stress_strain(tendon, eps)
    A_t = float(tendon.A_t)
    F, dF = A_t * np.asarray(ss.sigma_t), A_t * np.asarray(ss.E_t)
    Fl, dFl = F.tolist(), dF.tolist()
    h, n = float(eps[1] - eps[0]), len(eps)

    def fn(e):
        if e <= 0:
            return dFl[0] * e
        k = min(int(e / h), n - 2)
        t = e / h - k
        if t > 1:  # beyond the grid: linear
            return Fl[-1] + dFl[-1] * (e - h * (n - 1))
        t2, t3 = t * t, t * t * t
        return ((2 * t3 - 3 * t2 + 1) * Fl[k] + (t3 - 2 * t2 + t) * h * dFl[k]
                + (3 * t2 - 2 * t3) * Fl[k + 1] + (t3 - t2) * h * dFl[k + 1])

    spline = scipy.interpolate.CubicHermiteSpline(eps, F, dF)
    probe = np.linspace(0.0, float(eps[-1]), 777)
    np.testing.assert_allclose([fn(e) for e in probe], spline(probe), rtol=1e-12,
                               atol=1e-12 * float(np.max(np.abs(F))))
    fn.ss = ss
    return fn


def scipy_fec(muscle, tendon, tendon_force, ts, *, duration=0.5, rtol=RTOL, atol=ATOL):
    """Reference FEC: state `(eps_t, n_e, n_a)`, tetanus `u = 1` on `[0, duration)`.

    **Returns:** dict of numpy arrays `force`, `muscle_velocity`, `eps`, `n_e`, `n_a`.
    """
    p = _floats(muscle, MUSCLE_FIELDS)
    x_o, eta_t = float(tendon.x_o), float(tendon.eta_t)
    c = p["eta_m"] + eta_t
    top = max(1.0, p["C_m"])

    def f_v(v):  # [M12, eq. 18]
        vm = p["v_m"]
        if v <= vm:
            return 0.0
        if v < 0:
            return p["C_s"] * (vm - v) / (p["C_s"] * vm + v)
        return (p["C_m"] * v - p["C_l"] * vm) / (v - p["C_l"] * vm)

    def velocity(eps, n_a):
        l = p["l_o"] - x_o * eps
        A = p["F_max"] * n_a * math.exp(-(((l - p["l_opt"]) / (p["l_opt"] * p["C_sh"]))
                                           ** 2))
        strain = max((l - p["l_o"]) / p["l_o"], 0.0)
        F_km = p["F_max"] * math.expm1(p["C_pe"] / p["C_pm"] * strain) / math.expm1(
            p["C_pe"])
        G = F_km - tendon_force(eps)
        lo, hi = -(G + A * top) / c, -G / c
        pad = 1e-9 * (1 + abs(lo) + abs(hi))
        return scipy.optimize.brentq(lambda v: A * f_v(v) + G + c * v, lo - pad, hi + pad,
                                     xtol=1e-15, rtol=4 * np.finfo(float).eps)

    def rhs(t, y, u):
        v = velocity(y[0], y[2])
        return [-v / x_o, (u - y[1]) / p["T_ne"], (y[1] - y[2]) / p["T_a"]]

    ts = np.asarray(ts, dtype=float)
    ys = np.empty((ts.size, 3))
    y = np.zeros(3)
    edges = [0.0, min(duration, ts[-1]), ts[-1]]
    for k, u in enumerate((1.0, 0.0)):
        a, b = edges[k], edges[k + 1]
        if b <= a:
            continue
        sel = (ts >= a) & ((ts <= b) if k == 1 or b == ts[-1] else (ts < b))
        t_eval = np.unique(np.append(ts[sel], b))
        sol = scipy.integrate.solve_ivp(rhs, (a, b), y, method="Radau", t_eval=t_eval,
                                        args=(u,), rtol=rtol, atol=atol)
        assert sol.success, sol.message
        ys[sel] = sol.y.T[: int(sel.sum())]
        y = sol.y[:, -1]
    v = np.array([velocity(e, a) for e, a in zip(ys[:, 0], ys[:, 2], strict=True)])
    F_kt = np.array([tendon_force(e) for e in ys[:, 0]])
    return {"force": F_kt - eta_t * v, "muscle_velocity": v, "eps": ys[:, 0],
            "n_e": ys[:, 1], "n_a": ys[:, 2]}


@pytest.fixture(scope="module")
def params():
    return tendax.MuscleParams.cat_soleus(), tendax.TendonParams.cat_soleus()


@pytest.fixture(scope="module")
def law(params):
    """The multiscale tendon force on `LAW_EPS` (one `stress_strain` solve)."""
    return multiscale_tendon_force(params[1])


@pytest.fixture(scope="module")
def ts():
    return np.linspace(0.0, 1.0, N_TS)


def _fec(muscle, tendon, ts, model, **kw):
    return fixed_end_contraction(muscle, tendon, t1=float(ts[-1]), ts=ts,
                                 tendon_model=model, rtol=RTOL, atol=ATOL, **kw)


@pytest.mark.parametrize("model", ["linear", "multiscale"])
def test_against_scipy_reference(params, law, ts, model):
    muscle, tendon = params
    res = _fec(muscle, tendon, ts, model)
    force_fn = linear_tendon_force(tendon) if model == "linear" else law
    ref = scipy_fec(muscle, tendon, force_fn, ts)
    peak = np.max(ref["force"])
    # Both solves run at rtol 1e-10; the multiscale table (961 nodes) and the
    # reference's 2001-node spline differ by < 1e-8 of the peak force. Measured:
    # force 1.8e-8 / 3.2e-8 of the peak, speed 1.5e-7 / 4.8e-8 of the peak speed
    # (linear / multiscale). 1e-6 leaves room for solver-setting changes and is far
    # below any modelling error (a 1 % change of any parameter moves the force > 1e-3).
    np.testing.assert_allclose(res.tendon_force, ref["force"], rtol=0, atol=1e-6 * peak)
    vscale = np.max(np.abs(ref["muscle_velocity"]))
    np.testing.assert_allclose(res.fiber_velocity, ref["muscle_velocity"], rtol=0,
                               atol=1e-6 * vscale)
    # n_a just after the jump at 0.5 s: both rtol-1e-10 solves carry ~1e-8 global error
    # there (measured against rtol 1e-11 runs), so 5e-8 absolute.
    np.testing.assert_allclose(res.activation, ref["n_a"], rtol=0, atol=5e-8)
    np.testing.assert_allclose(res.tendon_length - tendon.x_o, tendon.x_o * ref["eps"], rtol=0,
                               atol=1e-6 * np.max(tendon.x_o * ref["eps"]))
    # Geometry [M12, eq. 21]: l + x = l_o + x_o at every save time (round-off).
    np.testing.assert_allclose(res.fiber_length + res.tendon_length, muscle.l_o + tendon.x_o,
                               rtol=1e-14)


def test_plateau_balance(params, law, ts):
    # At the end of the tetanus plateau (t = 0.5 s) the unit has nearly settled: the
    # approach is exponential with a ~60 ms time constant (k_t / (F_max f_v'(0))), so
    # |l'| is < 1e-3 of its largest value, and the static balance
    # F_max n_a f_l(l) + F_km(l) = F_kt holds up to the f_v(l') - 1 and damper terms,
    # i.e. within 2e-3 of the force.
    muscle, tendon = params
    for model in ("linear", "multiscale"):
        res = _fec(muscle, tendon, ts, model)
        i = int(np.argmin(np.abs(ts - 0.5)))
        v = np.asarray(res.fiber_velocity)
        assert abs(v[i]) < 1e-3 * np.max(np.abs(v))
        l = res.fiber_length[i]
        lhs = (muscle.F_max * res.activation[i] * tendax.muscle.force_length(muscle, l)
               + tendax.muscle.passive_force(muscle, l))
        eps = float(res.tendon_length[i] / tendon.x_o - 1.0)
        F_kt = law(eps) if model == "multiscale" else linear_tendon_force(tendon)(eps)
        np.testing.assert_allclose(lhs, F_kt, rtol=2e-3)


def test_long_tetanus_equilibrium_linear(params):
    # A 2 s tetanus settles completely (exp(-2/0.06) ~ 1e-14): the force must equal the
    # static equilibrium F_max f_l(l) = k_t^lin (l_o - l) (n_a = 1, F_km = 0 since
    # l < l_o), solved here by brentq to round-off. rtol 1e-8: the solver tolerance.
    muscle, tendon = params
    ts = np.linspace(0.0, 2.0, N_TS)
    res = _fec(muscle, tendon, ts, "linear", u=tendax.muscle.tetanus(2.0))
    k = 21840.0  # N/m, [M12, eq. 11] for the cat soleus (MODELS.md §2)
    fl = lambda l: math.exp(-(((l - 0.0408) / (0.0408 * 0.35)) ** 2))  # noqa: E731
    l_eq = scipy.optimize.brentq(lambda l: 36.0 * fl(l) - k * (0.0408 - l), 0.02, 0.0408,
                                 xtol=1e-16)
    np.testing.assert_allclose(res.tendon_force[-1], k * (0.0408 - l_eq), rtol=1e-8)
    np.testing.assert_allclose(res.fiber_length[-1], l_eq, rtol=1e-9)
    assert abs(float(res.fiber_velocity[-1])) < 1e-10


def test_long_tetanus_equilibrium_multiscale(params, law):
    # Same with the multiscale tendon: F_max f_l(l) = F_kt(x) with the tendon law on
    # the reference grid (not the FEC's table). rtol 1e-8: solver tolerance plus the
    # 1e-8-relative table error.
    muscle, tendon = params
    ts = np.linspace(0.0, 2.0, N_TS)
    res = _fec(muscle, tendon, ts, "multiscale", u=tendax.muscle.tetanus(2.0))
    l = res.fiber_length[-1]
    F_kt = law(float(res.tendon_length[-1] / tendon.x_o - 1.0))
    np.testing.assert_allclose(muscle.F_max * tendax.muscle.force_length(muscle, l), F_kt,
                               rtol=1e-8)
    np.testing.assert_allclose(res.tendon_force[-1], F_kt, rtol=1e-8)


def test_linear_table_is_eq_11(params):
    # The FEC's linear tendon: k_t^lin = 21.84 N/mm [M12, eq. 11] at every length in
    # tension (also beyond the table) and F_kt = k_t^lin (x - x_o), to round-off (1e-12);
    # compression is the matrix-only branch (1 - V_f) E_m A_t / x_o of every TendonTable.
    _, tendon = params
    table = tendax.mtu.tendon_table(tendon, "linear")
    eps = jnp.linspace(0.0, 0.3, 61)
    x = tendon.x_o * (1 + eps)
    np.testing.assert_allclose(table.stiffness(x), 21840.0, rtol=1e-12)
    np.testing.assert_allclose(tendax.mtu.elastic_force(table, eps),
                               21840.0 * tendon.x_o * eps, rtol=1e-12, atol=1e-12)
    # Energy of the linear spring, k x_o^2 eps^2 / 2 (the Hermite integral is exact).
    np.testing.assert_allclose(table.strain_energy(x), 21840.0 * (tendon.x_o * eps) ** 2 / 2,
                               rtol=1e-12, atol=1e-18)
    k_matrix = (1 - tendon.V_f) * tendon.E_m * tendon.A_t / tendon.x_o
    np.testing.assert_allclose(table.stiffness(0.99 * tendon.x_o), k_matrix, rtol=1e-12)


def test_force_table_against_tendon_law(params, law):
    # The 961-node C1 Hermite table against the law itself at 2001 strains (most off-node):
    # measured 1.1e-7 N (3e-9 of the largest force) and 1e-6 of the largest stiffness,
    # worst where the fibers straighten (eps ~ 0.06); bounds 1e-8 and 5e-6.
    _, tendon = params
    table = tendax.mtu.tendon_table(tendon, "multiscale")
    eps, ss = jnp.asarray(LAW_EPS), law.ss
    F, dF = tendax.mtu.elastic_force(table, eps), tendon.A_t * table.modulus(eps)
    F_ref, dF_ref = tendon.A_t * ss.sigma_t, tendon.A_t * ss.E_t
    np.testing.assert_allclose(F, F_ref, rtol=0, atol=1e-8 * float(jnp.max(F_ref)))
    np.testing.assert_allclose(dF, dF_ref, rtol=0, atol=5e-6 * float(jnp.max(dF_ref)))
