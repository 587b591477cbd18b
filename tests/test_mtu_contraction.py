"""The general muscle-tendon unit (`tendax.mtu.simulate_contraction`).

Checked against (1) the [M12] fixed-end contraction (`fixed_end_contraction`) with the
Hill muscle and the linear tendon, and (2) an independent scipy `solve_ivp` (Radau)
reference written here in numpy for the DeGroote muscle with pennation, fiber damping
and DeGroote's tendon, in fixed-end, isokinetic stretch and shortening (one batched
solve). Both at tolerances set by the integrators (stated at each assert).
"""

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from tendax import MuscleParams
from tendax.mtu import (
    CollagenTendon,
    DeGrooteTendon,
    FixedLength,
    Isokinetic,
    MuscleTendonUnit,
    SampledLength,
    Sinusoid,
    ThelenTendon,
    excitation_from_csv,
    fixed_end_contraction,
    simulate_contraction,
)
from tendax.muscle import DeGrooteParams, ThelenParams
from tendax.tendon import TendonParams

T1 = 0.3
TS = np.linspace(0.0, T1, 16)
SPEEDS = np.array([0.0, 0.15, -0.15])  # m/s: fixed end, stretch, shortening
MUSCLE = dict(F_max=800.0, l_opt=0.09, alpha_opt=0.3, v_max=10.0, beta=0.02, a_0=0.02)
L_S = 0.2


def _reference(speed):
    """Numpy/scipy DeGroote MTU, written from docs/mtu.md, independent of tendax."""
    F, lo, ao, vmax, beta, a0 = (MUSCLE[k] for k in ("F_max", "l_opt", "alpha_opt", "v_max",
                                                     "beta", "a_0"))
    h = lo * np.sin(ao)
    b = [(0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465),
         (0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188),
         (0.1, 1.0, 0.5 * np.sqrt(0.5), 0.0)]

    def fl(x):
        return sum(b1 * np.exp(-0.5 * (x - b2) ** 2 / (b3 + b4 * x) ** 2) for b1, b2, b3, b4 in b)

    def fv(v):
        return -0.3211346127989808 * np.arcsinh(-8.149 * v - 0.374) + 0.8825327733249912

    def fpe(x):
        off = np.exp(4 * (0.2 - 1) / 0.6)
        return (np.exp(4 * (x - 1) / 0.6) - off) / (np.exp(4) - off)

    kT = np.log(1.2 / 0.2) / 0.049

    def ft(x):
        return 0.2 * np.exp(kT * (x - 1)) - 0.2

    l_mt0 = lo * np.cos(ao) + L_S * 1.02
    v_mt = speed

    def lmt(t):
        return l_mt0 + speed * t

    def balance(l, v, a, t):
        along = np.sqrt(l**2 - h**2)
        cos = along / l
        vn = v / (vmax * lo)
        fm = F * (a * fl(l / lo) * fv(vn) + fpe(l / lo) + beta * vn)
        return fm * cos - F * ft((lmt(t) - along) / L_S)

    l0 = brentq(lambda l: balance(l, v_mt * np.sqrt(l**2 - h**2) / l, a0, 0.0), 0.5 * lo,
                2 * lo, xtol=1e-15, rtol=1e-15)

    def velocity(t, l, a):
        return brentq(lambda v: balance(l, v, a, t), -5 * vmax * lo, 5 * vmax * lo,
                      xtol=1e-15, rtol=1e-15)

    def rhs(t, y):
        l, a = y
        f = 0.5 * np.tanh(0.1 * (1.0 - a))
        z = 0.5 + 1.5 * a
        da = ((f + 0.5) / (0.015 * z) + (0.5 - f) * z / 0.060) * (1.0 - a)
        return [velocity(t, l, a), da]

    sol = solve_ivp(rhs, (0, T1), [l0, a0], method="LSODA", t_eval=TS, rtol=1e-12,
                    atol=1e-14)
    l, a = sol.y
    along = np.sqrt(l**2 - h**2)
    return F * ft((lmt(TS) - along) / L_S), l, a


