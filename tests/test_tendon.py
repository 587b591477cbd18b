"""The multiscale tendon law [M12 §2]: Table-1 numbers, toe extent, ODE against the
fixed-increment scheme and scipy, compression, gradients, batching, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate, special

import tendax
from tendax.tendon import (
    TendonParams,
    WormLikeChainCollagen,
    force,
    force_stiffness,
    force_table,
    linear_stiffness,
    stiffness,
    stress_strain,
)

# One strain grid (one compile) for most tests: compression, the toe and the linear
# region of the cat soleus (toe extent pi^2 r_a^2 = 5.6 %).
EPS = np.arange(-20, 121) * 1e-3  # exact 0.0 at index 20
TENSION = EPS >= 0
FIELDS = ("r_a", "L_o", "r_f", "E_hat", "V_f", "E_m", "x_o", "A_t")


@pytest.fixture(scope="module")
def cat():
    return TendonParams.cat_soleus()


@pytest.fixture(scope="module")
def cat_curve(cat):
    return stress_strain(cat, EPS)


def scipy_reference(p, eps, rtol=1e-12):
    """The same equations (MODELS.md §2) in `(sigma_f, H, eps_c)`, averages from the
    elliptic closed forms, integrated by scipy's DOP853: independent of tendax."""
    E_c = p.E_hat

    def averages(H, L):
        m = -((2 * np.pi * H / L) ** 2)
        E, K = special.ellipe(m), special.ellipk(m)
        if abs(m) < 1e-3:  # series of int_0^pi/2 cos^2 sqrt(1 - m sin^2): no 1/m cancellation
            i_f = np.pi / 4 - m * np.pi / 32 - m**2 * np.pi / 256 - 5 * m**3 * np.pi / 4096
        else:
            i_f = E - ((1 - m) * K + (2 * m - 1) * E) / (3 * m)
        cos = np.pi / (2 * E)
        return cos, cos * 2 / np.pi * K, H**2 * i_f / E

    def rhs(e, y):
        _, H, _ = y
        L_c = p.L_o * (1 + e)
        cos, cos2, f2 = averages(H, L_c)
        E_f = E_c * cos / (cos2 + 4 * f2 / p.r_f**2)
        lam = (L_c / (np.pi * p.r_f)) ** 2
        return [E_f, -H * E_f / E_c * lam, E_f / E_c * cos]

    sol = integrate.solve_ivp(rhs, (0, eps[-1]), [0.0, p.r_a * p.L_o, 0.0], method="DOP853",
                              t_eval=eps, rtol=rtol, atol=[1e-6, 1e-22, 1e-16])
    assert sol.success
    sigma_f, H = sol.y[0], sol.y[1]
    return p.V_f * sigma_f + (1 - p.V_f) * p.E_m * eps, H


def test_linear_stiffness_cat_soleus(cat):
    # [M12] / MODELS.md §2: k_t^lin = 21.84 N/mm (4 printed digits).
    np.testing.assert_allclose(linear_stiffness(cat), 21.84e3, rtol=5e-4)


def test_stiffness_rises_monotonically_to_linear(cat, cat_curve):
    k = np.asarray(cat_curve.E_t)[TENSION] * cat.A_t / cat.x_o
    # Non-decreasing everywhere (rounding: 1e-12 k_lin), strictly below the plateau.
    assert np.all(np.diff(k) > -1e-12 * k[-1]), "k_t must not decrease in tension"
    rising = k[:-1] < 0.999 * k[-1]
    assert np.all(np.diff(k)[rising] > 0)
    # Straight by 12 % strain (H ~ 1e-16 m): k_t = k_t^lin to solver precision.
    np.testing.assert_allclose(k[-1], linear_stiffness(cat), rtol=1e-9)
    # MODELS.md §2: initial stiffness about 1/29 of the straight one (+-3 %).
    np.testing.assert_allclose(linear_stiffness(cat) / k[0], 29.0, rtol=0.03)


