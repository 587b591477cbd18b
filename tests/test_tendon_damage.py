"""Fibril damage, yield and rupture of the multiscale tendon (tendax/tendon/_damage.py):
the undamaged limit, scipy references (quadrature of the fibril integral, an ODE in time
for a load--unload--reload history), damage conservation, the sharp-failure limit,
gradients of the rupture force against finite differences, bad input.

Compile budget: every `damage_curve` call uses arrays of length `N` and every
`damage_cycle` call `N // 2` samples, so all share one `stress_strain` program; the
rupture solve has one eager program and one gradient program.
"""

import equinox as eqx
import jax
import numpy as np
import pytest
from scipy import integrate, special, stats

import tendax
from tendax.tendon import (
    GaussianFailure,
    TendonParams,
    WeibullFailure,
    damage_curve,
    damage_cycle,
    patellar_fascicle,
    rupture_force,
    rupture_strain,
    stress_strain,
)

N = 122
EPS = np.linspace(-0.01, 0.13, N)  # compression, toe, heel, failure, complete rupture
TS = np.linspace(0.0, 3.0, N // 2)  # the cycle's times: turning points 1, 2 and 2.7 on it
# Overload: ramp to 7 % (past yield: a third of the fibrils break), unload to rest, reload
# to 10 % (past the previous maximum at t = 2.7, to complete rupture).
CORNERS = (np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 0.07, 0.0, 0.10]))


def path(t):
    return np.interp(t, *CORNERS)


@pytest.fixture(scope="module")
def tendon():
    return TendonParams.human_patellar(eta_t=0.0)


FAILURES = {"weibull": WeibullFailure(), "gaussian": GaussianFailure()}


def scipy_pdf(failure):
    if isinstance(failure, WeibullFailure):
        return stats.weibull_min(c=float(failure.shape), scale=float(failure.scale)).pdf
    m, s = float(failure.mean), float(failure.std)
    return stats.truncnorm(a=-m / s, b=np.inf, loc=m, scale=s).pdf


def averages(H, L):
    """`<cos a>, <cos^2 a>, <f^2>` of a sinusoid from the elliptic closed forms."""
    m = -((2 * np.pi * H / L) ** 2)
    E, K = special.ellipe(m), special.ellipk(m)
    if abs(m) < 1e-3:  # series: no 1/m cancellation
        i_f = np.pi / 4 - m * np.pi / 32 - m**2 * np.pi / 256 - 5 * m**3 * np.pi / 4096
    else:
        i_f = E - ((1 - m) * K + (2 * m - 1) * E) / (3 * m)
    cos = np.pi / (2 * E)
    return cos, cos * 2 / np.pi * K, H**2 * i_f / E


def strain_rhs(p, e, y):
    """`d(sigma_f, H, eps_c)/d eps` of docs/tendon.md (in `H`, not `ln H`)."""
    _, H, _ = y
    L_c = p.L_o * (1 + e)
    cos, cos2, f2 = averages(H, L_c)
    E_f = p.E_hat * cos / (cos2 + 4 * f2 / p.r_f**2)
    return np.array([E_f, -H * E_f / p.E_hat * (L_c / (np.pi * p.r_f)) ** 2, E_f / p.E_hat * cos])


ATOL = [1e-6, 1e-22, 1e-16]


def reference_fiber(p, eps):
    """`(sigma_f, eps_c)` at increasing strains `eps >= 0`: scipy DOP853, rtol 1e-12."""
    y0 = [0.0, p.r_a * p.L_o, 0.0]
    sol = integrate.solve_ivp(
        lambda e, y: strain_rhs(p, e, y),
        (0.0, eps[-1]),
        y0,
        method="DOP853",
        t_eval=eps,
        rtol=1e-12,
        atol=ATOL,
    )
    return sol.y[0], sol.y[2]


@pytest.fixture(scope="module")
def curves(tendon):
    return {k: damage_curve(tendon, f, EPS) for k, f in FAILURES.items()}