@pytest.fixture(scope="module")
def degroote_batch():
    unit = MuscleTendonUnit(DeGrooteParams(**MUSCLE), DeGrooteTendon(l_s=L_S))
    l_mt0 = MUSCLE["l_opt"] * np.cos(MUSCLE["alpha_opt"]) + L_S * 1.02
    path = Isokinetic(length=l_mt0, speed=SPEEDS, t_start=0.0, duration=T1)
    return simulate_contraction(unit, path, t1=T1, ts=TS, excitation=1.0, rtol=1e-10,
                                atol=1e-12)


@pytest.mark.parametrize("i", range(len(SPEEDS)))
def test_degroote_against_scipy(degroote_batch, i):
    force, l, a = _reference(SPEEDS[i])
    res = degroote_batch
    peak = np.max(force)
    # LSODA at rtol 1e-12 (1e-10 from Radau and DOP853) against Kvaerno5 at rtol 1e-10.
    err = np.max(np.abs(res.tendon_force[i] - force)) / peak
    assert err < 1e-7, f"tendon force: {err:.2e} of the peak"
    np.testing.assert_allclose(res.fiber_length[i], l, rtol=1e-8)
    np.testing.assert_allclose(res.activation[i], a, rtol=0, atol=5e-8)


def test_degroote_outputs_consistent(degroote_batch):
    res = degroote_batch
    h = MUSCLE["l_opt"] * np.sin(MUSCLE["alpha_opt"])
    np.testing.assert_allclose(res.fiber_length * np.sin(res.pennation), h, rtol=1e-12)
    np.testing.assert_allclose(res.tendon_length + res.fiber_length * np.cos(res.pennation),
                               res.mtu_length, rtol=1e-12)
    # Early in the ramp (9 mm at t = 0.06 s, fibers near l_opt) the force-velocity
    # curve orders them: eccentric > isometric > concentric.
    assert res.tendon_force[1, 3] > res.tendon_force[0, 3] > res.tendon_force[2, 3]
    assert res.peak_force().shape == (3,)


def test_equilibrium_start_of_the_fixed_end_unit_is_the_m12_rest():
    """[M12] muscle + linear collagen tendon at `l_MT = l_o + x_o`: the default start
    (the fiber in equilibrium at zero activation, by bisection and one implicit Newton
    step) is the rest state `l = l_o` that `fixed_end_contraction` starts from."""
    m, t = MuscleParams(), TendonParams()
    ts = np.linspace(0.0, 0.6, 13)
    ref = fixed_end_contraction(m, t, t1=0.6, ts=ts, tendon_model="linear")
    res = simulate_contraction(MuscleTendonUnit(m, CollagenTendon(t, "linear")),
                               FixedLength(m.l_o + t.x_o), t1=0.6, ts=ts)
    np.testing.assert_allclose(res.fiber_length[0], m.l_o, rtol=1e-15)
    # The same vector field from starts equal to round-off (9e-17 N apart): the step
    # sequences part, so the two agree to the solver's tolerance (rtol 1e-8), measured
    # 2.9e-8 of the peak force.
    assert np.max(np.abs(res.tendon_force - ref.tendon_force)) / np.max(ref.tendon_force) < 2e-7
    np.testing.assert_allclose(res.state, ref.state, rtol=0, atol=1e-8)


def test_paths_and_files(tmp_path):
    ramp = Isokinetic(length=0.3, speed=-0.1, t_start=0.1, duration=0.2)
    t = np.linspace(0.0, 0.5, 11)
    np.testing.assert_allclose(ramp(t), 0.3 - 0.1 * np.clip(t - 0.1, 0, 0.2), rtol=1e-15)
    f = tmp_path / "lmt.csv"
    f.write_text("t [s], l_MT [mm]\n0.0, 300\n0.1, 300\n0.3, 280\n0.5, 280\n")
    sampled = SampledLength.from_csv(f)
    np.testing.assert_allclose(sampled(t), ramp(t), rtol=1e-14)
    mid = np.array([0.05, 0.2, 0.4])
    np.testing.assert_allclose(sampled.velocity(mid), ramp.velocity(mid), atol=1e-14)
    sine = Sinusoid(length=0.3, amplitude=0.01, frequency=2.0)
    eps = 1e-6
    np.testing.assert_allclose(sine.velocity(0.1), (sine(0.1 + eps) - sine(0.1 - eps)) / (2 * eps),
                               rtol=1e-8)
    e = tmp_path / "emg.csv"
    e.write_text("t [ms], u [-]\n0, 0\n100, 0.5\n200, 1.0\n")
    u = excitation_from_csv(e)
    assert float(u(0.15)) == pytest.approx(0.75, rel=1e-14)
    e.write_text("t [ms], u [-]\n0, 0\n100, 50\n")
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        excitation_from_csv(e)
    with pytest.raises(ValueError, match="strictly"):
        SampledLength([0.0, 0.0], [0.3, 0.3])