@pytest.mark.parametrize(
    "r_a, r_f, rtol",
    # Bending-dominated (H_o >> r_f): arc length conserved to first order, so the toe
    # ends at pi^2 r_a^2 up to O(pi^2 r_a^2) corrections (chord growth, <cos a>): 3 %.
    # Cat soleus (H_o / r_f = 3.75): the axial share delays it a little more: 5 %.
    [(0.05, 1e-6, 0.03), (0.075, 4e-6, 0.05)],
)
def test_toe_extent_close_to_eq2(r_a, r_f, rtol):
    p = TendonParams.cat_soleus(r_a=r_a, r_f=r_f)
    e = np.linspace(0, 0.08, 513)  # 513 points: the force_table compile, step 1.6e-4
    ss = stress_strain(p, e)
    half = e[np.argmax(np.asarray(ss.E_t) > 0.5 * (p.V_f * p.E_hat + (1 - p.V_f) * p.E_m))]
    np.testing.assert_allclose(half, np.pi**2 * r_a**2, rtol=rtol)


def test_ode_against_fixed_increment_scheme(cat, cat_curve):
    # Forward Euler is first order: its error is ~ d_eps x (strain scale of the toe
    # transition, ~1/lambda = 4e-3) / (toe extent): 1.3e-3 of the peak stress at the
    # paper's d eps = 1e-4 (2e-3 allowed); at least 1e-5 shows it is a different scheme.
    peak = float(cat_curve.sigma_t[-1])
    inc = stress_strain(cat, EPS, method="increment", d_eps=1e-4)
    err = float(np.max(np.abs(inc.sigma_t - cat_curve.sigma_t))) / peak
    assert 1e-5 < err < 2e-3, err
    np.testing.assert_allclose(inc.sigma_t[~TENSION], cat_curve.sigma_t[~TENSION], rtol=1e-15)


@pytest.mark.parametrize("preset", ["cat_soleus", "human_patellar", "slides_tendon"])
def test_ode_against_scipy(preset):
    # scipy DOP853 at rtol 1e-12 on the same equations in H (not ln H): 1e-8 relative
    # to the peak stress covers tendax's rtol 1e-10 accumulated over ~100 steps.
    p = getattr(TendonParams, preset)()
    ss = stress_strain(p, EPS)
    sigma, H = scipy_reference(p, EPS[TENSION])
    np.testing.assert_allclose(ss.sigma_t[TENSION], sigma, rtol=0, atol=1e-8 * sigma[-1])
    np.testing.assert_allclose(ss.crimp_amplitude[TENSION], H, rtol=1e-7,
                               atol=1e-8 * p.r_a * p.L_o)


def test_compression_is_matrix_only(cat, cat_curve):
    ss, eps = cat_curve, EPS
    matrix = (1 - cat.V_f) * cat.E_m
    neg = eps < 0
    np.testing.assert_allclose(ss.sigma_t[neg], matrix * eps[neg], rtol=1e-15)
    np.testing.assert_allclose(ss.E_t[neg], matrix, rtol=1e-15)
    assert np.all(np.asarray(ss.sigma_f[neg]) == 0) and np.all(np.asarray(ss.E_f[neg]) == 0)
    np.testing.assert_allclose(ss.crimp_amplitude[neg], cat.r_a * cat.L_o, rtol=1e-15)
    # Force continuous through x_o; stiffness jumps from matrix-only to the toe value.
    zero = int(np.argmin(np.abs(eps)))
    assert abs(float(ss.sigma_t[zero])) < 1e-6 * matrix
    assert float(ss.E_t[zero]) > 10 * matrix


def test_unsorted_strains_give_the_same_values(cat, cat_curve):
    perm = np.random.default_rng(0).permutation(EPS.size)
    ss = stress_strain(cat, EPS[perm])
    np.testing.assert_allclose(ss.sigma_t, np.asarray(cat_curve.sigma_t)[perm], rtol=1e-12)


