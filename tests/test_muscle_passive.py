"""Muscles at zero excitation: a passive stretch (issue 25).

DeGroote–Fregly:

OpenSim 4.6's `DeGrooteFregly2016Muscle` has no formulation that holds as `a f_L -> 0`
(its explicit one divides by `a f_L` and slows to a halt: `DeGrooteParams`, "Passive and
low activation"); tendax's agreement with it at zero excitation while it can still
integrate is `tests/test_opensim_crosscheck.py::test_degroote_passive_stretch_against_opensim`.
Here the two formulations tendax offers past that point, OpenSim's minimum activation of
its other muscles (`a_min`) and fiber damping (`beta`), are checked against
`scipy.integrate.solve_ivp` (Radau, rtol 1e-12) of the same equations written in numpy.
Thelen and Millard at zero excitation are checked against OpenSim itself
(`test_opensim_crosscheck.py`, `test_opensim_millard.py`).

The [M12] Hill muscle: the paper defines no passive experiment, but its equations hold
at zero excitation: the neural excitation and activation stay exactly 0 [M12, eqs.
13-14], the contractile force `F_max n_a f_l f_v` vanishes, and the fiber is its
parallel spring and damper [M12, eqs. 15-16] in series with the tendon; the damper
(`eta_m + eta_t > 0`, required) keeps the fiber velocity finite. Checked against
solve_ivp of that spring-damper.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tendax.mtu import DeGrooteTendon, Isokinetic, MuscleTendonUnit, simulate_contraction
from tendax.muscle import DeGrooteParams, MuscleParams, passive_force

T1, SPEED, L_MT0 = 0.3, 0.1, 0.3
TS = np.linspace(0.0, T1, 7)
STRETCH = Isokinetic(length=L_MT0, speed=SPEED, t_start=0.0, duration=T1)
# Two members: a minimum activation (undamped fiber), and fiber damping (a_min = 0).
A_MIN = np.array([0.01, 0.0])
BETA = np.array([0.0, 0.01])


def _muscle(a_min, beta):
    return DeGrooteParams(alpha_opt=0.2, a_0=0.02, a_min=a_min, beta=beta)


@pytest.fixture(scope="module")
def passive():
    unit = MuscleTendonUnit(_muscle(A_MIN, BETA), DeGrooteTendon())
    return simulate_contraction(unit, STRETCH, t1=T1, ts=TS, excitation=0.0, rtol=1e-10,
                                atol=1e-12)


def _curves():
    """DeGroote's curves in numpy, from tendax's constants (each curve is checked against
    OpenSim to 1e-12 in tests/test_muscle_degroote.py; this checks the solve)."""
    from tendax.muscle import _degroote as d

    def f_l(x):
        return sum(b1 * np.exp(-0.5 * (x - b2) ** 2 / (b3 + b4 * x) ** 2)
                   for b1, b2, b3, b4 in d._FL_TERMS)

    def f_v(v):
        return d._FV_D1 * np.arcsinh(d._FV_D2 * v + d._FV_D3) + d._FV_D4

    def f_v_inv(f):
        return (np.sinh((f - d._FV_D4) / d._FV_D1) - d._FV_D3) / d._FV_D2

    def f_pe(x, e0):
        off = np.exp(d._PE_K * (d._PE_L_MIN - 1.0) / e0)
        return (np.exp(d._PE_K * (x - 1.0) / e0) - off) / (np.exp(d._PE_K) - off)

    def f_t(x, eps0):
        k = np.log((1.0 + d._T_C3) / d._T_C1) / (1.0 + eps0 - d._T_C2)
        return d._T_C1 * np.exp(k * (x - d._T_C2)) - d._T_C3

    return f_l, f_v, f_v_inv, f_pe, f_t


def _reference(m, tendon, l0):
    """The same muscle in numpy: state `(l, a)`, the velocity from the fiber equilibrium
    (closed form undamped; a bracketed scalar root when damped)."""
    from scipy.optimize import brentq

    f_l, f_v, f_v_inv, f_pe, f_t = _curves()
    F_max, l_opt, e0, l_s, eps0 = (float(x) for x in (m.F_max, m.l_opt, m.e0, tendon.l_s,
                                                      tendon.eps0))
    h = l_opt * np.sin(float(m.alpha_opt))
    vs = float(m.v_max) * l_opt
    a_min, beta = float(m.a_min), float(m.beta)
    tau_a, tau_d, b = float(m.tau_a), float(m.tau_d), float(m.b)

    def tendon_force(t, along):
        return F_max * f_t((L_MT0 + SPEED * t - along) / l_s, eps0)

    def rhs(t, y):
        l, a = y
        along = np.sqrt(l**2 - h**2)
        cos = along / l
        F_T = tendon_force(t, along)
        A = F_max * max(a, a_min) * f_l(l / l_opt)
        P = F_max * f_pe(l / l_opt, e0)
        if beta == 0:
            v = vs * f_v_inv((F_T / cos - P) / A)
        else:
            c = F_max * beta / vs
            w = abs(F_T / cos - P - A) / c + 1e-9
            v = brentq(lambda v: A * f_v(v / vs) + P + c * v - F_T / cos, -w, w,
                       xtol=1e-15, rtol=1e-14)
        z = 0.5 + 1.5 * a
        sw = 0.5 * np.tanh(b * (0.0 - a))
        return [v, ((sw + 0.5) / (tau_a * z) + (0.5 - sw) * z / tau_d) * (0.0 - a)]

    sol = solve_ivp(rhs, (0.0, T1), [l0, float(m.a_0)], method="Radau", t_eval=TS,
                    rtol=1e-12, atol=1e-14)
    assert sol.success, sol.message
    l, a = sol.y
    return tendon_force(TS, np.sqrt(l**2 - h**2)), l, a


@pytest.mark.parametrize("k,label", [(0, "a_min = 0.01"), (1, "beta = 0.01")])
def test_passive_stretch_against_solve_ivp(passive, k, label):
    # The activation state decays from 0.02 to 1.2e-11 by 0.3 s; tendax's Kvaerno5 at
    # rtol 1e-10 against Radau at 1e-12 of the same equations (232 and 193 steps):
    # measured force error 3.1e-8 / 3.5e-8 of the peak (130 N / 125 N), fiber length
    # 5e-10 / 6e-10 relative, activation state 3e-11 / 2e-11; asserted at 1e-6 / 1e-8.
    m = _muscle(float(A_MIN[k]), float(BETA[k]))
    F, l, a = _reference(m, DeGrooteTendon(), float(passive.fiber_length[k, 0]))
    assert float(np.min(a)) < 1e-8  # deep in the passive regime
    err = np.max(np.abs(np.asarray(passive.tendon_force[k]) - F)) / np.max(F)
    assert err < 1e-6, f"{label}: tendon force off by {err:.2e} of the peak"
    np.testing.assert_allclose(passive.fiber_length[k], l, rtol=1e-8, err_msg=label)
    # The activation state is OpenSim's (unclamped); the reported one is what the curves
    # see, max(a, a_min).
    np.testing.assert_allclose(passive.state[k, :, 1], a, rtol=0, atol=1e-10)
    np.testing.assert_allclose(passive.activation[k], np.maximum(a, A_MIN[k]), rtol=0,
                               atol=1e-10)
    assert np.all(np.diff(np.asarray(passive.tendon_force[k])[2:]) > 0)  # follows the stretch


def test_undamped_passive_degroote_is_refused_at_once():
    # OpenSim's default DeGroote muscle (beta = 0, no minimum activation) at a constant
    # zero excitation: the solve used to run out of steps after ~38 s; now a ValueError
    # before any solve names both formulations.
    unit = MuscleTendonUnit(DeGrooteParams(alpha_opt=0.2, a_0=0.02), DeGrooteTendon())
    with pytest.raises(ValueError, match=r"a_min=0\.01.*beta=0\.01"):
        simulate_contraction(unit, STRETCH, t1=T1, ts=TS, excitation=0.0)



def test_hill_passive_stretch_is_its_spring_and_damper():
    # [M12] muscle (l_o = l_opt = 40.8 mm, F_max 36 N, eta_m 8 N s/m, no pennation) with
    # an undamped DeGroote tendon, stretched at 0.08 m/s from slack for 0.3 s at zero
    # excitation. Reference: l' = (F_T(l_MT - l) - F_km(l)) / eta_m. Measured: force
    # 2.7e-8 of the peak (29.9 N), fiber length 4.2e-10 relative; asserted 1e-6, 1e-8.
    m, tendon = MuscleParams(), DeGrooteTendon(l_s=0.055, eps0=0.04)
    l_mt0, speed = float(m.l_o) + 0.055, 0.08
    path = Isokinetic(length=l_mt0, speed=speed, t_start=0.0, duration=T1)
    res = simulate_contraction(MuscleTendonUnit(m, tendon), path, t1=T1, ts=TS,
                               excitation=0.0, rtol=1e-10, atol=1e-12)
    assert np.all(np.asarray(res.activation) == 0.0)
    assert np.all(np.asarray(res.state[:, 1:]) == 0.0)  # (n_e, n_a)
    f_t = _curves()[4]
    F_max, eta_m = float(m.F_max), float(m.eta_m)

    def tendon_force(t, l):
        return F_max * f_t((l_mt0 + speed * t - l) / 0.055, 0.04)

    def rhs(t, y):
        return [(tendon_force(t, y[0]) - float(passive_force(m, y[0]))) / eta_m]

    sol = solve_ivp(rhs, (0.0, T1), [float(res.fiber_length[0])], method="Radau",
                    t_eval=TS, rtol=1e-12, atol=1e-15)
    assert sol.success, sol.message
    F = tendon_force(TS, sol.y[0])
    assert np.max(F) > 0.1 * F_max  # the passive spring is well engaged
    err = np.max(np.abs(np.asarray(res.tendon_force) - F)) / np.max(F)
    assert err < 1e-6, f"tendon force off by {err:.2e} of the peak"
    np.testing.assert_allclose(res.fiber_length, sol.y[0], rtol=1e-8)