def test_bad_inputs():
    unit = MuscleTendonUnit(DeGrooteParams(), DeGrooteTendon())
    with pytest.raises(TypeError, match="muscle must be a tendax.muscle.AbstractMuscle"):
        MuscleTendonUnit(TendonParams(), DeGrooteTendon())
    with pytest.raises(TypeError, match="tendon must be"):
        MuscleTendonUnit(DeGrooteParams(), TendonParams())
    with pytest.raises(ValueError, match="Isokinetic.duration"):
        Isokinetic(length=0.3, speed=0.1, duration=0.0)
    with pytest.raises(ValueError, match="t1"):
        simulate_contraction(unit, t1=-1.0)
    with pytest.raises(ValueError, match="CollagenTendon.tendon_model"):
        CollagenTendon(TendonParams(), "rubber")
    # The old keyword of the multiscale | linear choice is named with its replacement.
    with pytest.raises(TypeError, match="'law' is now 'tendon_model'"):
        CollagenTendon(TendonParams(), law="linear")
    with pytest.raises(ValueError, match="eta_m"):
        simulate_contraction(MuscleTendonUnit(MuscleParams(eta_m=0.0),
                                              CollagenTendon(TendonParams(eta_t=0.0))))


@pytest.mark.parametrize("muscle,c", [(DeGrooteParams(), 0.0), (DeGrooteParams(), 300.0),
                                      (MuscleParams(), 12.0), (ThelenParams(), 0.0),
                                      (ThelenParams(), 300.0)])
def test_fiber_velocity_root_and_derivatives(muscle, c):
    """Root of `A f_v(v) + G + c v` (closed form for c = 0, bracketed Newton otherwise), and
    its implicit-function derivatives against central differences."""
    import jax
    import jax.numpy as jnp

    from tendax.mtu import fiber_velocity_root

    scale = 30.0 if isinstance(muscle, MuscleParams) else 800.0
    # Thelen's f_V depends on the activation too (0.4 here); G spans shortening,
    # lengthening and Thelen's extrapolated lengthening branch (-G/A = 1.44 > 0.95 F_len).
    A = scale * jnp.array([0.7, 0.5, 0.9, 0.5])
    G = scale * jnp.array([-0.9, -0.2, -1.3, -0.72])
    act = 0.4
    root = jax.jit(jax.vmap(lambda a, g: fiber_velocity_root(a, g, c, muscle, act)))
    grads = jax.jit(jax.vmap(jax.grad(lambda a, g: fiber_velocity_root(a, g, c, muscle, act),
                                      argnums=(0, 1))))
    v = root(A, G)
    resid = A * muscle.force_velocity_multiplier(v, act) + G + c * v
    assert np.max(np.abs(resid)) < 1e-10 * scale
    dA, dG = grads(A, G)
    h = 1e-6 * scale
    np.testing.assert_allclose(dA, (root(A + h, G) - root(A - h, G)) / (2 * h), rtol=1e-5)
    np.testing.assert_allclose(dG, (root(A, G + h) - root(A, G - h)) / (2 * h), rtol=1e-5)


