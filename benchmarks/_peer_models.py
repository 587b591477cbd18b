"""The [P14] string model written again for the peers of `benchmarks/peers.py`.

Written from the model's equations (docs/string.md, [P14, eq. 17]), not from tendax's
code, so that agreement with `tendax.string.vector_field` is a check:

    X1' = X3
    X2' = X4
    X3' = -beta X3 - alpha X2 X1 - alpha W X1^3 - alpha Z cos(2 pi f t)
    X4' = -omega_n^2 X2 - omega_n^2 W X1^2

with `A = pi d^2 / 4`, `W = pi^2 / (4 L)`, `omega_n^2 = E A / (L M)`,
`beta = eta d L / (rho A)`, `alpha = pi^2 E / (rho L^3)` [P14, eqs. 11, 13].

The forward sensitivities with respect to `ln E` and `ln eta` (for the gradient
workload) obey `s' = J s + df/dln(p)`, with `J` the Jacobian of the right-hand side:
`alpha` and `omega_n^2` are proportional to `E`, `beta` to `eta`.

Here: the coefficients, numpy right-hand sides and Jacobians (scipy Radau, the
reference), numba `cfunc`s (numbalsoda) and casadi SX functions (CVODES, IDAS). The
peers are imported lazily: only the ones that run need to be installed.
"""

from __future__ import annotations

import functools
import math

import numpy as np

#: [P14, Table 1]: the human tendon.
TABLE1 = dict(d_T=0.003, L=0.15, M=2.0, rho=1000.0, E=20e6, eta=20e7, Z=0.01)

#: Layout of the coefficient vector passed to every peer (`coefficients`).
COEFFS = ("alpha", "beta", "W", "wn2", "Z", "omega")


def coefficients(freq, E=TABLE1["E"], eta=TABLE1["eta"], **overrides) -> np.ndarray:
    """`(alpha, beta, W, omega_n^2, Z, 2 pi f)` of [P14, eqs. 11, 13, 16] (SI)."""
    p = dict(TABLE1, E=E, eta=eta, **overrides)
    area = math.pi * p["d_T"] ** 2 / 4
    return np.array(
        [
            math.pi**2 * p["E"] / (p["rho"] * p["L"] ** 3),
            p["eta"] * p["d_T"] * p["L"] / (p["rho"] * area),
            math.pi**2 / (4 * p["L"]),
            p["E"] * area / (p["L"] * p["M"]),
            p["Z"],
            2 * math.pi * float(freq),
        ]
    )


# --------------------------------------------------------------------------- numpy
def rhs(t, y, c):
    """[P14, eq. 17], numpy; `c` from `coefficients`."""
    alpha, beta, W, wn2, Z, omega = c
    x1, x2, x3, x4 = y[0], y[1], y[2], y[3]
    return np.array(
        [
            x3,
            x4,
            -beta * x3 - alpha * x2 * x1 - alpha * W * x1**3 - alpha * Z * np.cos(omega * t),
            -wn2 * x2 - wn2 * W * x1**2,
        ]
    )


def jac(t, y, c):
    """Jacobian of `rhs` with respect to `y`."""
    alpha, beta, W, wn2 = c[0], c[1], c[2], c[3]
    x1, x2 = y[0], y[1]
    return np.array(
        [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [-alpha * x2 - 3 * alpha * W * x1**2, -alpha * x1, -beta, 0.0],
            [-2 * wn2 * W * x1, -wn2, 0.0, 0.0],
        ]
    )


def rhs_sens(t, y, c):
    """State (4) and its sensitivities to ln E (4) and ln eta (4): 12 equations."""
    alpha, beta, W, wn2, Z, omega = c
    x = y[:4]
    J = jac(t, x, c)
    z0 = Z * np.cos(omega * t)
    g_E = np.array(
        [0.0, 0.0, -alpha * (x[1] * x[0] + W * x[0] ** 3 + z0), -wn2 * (x[1] + W * x[0] ** 2)]
    )
    g_eta = np.array([0.0, 0.0, -beta * x[2], 0.0])
    return np.concatenate([rhs(t, x, c), J @ y[4:8] + g_E, J @ y[8:12] + g_eta])


def jac_sens(t, y, c):
    """Jacobian of `rhs_sens` (block lower triangular)."""
    alpha, beta, W, wn2 = c[0], c[1], c[2], c[3]
    x1, x2 = y[0], y[1]
    J = jac(t, y[:4], c)
    out = np.zeros((12, 12))
    for k in range(3):
        out[4 * k : 4 * k + 4, 4 * k : 4 * k + 4] = J
    for k, (s0, s1) in ((1, (y[4], y[5])), (2, (y[8], y[9]))):
        # d(J s)/dx: only rows 2, 3 of J depend on x1, x2.
        d = np.zeros((4, 4))
        d[2, 0] = -6 * alpha * W * x1 * s0 - alpha * s1
        d[2, 1] = -alpha * s0
        d[3, 0] = -2 * wn2 * W * s0
        out[4 * k : 4 * k + 4, :4] = d
    # d g_E / dx and d g_eta / dx
    out[6, 0] += -alpha * (x2 + 3 * W * x1**2)
    out[6, 1] += -alpha * x1
    out[7, 0] += -2 * wn2 * W * x1
    out[7, 1] += -wn2
    out[10, 2] += -beta
    return out