def test_force_stiffness_and_x_api(cat, cat_curve):
    x = cat.x_o * (1 + EPS)
    F = force(cat, x)
    # Same solve; x -> eps rounding only (1e-12).
    np.testing.assert_allclose(F, cat_curve.sigma_t * cat.A_t, rtol=1e-12, atol=1e-15)
    k = stiffness(cat, x)
    np.testing.assert_allclose(k, cat_curve.E_t * cat.A_t / cat.x_o, rtol=1e-12)
    # ODE in stress against the ODE in strain, at the same states: 1e-7 (two solves
    # at rtol 1e-10 with different step sequences).
    k_f, e_f = force_stiffness(cat, np.asarray(F), return_strain=True)
    np.testing.assert_allclose(e_f, EPS, rtol=1e-7, atol=1e-12)  # compression exact too
    np.testing.assert_allclose(k_f, k, rtol=1e-7)


def test_force_stiffness_forward_derivative(cat):
    # d k_t / d r_f at fixed forces (forward mode, as a Gauss-Newton fit uses it)
    # against central differences: step 1e-4 relative, solver noise ~1e-10/1e-4,
    # tolerance 1e-5 of the largest derivative.
    forces = np.linspace(0.0, 10.0, EPS.size)
    # throw=False: a cacheable program under jax.jvp (a failure gives NaN, which fails).
    fk = lambda r: force_stiffness(TendonParams.cat_soleus(r_f=r), forces, adjoint="forward",
                                   throw=False)
    _, dk = jax.jvp(fk, (4e-6,), (1.0,))
    h = 4e-10
    fd = (np.asarray(fk(4e-6 + h)) - np.asarray(fk(4e-6 - h))) / (2 * h)
    np.testing.assert_allclose(dk, fd, rtol=0, atol=1e-5 * np.max(np.abs(fd)))


def test_force_with_batched_rest_length(cat_curve):
    # Each set converts x to its own strain (x / x_o - 1): batched x_o equals a loop.
    x_o = np.array([0.05, 0.055])
    x = 0.055 * (1 + EPS)
    F = force(TendonParams.cat_soleus(x_o=x_o), x)
    assert F.shape == (2, EPS.size)
    np.testing.assert_allclose(F[1], cat_curve.sigma_t * 2.4e-6, rtol=1e-12, atol=1e-15)
    one = force(TendonParams.cat_soleus(x_o=0.05), x)
    np.testing.assert_allclose(F[0], one, rtol=1e-12, atol=1e-15)


def test_force_table_matches_law(cat, cat_curve):
    tab = force_table(cat)
    # Cubic Hermite with exact nodal slopes, 513 nodes: 1e-8 of peak stress, 1e-5 of
    # the modulus at the toe-to-linear transition (measured 3e-9 and 1e-6).
    peak = float(cat_curve.sigma_t[-1])
    np.testing.assert_allclose(tab.stress(EPS), cat_curve.sigma_t, atol=1e-8 * peak)
    np.testing.assert_allclose(tab.force(cat.x_o * (1 + EPS)), cat_curve.sigma_t * cat.A_t,
                               atol=1e-8 * peak * cat.A_t)
    np.testing.assert_allclose(tab.modulus(EPS), cat_curve.E_t, atol=1e-5 * peak / 0.12)
    # Energy: exact integral of the cubic against a fine trapezoid of the interpolant.
    e = np.linspace(-0.02, 0.2, 220001)
    s = np.asarray(tab.stress(e))
    trap = np.concatenate([[0], np.cumsum((s[1:] + s[:-1]) / 2 * np.diff(e))])
    trap -= trap[20000]  # energy measured from eps = 0
    # Trapezoid error h^2/12 max|sigma''| with h = 1e-6: ~1e-9 of the energy.
    np.testing.assert_allclose(tab.energy_density(e[::1000]), trap[::1000], rtol=1e-8,
                               atol=1e-8 * float(trap[-1]))


def test_worm_like_chain_law():
    law = WormLikeChainCollagen()
    kT = 1.380649e-23 * 310.0
    c = 0.9 * kT / (14.5e-9 * 1.767e-18)
    E_s0 = c * (1 / (2 * 0.1**3) + 1)  # hand value at zero strain
    np.testing.assert_allclose(law.modulus(0.0, 1e9), 1 / (1 / E_s0 + 1e-9), rtol=1e-13)
    e = jnp.linspace(0, 0.2, 201)
    E_c = np.asarray(law.modulus(e, 1e9))
    assert np.all(np.diff(E_c) >= 0) and np.all(E_c <= 1e9)
    np.testing.assert_allclose(E_c[-1], 1e9, rtol=1e-15)  # rho >= 1: kinks straight
    p = TendonParams.cat_soleus(collagen=law)
    ss = stress_strain(p, EPS)
    ref = stress_strain(TendonParams.cat_soleus(), EPS)
    pos = EPS > 1e-9  # the heel lowers the stress everywhere in tension
    assert np.all(np.asarray(ss.sigma_t)[pos] < np.asarray(ref.sigma_t)[pos])
    np.testing.assert_allclose(ss.sigma_t[~pos], ref.sigma_t[~pos], rtol=1e-15)