@pytest.mark.parametrize("unit", [
    MuscleTendonUnit(DeGrooteParams(alpha_opt=0.2, beta=0.01),
                     CollagenTendon(TendonParams.human_patellar(x_o=0.2), "linear")),
    MuscleTendonUnit(MuscleParams(), DeGrooteTendon(l_s=0.055, eps0=0.04)),
    MuscleTendonUnit(ThelenParams(alpha_opt=0.2, F_max=3000.0),
                     CollagenTendon(TendonParams.human_patellar(x_o=0.2), "linear")),
], ids=["degroote+collagen", "m12+degroote-tendon", "thelen+collagen"])
def test_any_muscle_with_any_tendon_balances(unit):
    """The state the vector field computes satisfies the series force balance
    `F_M(a, l, l') cos(alpha) = F_T(l_T) + eta_t l_T'` for crossed model pairs."""
    import jax
    import jax.numpy as jnp

    from tendax.mtu import Sinusoid
    from tendax.mtu._contraction import _state_of

    table = unit.tendon.prepare()
    l_opt = float(unit.muscle.l_opt)
    l_MT = 0.98 * l_opt + float(unit.slack_length()) * 1.01
    path = Sinusoid(length=l_MT, amplitude=0.002, frequency=3.0)
    z = jnp.array([0.5, 0.4]) if isinstance(unit.muscle, MuscleParams) else jnp.array([0.3])

    @jax.jit
    def balance(t, ln):
        y = jnp.concatenate([jnp.reshape(ln, (1,)), z])
        v, cos, l_T, _, F_T, a = _state_of(unit, table, path, t, y)
        # The fiber force the OpenSim checks test (`fiber_force`), not the solver's parts.
        F_M = unit.muscle.fiber_force(unit.muscle.activation(z), ln * l_opt, v)
        v_T = path.velocity(t) - v / cos
        return F_M * cos - (table.elastic_force(l_T, unit.muscle.F_max)
                            + table.damping() * v_T), F_T

    for t, ln in [(0.01, 0.97), (0.05, 0.99), (0.1, 1.0)]:
        r, F_T = balance(t, ln)
        assert float(F_T) > 0
        assert abs(float(r)) < 1e-9 * float(unit.muscle.F_max), (t, ln, float(r))


def test_thelen_with_collagen_tendon_forward_gradient():
    """Thelen + the [M12] linear collagen tendon (damped, so the bracketed Newton
    velocity solve), vmapped over a grid of the fiber volume fraction `V_f` in forward
    mode: the slope of the final tendon force against central differences of the same
    compiled program's values (step 1e-4, rtol 1e-10: noise and truncation ~1e-6
    relative). `V_f` sets the initial equilibrium too, so this also checks the
    implicit-function derivative of `initial_fiber_length`."""
    import diffrax
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    from tendax.mtu import solve_contraction

    tendon = TendonParams.human_patellar(x_o=0.2, eta_t=50.0)
    unit = MuscleTendonUnit(ThelenParams(alpha_opt=0.2, F_max=3000.0, a_0=0.05),
                            CollagenTendon(tendon, "linear"))
    # Fixed end: the fiber shortens throughout. (Across a sign change of the fiber
    # velocity, where Thelen's f_V has a kink, the forward sensitivity through an
    # adaptive solver is only first-order accurate across the step that straddles it:
    # an isokinetic stretch measured 4e-4 of the largest slope against central
    # differences.)
    path = FixedLength(0.1 * np.cos(0.2) + 0.2 * 1.005)
    ts = jnp.linspace(0.0, 0.1, 6)

    def final_force(V_f):
        u = eqx.tree_at(lambda q: q.tendon.params.V_f, unit, V_f)
        res = solve_contraction(u, path, ts, 0.1, excitation=1.0, rtol=1e-10, atol=1e-12,
                                adjoint=diffrax.ForwardMode())
        return res.tendon_force[-1]

    program = jax.jit(jax.vmap(lambda r: jax.jvp(final_force, (r,), (jnp.ones_like(r),))))
    grid, h = jnp.array([0.3, 0.5]), 1e-4
    values, slopes = program(grid)
    fd = (program(grid + h)[0] - program(grid - h)[0]) / (2 * h)
    assert np.all(np.asarray(values) > 100.0)  # a loaded tendon, not a slack one
    # Measured 9e-8 and 5e-8 relative.
    np.testing.assert_allclose(slopes, fd, rtol=1e-6)