# --------------------------------------------------------------------------- scipy
def radau(c, ts, rtol, atol, sens=False):
    """scipy `solve_ivp(method="Radau")` from 0, analytic Jacobian; `(ys, nfev)`.

    `ys` has shape `(len(ts), 4)` (`(len(ts), 12)` with `sens`).
    """
    from scipy.integrate import solve_ivp

    f, J, n = (rhs_sens, jac_sens, 12) if sens else (rhs, jac, 4)
    sol = solve_ivp(
        f,
        (0.0, float(ts[-1])),
        np.zeros(n),
        method="Radau",
        t_eval=ts,
        rtol=rtol,
        atol=atol,
        jac=J,
        args=(c,),
    )
    if sol.status != 0:
        raise RuntimeError(f"Radau failed: {sol.message}")
    return sol.y.T, sol.nfev


# --------------------------------------------------------------------------- numba
@functools.cache
def numba_cfuncs():
    """numbalsoda right-hand sides (`rhs`, `rhs_sens`) as numba `cfunc`s.

    Their `.address` is what `numbalsoda.lsoda` takes; the data pointer holds the
    coefficients of `coefficients`.
    """
    import numba as nb
    from numbalsoda import lsoda_sig

    @nb.cfunc(lsoda_sig)
    def f(t, u, du, c):
        alpha, beta, W, wn2, Z, omega = c[0], c[1], c[2], c[3], c[4], c[5]
        x1, x2, x3, x4 = u[0], u[1], u[2], u[3]
        du[0] = x3
        du[1] = x4
        du[2] = -beta * x3 - alpha * x2 * x1 - alpha * W * x1**3 - alpha * Z * math.cos(omega * t)
        du[3] = -wn2 * x2 - wn2 * W * x1**2

    @nb.cfunc(lsoda_sig)
    def f_sens(t, u, du, c):
        alpha, beta, W, wn2, Z, omega = c[0], c[1], c[2], c[3], c[4], c[5]
        x1, x2, x3, x4 = u[0], u[1], u[2], u[3]
        z0 = Z * math.cos(omega * t)
        du[0] = x3
        du[1] = x4
        du[2] = -beta * x3 - alpha * x2 * x1 - alpha * W * x1**3 - alpha * z0
        du[3] = -wn2 * x2 - wn2 * W * x1**2
        j20 = -alpha * x2 - 3 * alpha * W * x1**2
        j21 = -alpha * x1
        j30 = -2 * wn2 * W * x1
        for k in range(2):
            o = 4 + 4 * k
            s0, s1, s2, s3 = u[o], u[o + 1], u[o + 2], u[o + 3]
            du[o] = s2
            du[o + 1] = s3
            du[o + 2] = j20 * s0 + j21 * s1 - beta * s2
            du[o + 3] = j30 * s0 - wn2 * s1
        du[6] += -alpha * (x2 * x1 + W * x1**3 + z0)
        du[7] += -wn2 * (x2 + W * x1**2)
        du[10] += -beta * x3

    return f, f_sens


def call_cfunc(cf, t, y, c):
    """Evaluate a numbalsoda `cfunc` from Python (for the agreement check)."""
    import ctypes

    ptr = ctypes.POINTER(ctypes.c_double)
    y = np.ascontiguousarray(y, dtype=float)
    c = np.ascontiguousarray(c, dtype=float)
    du = np.zeros_like(y)
    cf.ctypes(float(t), y.ctypes.data_as(ptr), du.ctypes.data_as(ptr), c.ctypes.data_as(ptr))
    return du


# --------------------------------------------------------------------------- casadi
def casadi_dae():
    """The model as casadi SX: `dict(x, p, t, ode)` with `p = (E, eta, f)`.

    The other parameters are those of `TABLE1` (numbers in the expression).
    """
    import casadi as ca

    x = ca.SX.sym("x", 4)
    p = ca.SX.sym("p", 3)
    t = ca.SX.sym("t")
    E, eta, freq = p[0], p[1], p[2]
    d, L, M, rho, Z = (TABLE1[k] for k in ("d_T", "L", "M", "rho", "Z"))
    area = math.pi * d**2 / 4
    W = math.pi**2 / (4 * L)
    wn2 = E * area / (L * M)
    beta = eta * d * L / (rho * area)
    alpha = math.pi**2 * E / (rho * L**3)
    x1, x2, x3, x4 = x[0], x[1], x[2], x[3]
    ode = ca.vertcat(
        x3,
        x4,
        -beta * x3
        - alpha * x2 * x1
        - alpha * W * x1**3
        - alpha * Z * ca.cos(2 * math.pi * freq * t),
        -wn2 * x2 - wn2 * W * x1**2,
    )
    return dict(x=x, p=p, t=t, ode=ode)