def test_collagen_law_must_implement_the_interface():
    """A collagen law is an `AbstractCollagen` (no duck typing): anything else is refused
    naming the interface; a subclass without `modulus` cannot be built."""
    import equinox as eqx

    from tendax.tendon import AbstractCollagen

    class Rubber(eqx.Module):
        def modulus(self, strain, E_hat):
            return E_hat

    with pytest.raises(ValueError, match="AbstractCollagen"):
        TendonParams.cat_soleus(collagen=Rubber()).check()
    with pytest.raises(TypeError, match="abstract"):
        type("Incomplete", (AbstractCollagen,), {})()


WEIGHTS = np.linspace(1.0, 2.0, EPS.size)


def objective(p, **kwargs):
    """Weighted forces and stiffnesses on the shared grid: touches every field."""
    # throw=False: under jax.grad/jvp a failure gives NaN (the comparisons then fail) and
    # the program holds no host callback, so the persistent cache keeps it across runs.
    ss = stress_strain(p, EPS, throw=False, **kwargs)
    return jnp.sum(WEIGHTS * (ss.sigma_t * p.A_t + 1e-3 * ss.E_t * p.A_t / p.x_o))


@pytest.fixture(scope="module")
def cat_grad(cat):
    return jax.grad(objective)(tendax.tendon._stress_strain.as_arrays(cat))


@pytest.mark.parametrize("name", FIELDS)
def test_gradients_against_finite_differences(cat, cat_grad, name):
    # Central differences with relative step 1e-4: truncation ~1e-8; the adaptive
    # solve's noise (rtol 1e-10) over the step gives ~1e-6. Tolerance 2e-5 relative.
    v0 = float(getattr(cat, name))
    h = 1e-4 * v0
    up = objective(TendonParams.cat_soleus(**{name: v0 + h}))
    down = objective(TendonParams.cat_soleus(**{name: v0 - h}))
    fd = (float(up) - float(down)) / (2 * h)
    np.testing.assert_allclose(float(getattr(cat_grad, name)), fd, rtol=2e-5)


def test_elastic_law_ignores_dashpot(cat_grad):
    assert float(cat_grad.eta_t) == 0.0


def test_worm_like_chain_gradients():
    # The law's own fields: autodiff against central differences (closed form, no
    # solver noise: step 1e-6 relative, tolerance 1e-7).
    e = jnp.array([0.0, 0.03, 0.08])
    base = WormLikeChainCollagen()
    g = jax.grad(lambda law: jnp.sum(law.modulus(e, 1e9)))(base)
    for name in ("persistence_length", "molecule_area", "rho_o", "temperature"):
        v0 = float(getattr(base, name))
        h = 1e-6 * v0
        f = lambda v, name=name: float(jnp.sum(
            WormLikeChainCollagen(**{name: v}).modulus(e, 1e9)))
        fd = (f(v0 + h) - f(v0 - h)) / (2 * h)
        np.testing.assert_allclose(float(getattr(g, name)), fd, rtol=1e-7, err_msg=name)


def test_forward_mode_adjoint(cat, cat_grad):
    # jvp with adjoint="forward" along V_f equals the reverse-mode gradient (1e-9).
    p = tendax.tendon._stress_strain.as_arrays(cat)
    tangent = jax.tree.map(jnp.zeros_like, p)
    tangent = eqx_set(tangent, "V_f", 1.0)
    _, dv = jax.jvp(lambda q: objective(q, adjoint="forward"), (p,), (tangent,))
    np.testing.assert_allclose(dv, cat_grad.V_f, rtol=1e-9)