def test_an_implausible_contraction_warns_with_the_numbers():
    # A path 0.1 m longer than optimal fiber + slack tendon: fiber and tendon are held
    # far stretched and pull 4.5 F_max. Such a result once passed
    # without a word (21,170 N from a 3,549 N muscle); now it warns with the peak, the
    # ratio to F_max, the strain and what to check.
    import tendax

    unit = MuscleTendonUnit(DeGrooteParams(F_max=1000.0, l_opt=0.1), DeGrooteTendon(l_s=0.2))
    path = FixedLength(0.1 + 0.25 * 1.2)
    with pytest.warns(tendax.PlausibilityWarning) as record:
        res = simulate_contraction(unit, path, t1=0.05, ts=np.linspace(0.0, 0.05, 6),
                                   excitation=0.5)
    message = str(record[0].message)
    peak = float(np.max(res.tendon_force))
    assert peak > 2 * 1000.0
    assert f"the peak force {peak:.6g} N is {peak / 1000.0:.3g} x F_max = 1000 N" in message
    # The fiber takes most of the stretch: the tendon's 8.7 % is within the range.
    assert float(np.max(np.asarray(res.tendon_length) / 0.2 - 1)) < 0.15
    assert "strain" not in message
    assert "slack (rest) length suits the muscle and the path" in message


def test_plausibility_check_names_the_batch_member_and_the_strain():
    import tendax
    from tendax._internal._errors import warn_if_implausible

    force = np.array([[0.0, 900.0, 1000.0], [0.0, 2500.0, 100.0]])  # member 1: 2.5 F_max
    with pytest.warns(tendax.PlausibilityWarning,
                      match=r"2500 N is 2\.5 x F_max = 1000 N \(batch member \(1,\)\)"):
        warn_if_implausible("x", force=force, F_max=1000.0)
    with pytest.warns(tendax.PlausibilityWarning, match=r"strain of 0\.2 \(20 %\)"):
        warn_if_implausible("x", tendon_length=np.array([[0.2, 0.24]]), rest_length=[0.2])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_if_implausible("x", force=force[:1], F_max=1000.0,
                            tendon_elongation=np.array([[0.0, 0.01]]), rest_length=0.2)


def test_the_unit_takes_declared_interfaces_only():
    # Muscles and tendon laws are recognised by their abstract base, not by a list of
    # classes: an incomplete model cannot be built, a foreign object is refused by name.
    from tendax.mtu import AbstractTendonLaw
    from tendax.muscle import AbstractMuscle

    class Half(AbstractMuscle):
        F_max: float = 1.0

        def optimal_fiber_length(self):
            return 0.1

    with pytest.raises(TypeError, match="abstract"):
        Half()
    for m in (MuscleParams(), DeGrooteParams(), ThelenParams()):
        assert isinstance(m, AbstractMuscle)
    assert isinstance(CollagenTendon(TendonParams.cat_soleus()), AbstractTendonLaw)
    with pytest.raises(TypeError, match=r"muscle must be a tendax\.muscle\.AbstractMuscle"):
        MuscleTendonUnit(TendonParams.cat_soleus(), DeGrooteTendon())
    with pytest.raises(TypeError, match=r"tendon must be a tendax\.mtu\.AbstractTendonLaw"):
        MuscleTendonUnit(DeGrooteParams(), TendonParams.cat_soleus())


def test_passive_degroote_needs_fiber_damping_and_says_so():
    # An undamped DeGroote fiber in an undamped tendon at zero excitation: its velocity
    # f_V^-1((F_T/cos - P)/(a f_L)) diverges as a -> 0 (OpenSim slows to a halt too, at
    # 0.14 s). A constant excitation is refused up front
    # (test_muscle_passive.py); a command is not, and the solve's error says
    # what to change; with the fiber damped the same passive stretch runs, and the
    # tendon force rises with the stretch.
    from tendax import SolverError
    from tendax.mtu import Isokinetic
    from tendax.muscle import Pulse

    stretch = Isokinetic(length=0.3, speed=0.1, t_start=0.0, duration=0.3)
    ts = np.linspace(0.0, 0.3, 7)
    undamped = MuscleTendonUnit(DeGrooteParams(alpha_opt=0.2, a_0=0.02), DeGrooteTendon())
    off = Pulse(t_on=0.0, duration=1e9, amplitude=0.0)  # what excitation=0.0 becomes
    with pytest.raises(SolverError, match=r"activation fell to .*\(DeGrooteParams\.beta"
                                          r".*DeGrooteParams\.a_min"):
        simulate_contraction(undamped, stretch, t1=0.3, ts=ts, excitation=off,
                             max_steps=5000)
    damped = MuscleTendonUnit(DeGrooteParams(alpha_opt=0.2, a_0=0.02, beta=0.01),
                              DeGrooteTendon())
    res = simulate_contraction(damped, stretch, t1=0.3, ts=ts, excitation=0.0)
    F = np.asarray(res.tendon_force)
    assert np.all(np.isfinite(F)) and float(np.asarray(res.activation)[-1]) < 1e-9
    assert np.all(np.diff(F[2:]) > 0)  # passive: the force follows the stretch