@pytest.fixture(scope="module")
def cycles(tendon):
    return {k: damage_cycle(tendon, f, path(TS), TS) for k, f in FAILURES.items()}


def test_undamaged_limit_is_the_law(tendon):
    """Failure strains far beyond the strains reached: D = 0 and today's law exactly."""
    law = stress_strain(tendon, EPS)
    for f in (GaussianFailure(mean=0.3, std=0.005), WeibullFailure(scale=0.3, shape=200.0)):
        c = damage_curve(tendon, f, EPS)
        assert np.all(np.asarray(c.damage) < 1e-30)
        np.testing.assert_allclose(c.sigma_t, law.sigma_t, rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(c.E_t, law.E_t, rtol=1e-12)
        np.testing.assert_allclose(c.collagen_strain, law.collagen_strain, rtol=1e-12)
    # Convergence towards it: the stress at 13 % rises monotonically with the failure strain.
    tops = [
        damage_curve(tendon, GaussianFailure(mean=m, std=0.008), EPS).sigma_t[-1]
        for m in (0.05, 0.1, 0.2)
    ]
    assert tops[0] < tops[1] < tops[2] and abs(tops[2] / law.sigma_t[-1] - 1) < 1e-12


@pytest.mark.parametrize("kind", list(FAILURES))
def test_against_scipy_quadrature(tendon, curves, kind):
    """The fibril integral `int p(u) H(u - eps_c) du sigma_f` by scipy quadrature, on the
    scipy strain ODE: 1e-8 of the peak stress (tendax's rtol 1e-10) and 1e-8 in D."""
    p, f, c = tendon, FAILURES[kind], curves[kind]
    pdf = scipy_pdf(f)
    tension = EPS >= 0
    sigma_f, eps_c = reference_fiber(p, EPS[tension])
    # quad_vec, adaptive Gauss-Kronrod on [0, 1] for all strains at once, after
    # u = eps_c s (broken) and u = eps_c + (1 - eps_c) s (alive: the fibril integral).
    kw = dict(epsabs=1e-14, epsrel=1e-12, limit=500)
    broken = integrate.quad_vec(lambda s: pdf(eps_c * s) * eps_c, 0.0, 1.0, **kw)[0]
    alive = integrate.quad_vec(
        lambda s: pdf(eps_c + (1 - eps_c) * s) * (1 - eps_c), 0.0, 1.0, **kw
    )[0]
    sigma = p.V_f * alive * sigma_f + (1 - p.V_f) * p.E_m * EPS[tension]
    peak = np.max(sigma)
    np.testing.assert_allclose(c.sigma_t[tension], sigma, rtol=0, atol=1e-8 * peak)
    np.testing.assert_allclose(c.damage[tension], broken, rtol=0, atol=1e-8)
    np.testing.assert_allclose(c.damage[~tension], 0.0, atol=0)
    assert broken[-1] > 1 - 1e-6  # the curve runs to complete rupture: the matrix alone
    np.testing.assert_allclose(c.sigma_t[-1], (1 - p.V_f) * p.E_m * EPS[-1], rtol=1e-4)
    # The tangent is the derivative of the stress (central differences of the same law).
    h = 1e-6
    fd = (damage_curve(p, f, EPS + h).sigma_t - damage_curve(p, f, EPS - h).sigma_t) / (2 * h)
    inside = np.abs(EPS) > 2 * h  # away from the kink at 0
    np.testing.assert_allclose(c.E_t[inside], fd[inside], rtol=0, atol=1e-6 * np.max(np.abs(fd)))
    # Yield and rupture: the tangent peaks, the stress peaks (E_t = 0), then it drops.
    i = int(np.argmax(c.sigma_t))
    assert 0 < i < N - 1 and c.E_t[i - 1] > 0 > c.E_t[i + 1]


def reference_cycle(p, f, ts):
    """The load--unload--reload history as an ODE in time, scipy solve_ivp rtol 1e-10:
    `y' = (d y/d eps) eps'(t)` for the fiber, and `D' = p(eps_c) eps_c'` while the strain
    is at its running maximum (0 otherwise). Pieces split at the turning points and where
    the reload passes the old maximum, so each piece has a fixed gate."""
    pdf = scipy_pdf(f)
    t_c, e_c = CORNERS
    cross = 2.0 + e_c[1] / e_c[3]  # the reload reaches the old maximum 0.07
    pieces = [(0.0, 1.0, True), (1.0, 2.0, False), (2.0, cross, False), (cross, 3.0, True)]
    z = np.array([0.0, p.r_a * p.L_o, 0.0, 0.0])
    out = np.full((ts.size, 2), np.nan)
    for a, b, gate in pieces:
        k = min(np.searchsorted(t_c, a, side="right"), 3)
        rate = (e_c[k] - e_c[k - 1]) / (t_c[k] - t_c[k - 1])

        def rhs(t, z, rate=rate, gate=gate):
            dy = strain_rhs(p, path(t), z[:3]) * rate
            return np.append(dy, pdf(z[2]) * dy[2] if gate else 0.0)

        inside = (ts >= a) & (ts <= b)
        sol = integrate.solve_ivp(
            rhs, (a, b), z, method="DOP853", t_eval=ts[inside], rtol=1e-10, atol=ATOL + [1e-14]
        )
        D = sol.y[3]
        sigma = p.V_f * (1 - D) * sol.y[0] + (1 - p.V_f) * p.E_m * path(ts[inside])
        out[inside] = np.stack([sigma, D], axis=1)
        z = sol.y[:, -1]
    return out


@pytest.mark.parametrize("kind", list(FAILURES))
def test_history_against_scipy_ode(tendon, cycles, kind):
    """Stress and damage along the overload path against the scipy ODE in time:
    1e-7 of the peak stress and 1e-7 in D (both solves at rtol 1e-10)."""
    ref = reference_cycle(tendon, FAILURES[kind], TS)
    c = cycles[kind]
    peak = np.max(ref[:, 0])
    np.testing.assert_allclose(c.sigma_t, ref[:, 0], rtol=0, atol=1e-7 * peak)
    np.testing.assert_allclose(c.damage, ref[:, 1], rtol=0, atol=1e-7)
    np.testing.assert_allclose(c.stress, c.sigma_t, rtol=0, atol=0)  # eta_t = 0


def test_damage_is_irreversible(tendon, cycles, curves):
    """D never decreases; unloading and reloading below the previous maximum add none; the
    unloading path is softer than the virgin one."""
    c = cycles["weibull"]
    D, e, e_max = (np.asarray(v) for v in (c.damage, c.eps, c.eps_max))
    assert np.all(np.diff(D) >= 0) and np.all(np.diff(e_max) >= 0)
    below = e < e_max
    first_max = np.flatnonzero(TS == 1.0)[0]
    np.testing.assert_array_equal(D[below], D[first_max])  # not a bit more
    assert 0.2 < D[first_max] < 0.5 and D[-1] > 0.99
    # Softer: unloading from 7 % carries less than the virgin tendon at the same strain,
    # by the surviving fraction S(7 %) / S(eps) of the fibril stress.
    virgin = damage_curve(tendon, FAILURES["weibull"], np.linspace(0.03, 0.069, N))
    down = damage_cycle(tendon, FAILURES["weibull"], np.interp(TS, [0, 1, 3], [0, 0.07, 0]), TS)
    after = TS > 1.0
    e_down, s_down = np.asarray(down.eps)[after], np.asarray(down.sigma_t)[after]
    on_virgin = np.interp(e_down, np.asarray(virgin.eps), np.asarray(virgin.sigma_t))
    mask = (e_down > 0.03) & (e_down < 0.069)
    assert mask.sum() > 10 and np.all(s_down[mask] < on_virgin[mask])
    assert np.all(s_down[e_down < 0.05] < 0.8 * on_virgin[e_down < 0.05])
    # A random path: the damage is the running maximum's, never more, never less.
    rng = np.random.default_rng(0)
    wiggle = np.abs(np.cumsum(rng.normal(0, 0.01, N // 2)))
    w = damage_cycle(tendon, FAILURES["gaussian"], wiggle, TS)
    assert np.all(np.diff(np.asarray(w.damage)) >= 0)
    np.testing.assert_array_equal(np.asarray(w.eps_max), np.maximum.accumulate(wiggle))


def test_hysteresis_is_the_energy_of_the_broken_fibrils(tendon, cycles):
    """Load to 7 % and back to rest: the loop area (Simpson on each branch) equals the
    elastic energy the fibrils held when they broke, `int p(u) V_f W_f(eps(u)) du`
    (`W_f = int sigma_f d eps`), from the scipy ODE with that integral as a state: 1e-5."""
    p, f = tendon, FAILURES["weibull"]
    c = cycles["weibull"]
    e, s = np.asarray(c.eps), np.asarray(c.sigma_t)
    i1, i2 = (np.flatnonzero(TS == t)[0] for t in (1.0, 2.0))
    loop = integrate.simpson(s[: i1 + 1], x=e[: i1 + 1]) + integrate.simpson(
        s[i1 : i2 + 1], x=e[i1 : i2 + 1]
    )
    pdf = scipy_pdf(f)

    def rhs(eps, z):
        dy = strain_rhs(p, eps, z[:3])
        return np.append(dy, [z[0], pdf(z[2]) * dy[2] * p.V_f * z[3]])

    sol = integrate.solve_ivp(
        rhs,
        (0.0, 0.07),
        [0.0, p.r_a * p.L_o, 0.0, 0.0, 0.0],
        method="DOP853",
        rtol=1e-11,
        atol=ATOL + [1e-12, 1e-6],
    )
    lost = sol.y[4, -1]
    assert loop > 0.05 * integrate.simpson(s[: i1 + 1], x=e[: i1 + 1])  # a real loop
    np.testing.assert_allclose(loop, lost, rtol=1e-5)


def test_one_failure_strain_is_a_sharp_drop(tendon):
    """All fibrils at one failure strain (Gaussian width 1e-7): at the rupture strain the
    stress drops from the intact law to the matrix alone within a 1e-4 strain step."""
    u0 = 0.04
    sharp = GaussianFailure(mean=u0, std=1e-7)
    e_star = float(rupture_strain(tendon, sharp))
    grid = e_star + np.linspace(-1, 1, N) * 1e-3  # length N: the curves' program
    c = damage_curve(tendon, sharp, grid)
    law = stress_strain(tendon, grid)
    before, after = grid < e_star - 1e-4, grid > e_star + 1e-4
    np.testing.assert_array_equal(c.damage[before], 0.0)
    np.testing.assert_array_equal(c.damage[after], 1.0)
    np.testing.assert_allclose(c.sigma_t[before], law.sigma_t[before], rtol=1e-14)
    np.testing.assert_allclose(
        c.sigma_t[after], (1 - tendon.V_f) * tendon.E_m * grid[after], rtol=1e-12
    )
    # That strain is where the collagen strain reaches u0 on the undamaged law.
    np.testing.assert_allclose(np.interp(e_star, grid, law.collagen_strain), u0, rtol=1e-6)


FIELDS = ("V_f", "r_a", "L_o", "r_f", "E_hat")


def test_rupture_force_gradients(tendon):
    """`jax.grad` of the rupture force with respect to every microstructural parameter
    (and the failure distribution's) against central differences (step 1e-4 relative,
    solver noise ~1e-10/1e-4): 1e-5 relative."""
    f0 = FAILURES["weibull"]
    values = {k: float(getattr(tendon, k)) for k in FIELDS} | {
        "scale": float(f0.scale),
        "shape": float(f0.shape),
    }

    def F(v):
        p = eqx.tree_at(lambda q: [getattr(q, k) for k in FIELDS], tendon, [v[k] for k in FIELDS])
        # throw=False: under jax.grad a failure gives NaN (the comparisons then fail) and
        # the program holds no host callback, so the persistent cache keeps it.
        return rupture_force(p, WeibullFailure(scale=v["scale"], shape=v["shape"]),
                             throw=False)

    grad = jax.grad(F)(values)
    F0 = float(F(values))
    # D = 1/2 at the rupture strain, and the force there matches damage_curve.
    e_r = float(rupture_strain(tendon, f0))
    c = damage_curve(tendon, f0, np.full(N, e_r))
    np.testing.assert_allclose(c.damage[0], 0.5, rtol=1e-8)
    np.testing.assert_allclose(c.sigma_t[0] * tendon.A_t, F0, rtol=1e-8)
    for k, v in values.items():
        h = 1e-4 * v
        fd = (float(F(values | {k: v + h})) - float(F(values | {k: v - h}))) / (2 * h)
        np.testing.assert_allclose(float(grad[k]) * v, fd * v, rtol=1e-5, atol=1e-7 * F0, err_msg=k)


def test_bad_input(tendon):
    with pytest.raises(ValueError, match="scale must be in"):
        WeibullFailure(scale=-0.08)
    with pytest.raises(ValueError, match="shape must be finite and > 0"):
        WeibullFailure(shape=0.0)
    with pytest.raises(ValueError, match="not percent"):
        WeibullFailure(scale=8.0)  # 8 % given in percent
    with pytest.raises(ValueError, match="not percent"):
        GaussianFailure(mean=8.0, std=1.0)
    with pytest.raises(ValueError, match="std must be finite and > 0"):
        GaussianFailure(std=0.0)
    with pytest.warns(tendax.UnitWarning, match="typical range"):
        rupture_strain(tendon, GaussianFailure(mean=0.5, std=0.02))
    with pytest.raises(ValueError, match=r"fraction .* must lie in \(0, 1\)"):
        rupture_force(tendon, WeibullFailure(), 50.0)
    with pytest.raises(TypeError, match="failure must be a fibril failure distribution"):
        damage_curve(tendon, EPS, WeibullFailure())
    with pytest.raises(ValueError, match="strictly increasing"):
        damage_cycle(tendon, WeibullFailure(), path(TS), TS[::-1])
    with pytest.raises(ValueError, match="shape of ts"):
        damage_cycle(tendon, WeibullFailure(), EPS, TS)
    with pytest.raises(ValueError, match="finite"):
        damage_curve(tendon, WeibullFailure(), [0.01, np.nan])


HARALDSSON = {  # mean, SD: yield strain (-), yield stress, peak stress (Pa)
    "anterior": ((0.068, 0.010), (56.6e6, 10.4e6), (76.0e6, 9.5e6)),
    "posterior": ((0.087, 0.014), (31.6e6, 2.9e6), (38.5e6, 3.9e6)),
}


@pytest.mark.parametrize("region", list(HARALDSSON))
def test_patellar_fascicle_reproduces_haraldsson(region):
    """The calibrated fascicles give the yield strain (largest loading tangent), yield
    stress and peak stress of Haraldsson et al. (2005) within a tenth of their SD."""
    p, f = patellar_fascicle(region)
    grid = np.linspace(0.0, 0.2, N)
    c = damage_curve(p, f, grid)
    s, et = np.asarray(c.sigma_t), np.asarray(c.E_t)
    fine = np.linspace(grid[np.argmax(et) - 1], grid[np.argmax(et) + 1], N)
    cf = damage_curve(p, f, fine)
    i = int(np.argmax(np.asarray(cf.E_t)))
    peak = np.linspace(grid[np.argmax(s) - 1], grid[np.argmax(s) + 1], N)
    got = (fine[i], float(cf.sigma_t[i]), float(np.max(damage_curve(p, f, peak).sigma_t)))
    for value, (mean, sd) in zip(got, HARALDSSON[region], strict=True):
        assert abs(value - mean) < 0.1 * sd, (region, value, mean)