def eqx_set(module, name, value):
    import equinox as eqx

    return eqx.tree_at(lambda m: getattr(m, name), module, jnp.asarray(value, dtype=float))


def test_batched_grid_equals_loop(cat_curve):
    # A 3 x 3 grid (9 sets, the CLI's batch size: one compile for both).
    V_f = np.array([0.35, 0.5, 0.65])
    r_f = np.array([3.0e-6, 3.5e-6, 4.0e-6])
    VV, RR = np.meshgrid(V_f, r_f, indexing="ij")
    grid = TendonParams.cat_soleus(V_f=VV, r_f=RR)
    out = stress_strain(grid, EPS)
    assert out.sigma_t.shape == (3, 3, EPS.size)
    for i in range(3):
        for j in range(3):
            one = stress_strain(TendonParams.cat_soleus(V_f=VV[i, j], r_f=RR[i, j]), EPS)
            # vmap runs the same solves in lock-step: equal up to rounding (1e-12).
            np.testing.assert_allclose(out.sigma_t[i, j], one.sigma_t, rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(out.sigma_t[1, 2], cat_curve.sigma_t, rtol=1e-12)
    # jax.jit(jax.vmap(...)) over a params pytree gives the same.
    vm = jax.jit(jax.vmap(lambda v, r: stress_strain(TendonParams.cat_soleus(V_f=v, r_f=r),
                                                     EPS, throw=False).sigma_t))(
        VV.ravel(), RR.ravel())  # throw=False: no host callback, so the program is cached
    np.testing.assert_allclose(vm.reshape(3, 3, -1), out.sigma_t, rtol=1e-12, atol=1e-6)


@pytest.mark.parametrize(
    "changes, match",
    [
        (dict(V_f=1.5), "V_f"), (dict(V_f=-0.1), "V_f"), (dict(L_o=0.0), "L_o"),
        (dict(r_f=-4e-6), "r_f"), (dict(x_o=-1.0), "x_o"), (dict(E_hat=0.0), "E_hat"),
        (dict(E_m=float("nan")), "E_m"), (dict(A_t=0.0), "A_t"), (dict(r_a=-0.1), "r_a"),
        (dict(eta_t=-1.0), "eta_t"),
        (dict(collagen=WormLikeChainCollagen(rho_o=1.5)), "rho_o"),
    ],
)
def test_bad_input_raises(changes, match):
    with pytest.raises(ValueError, match=match):
        stress_strain(TendonParams.cat_soleus(**changes), EPS[:3])


def test_bad_strains_and_method_raise(cat):
    with pytest.raises(ValueError, match="eps"):
        stress_strain(cat, np.array([0.01, np.nan]))
    with pytest.raises(ValueError, match="method"):
        stress_strain(cat, EPS[:3], method="euler")
    with pytest.raises(ValueError, match="forces"):
        force_stiffness(cat, np.array([np.inf]))


def test_public_surface():
    assert tendax.TendonParams is tendax.tendon.TendonParams
    p = TendonParams.human_patellar()
    assert (float(p.L_o), float(p.r_f), float(p.A_t)) == (100e-6, 10e-6, 84.0e-6)


def test_stress_strain_and_load_cycle_report_their_result():
    # `throw=False` leaves NaN where the solve stopped; `.result` says why.
    import diffrax

    from tendax.tendon import load_cycle, stress_strain

    p = TendonParams.cat_soleus()
    eps = np.linspace(0.0, 0.08, 5)
    ok = stress_strain(p, eps)
    assert ok.result == diffrax.RESULTS.successful
    short = stress_strain(p, eps, max_steps=2, throw=False)
    assert short.result == diffrax.RESULTS.max_steps_reached
    assert np.isnan(np.asarray(short.sigma_t)[-1])
    ts = np.linspace(0.0, 0.1, 4)
    cycle = load_cycle(p, lambda t: 50.0 * t, 0.1, ts=ts)
    assert cycle.result == diffrax.RESULTS.successful
    cut = load_cycle(p, lambda t: 50.0 * t, 0.1, ts=ts, max_steps=2, throw=False)
    assert cut.result == diffrax.RESULTS.max_steps_reached