def test_a_fiber_clamped_at_its_minimum_length_warns():
    # Thelen's fiber shortened at 0.5 m/s reaches OpenSim's minimum fiber length (the
    # clamp of MuscleFixedWidthPennationModel) at t = 0.2 s: the force there is the
    # clamp's (0 N), so the result warns with the floor and the count of save times.
    m = ThelenParams(alpha_opt=0.2, F_max=1000.0)
    unit = MuscleTendonUnit(m, ThelenTendon(l_s=0.2))
    path = Isokinetic(length=float(m.l_opt * np.cos(m.alpha_opt)) + 0.2, speed=-0.5,
                      t_start=0.0, duration=0.3)
    floor = float(m.minimum_fiber_length())
    from tendax import PlausibilityWarning

    with pytest.warns(PlausibilityWarning,
                      match=rf"minimum length {floor:.4g} m at 3 of 7 save times"):
        res = simulate_contraction(unit, path, t1=0.3, ts=np.linspace(0.0, 0.3, 7),
                                   excitation=1.0)
    np.testing.assert_array_equal(np.asarray(res.fiber_length)[4:], floor)


def test_equilibrium_start_in_the_tendon_slack_range():
    # gait10dof18musc's bifemsh_l shortening at 0.59 m/s at activation 0.05: the damped
    # fiber's force stays below the tendon's even with the tendon slack, so the
    # equilibrium lies in the slack range. The bracket reaches it (it used to end at the
    # slack length, and a Newton step from there gave a 128 % tendon strain): the
    # residual of the equilibrium is zero to round-off there and the tendon is slack.
    import tendax.examples
    from tendax.mtu import from_osim, initial_fiber_length

    unit = from_osim(tendax.examples.path("gait10dof18musc.osim"), "bifemsh_l")
    table = unit.tendon.prepare()
    l_MT, v_MT, a = 0.2713, -0.59, 0.05
    path = Isokinetic(length=l_MT, speed=v_MT, t_start=0.0, duration=0.1)
    l0 = float(initial_fiber_length(unit, table, path, a))
    h = float(unit.fiber_width())
    along = np.sqrt(l0**2 - h**2)
    cos = along / l0
    F_max = float(unit.muscle.F_max)
    F_M = float(unit.muscle.fiber_force(a, l0, v_MT * cos))
    F_T = float(table.elastic_force(l_MT - along, F_max))
    assert abs(F_M * cos - F_T) < 1e-9 * F_max, (F_M * cos, F_T)
    assert l_MT - along < float(unit.slack_length())


def test_a_start_without_equilibrium_fails_and_says_why():
    # Thelen's fiber at ~10 l_opt: even a tendon stretched to twice its slack length
    # cannot balance its passive force, so no fiber length is an equilibrium; the solve
    # fails at once (not after max_steps rejected steps) and says why.
    from tendax import SolverError

    m = ThelenParams(alpha_opt=0.2, F_max=1000.0)
    unit = MuscleTendonUnit(m, ThelenTendon(l_s=0.2))
    path = Isokinetic(length=10 * float(m.l_opt) + 0.2, speed=-0.5, t_start=0.0,
                      duration=0.3)
    with pytest.raises(SolverError, match=r"initial state is not finite.*'equilibrium'"):
        simulate_contraction(unit, path, t1=0.3, ts=np.linspace(0.0, 0.3, 7),
                             excitation=1.0)
