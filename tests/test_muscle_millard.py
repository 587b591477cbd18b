"""The Millard 2012 muscle's curves, parameters and interface (`tendax.muscle.MillardParams`,
`tendax.muscle.BezierCurve`, `tendax.mtu.MillardTendon`).

Every curve is checked against OpenSim 4.6's own curve objects (`opensim.ActiveForceLengthCurve`
and the others, `calcValue` / `calcDerivative(x, 1)`) on grids that reach beyond the Bézier
domain, and the curves `MillardParams` uses against those of an OpenSim
`Millard2012EquilibriumMuscle` after `finalizeFromProperties` (which edits them for the
damped and the undamped model). Everything tendax evaluates here is one jitted program
(`computed`, module scope).
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tendax.mtu import MillardTendon, MuscleTendonUnit
from tendax.muscle import (
    BezierCurve,
    MillardParams,
    millard_active_force_length_curve,
    millard_fiber_force_length_curve,
    millard_force_velocity_curve,
    millard_force_velocity_inverse_curve,
    millard_tendon_force_length_curve,
)

# (name, tendax factory, OpenSim class, arguments (None: the defaults), grid): the grids
# reach beyond each Bézier domain on both sides (the straight-line extrapolation).
CURVES = [
    ("fal", millard_active_force_length_curve, "ActiveForceLengthCurve", None, (0.0, 2.2)),
    (
        "fal2",
        millard_active_force_length_curve,
        "ActiveForceLengthCurve",
        (0.5, 0.7, 1.6, 0.5, 0.0),
        (0.0, 2.2),
    ),
    ("fv", millard_force_velocity_curve, "ForceVelocityCurve", None, (-1.5, 1.5)),
    (
        "fv2",
        millard_force_velocity_curve,
        "ForceVelocityCurve",
        (0.1, 0.2, 4.0, 0.05, 0.1, 1.6, 0.3, 0.7),
        (-1.5, 1.5),
    ),
    ("fvinv", millard_force_velocity_inverse_curve, "ForceVelocityInverseCurve", None, (-0.2, 1.7)),
    (
        "fvinv2",
        millard_force_velocity_inverse_curve,
        "ForceVelocityInverseCurve",
        (0.1, 0.2, 4.0, 0.05, 0.1, 1.6, 0.3, 0.7),
        (-0.2, 1.9),
    ),
    ("fpe", millard_fiber_force_length_curve, "FiberForceLengthCurve", None, (0.8, 2.0)),
    (
        "fpe2",
        millard_fiber_force_length_curve,
        "FiberForceLengthCurve",
        (0.1, 0.6, 0.3, 3.0, 0.4),
        (0.8, 2.0),
    ),
    ("fse", millard_tendon_force_length_curve, "TendonForceLengthCurve", None, (0.95, 1.08)),
    (
        "fse2",
        millard_tendon_force_length_curve,
        "TendonForceLengthCurve",
        (0.06, 30.0, 0.5, 0.7),
        (0.95, 1.1),
    ),
]
N_GRID = 201
FD_STEP = 1e-6
DAMPED = MillardParams(F_max=1200.0, l_opt=0.08, alpha_opt=0.3, v_max=8.0)
CLASSIC = MillardParams.classic(F_max=1200.0, l_opt=0.08, alpha_opt=0.3, v_max=8.0)
TENDON = MillardTendon(l_s=0.25, eps0=0.05)
L_NORM = np.linspace(0.3, 2.0, 41)
V_NORM = np.linspace(-1.3, 1.3, 41)
F_V = np.linspace(0.05, 1.35, 27)


def _grid(lo, hi):
    return np.linspace(lo, hi, N_GRID)


@jax.jit
def _on_grid(curve, x):
    """`(y, dy/dx, central difference)` of `curve` on `x` (one program per segment count)."""
    y, dydx = curve.value_and_derivative(jnp.concatenate([x, x + FD_STEP, x - FD_STEP]))
    n = x.shape[0]
    return y[:n], dydx[:n], (y[n : 2 * n] - y[2 * n :]) / (2 * FD_STEP)


@jax.jit
def _parameter_jacobians():
    """Forward-mode derivatives with respect to the curve properties (through the control
    points and the implicit u solve), and central differences of the builders."""
    out = {}
    for key, build, p0, x, h in (
        (
            "fal",
            millard_active_force_length_curve,
            [0.4441, 0.73, 1.8123, 0.8616, 0.1],
            [0.55, 0.8, 1.3],
            1e-6,
        ),
        (
            "fse",
            millard_tendon_force_length_curve,
            [0.049, 28.0, 0.66, 0.5],
            [1.005, 1.02, 1.06],
            1e-7,
        ),
    ):
        p0, x = jnp.array(p0), jnp.array(x)

        def at(p, build=build, x=x):
            return build(*p)(x)

        eye = jnp.eye(p0.shape[0]) * h
        out[key] = (
            jax.jacfwd(at)(p0),
            jnp.stack([(at(p0 + e) - at(p0 - e)) / (2 * h) for e in eye], -1),
        )
    return out


@jax.jit
def _interface(m):
    ln, vn, fv = jnp.asarray(L_NORM), jnp.asarray(V_NORM), jnp.asarray(F_V)
    l, v = ln * m.l_opt, vn * m.v_max * m.l_opt
    A, P, c = m.fiber_force_parts(0.7, l)
    return dict(
        fal=m.active_force_length(ln),
        fpe=m.passive_force_length(ln),
        fv=m.force_velocity(vn),
        A=A,
        P=P,
        c=c,
        fv_mult=m.force_velocity_multiplier(v, 0.7),
        fv_slope=m.force_velocity_multiplier_slope(v, 0.7),
        fv_slope_fd=(
            m.force_velocity_multiplier(v + 1e-7, 0.7) - m.force_velocity_multiplier(v - 1e-7, 0.7)
        )
        / 2e-7,
        fv_of_v_undamped=m.force_velocity_multiplier(m.undamped_fiber_velocity(fv, 0.7), 0.7),
        fv_inv=m.force_velocity_inverse(fv),
        v_outside=m.undamped_fiber_velocity(jnp.array([-0.1, 1.5]), 0.7),
        rate=jax.vmap(lambda u, a: m.activation_state_rate(u, jnp.reshape(a, (1,)))[0])(
            jnp.array([1.0, 0.0, 0.5, 0.005, 0.3]), jnp.array([0.2, 0.2, 0.7, 0.0, 0.3])
        ),
        z0=m.initial_activation_state(),
        clamped_l=m.clamp_fiber_length(jnp.array([0.01, 0.05, 0.1])),
        clamped_v=m.clamp_fiber_velocity(
            jnp.array([0.01, 0.01, 0.05]), jnp.array([-0.1, 0.1, -0.1])
        ),
    )


@jax.jit
def _tendon(tendon):
    lt = jnp.linspace(0.9, 1.1, 21) * tendon.l_s
    return (
        tendon.elastic_force(lt, 1200.0),
        tendon.stiffness(lt, 1200.0),
        (tendon.elastic_force(lt + 1e-8, 1200.0) - tendon.elastic_force(lt - 1e-8, 1200.0)) / 2e-8,
    )


@pytest.fixture(scope="module")
def computed():
    out = {
        name: _on_grid(build(*(args or ())), jnp.asarray(_grid(*span)))
        for name, build, _, args, span in CURVES
    }
    jac = _parameter_jacobians()
    out["fal_jac"], out["fal_jac_fd"] = jac["fal"]
    out["fse_jac"], out["fse_jac_fd"] = jac["fse"]
    out["damped"], out["classic"] = _interface(DAMPED), _interface(CLASSIC)
    out["tendon"] = _tendon(TENDON)
    return out


@pytest.fixture(scope="module")
def osim():
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("Warn")
    osim.Logger.removeFileSink()
    return osim


def _theirs(curve, xs):
    return (
        np.array([curve.calcValue(float(x)) for x in xs]),
        np.array([curve.calcDerivative(float(x), 1) for x in xs]),
    )


@pytest.mark.parametrize(
    "name,cls,args,span", [(c[0], c[2], c[3], c[4]) for c in CURVES], ids=[c[0] for c in CURVES]
)
def test_curve_against_opensim(computed, osim, name, cls, args, span):
    # Measured: value within 7e-13, slope within 8e-11 (the tendon's; OpenSim stops its
    # own Newton iteration for u at |x(u) - x| <= 100 eps, which the steep toe amplifies).
    y, dydx, _ = (np.asarray(a) for a in computed[name])
    theirs = getattr(osim, cls)(*(args or ()))
    ty, tdy = _theirs(theirs, _grid(*span))
    np.testing.assert_allclose(y, ty, rtol=0, atol=1e-11, err_msg=name)
    np.testing.assert_allclose(
        dydx, tdy, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(tdy))), err_msg=name
    )


@pytest.mark.parametrize("name", [c[0] for c in CURVES])
def test_curve_slope_against_finite_differences(computed, name):
    # Central differences (step 1e-6): error O(h^2 y''') plus rounding 1e-10; the curves
    # are C2, so the slope is checked everywhere but within one step of a segment joint
    # (none of the grid points is that close).
    _, dydx, fd = (np.asarray(a) for a in computed[name])
    np.testing.assert_allclose(dydx, fd, rtol=0, atol=2e-6 * max(1.0, np.max(np.abs(dydx))))


def test_parameter_derivatives(computed):
    # Derivatives with respect to the curve properties (through the control points and
    # the implicit u solve) against central differences.
    np.testing.assert_allclose(computed["fal_jac"], computed["fal_jac_fd"], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(computed["fse_jac"], computed["fse_jac_fd"], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("damping", [0.1, 0.0], ids=["damped", "classic"])
def test_curves_in_use_are_opensims(computed, osim, damping):
    """OpenSim edits the curves when it finalizes the muscle (damped: f_L floor 0, f_V flat
    beyond v_max; classic: f_L floor 0.1, f_V slopes at v_max half those near it); the
    curves MillardParams uses are the edited ones."""
    m = osim.Millard2012EquilibriumMuscle()
    m.set_fiber_damping(damping)
    m.finalizeFromProperties()
    ours = computed["damped" if damping else "classic"]
    fal, _ = _theirs(m.getActiveForceLengthCurve(), L_NORM)
    fpe, _ = _theirs(m.getFiberForceLengthCurve(), L_NORM)
    fv, _ = _theirs(m.getForceVelocityCurve(), V_NORM)
    np.testing.assert_allclose(ours["fal"], fal, atol=1e-11)
    np.testing.assert_allclose(ours["fpe"], fpe, atol=1e-11)
    np.testing.assert_allclose(ours["fv"], fv, atol=1e-11)
    inverse = osim.ForceVelocityInverseCurve(0.125, 0.25, 5.0, 0.075, 0.15, 1.4, 0.6, 0.9)
    np.testing.assert_allclose(ours["fv_inv"], _theirs(inverse, F_V)[0], atol=1e-11)
    act = m.getActivationModel()
    u, a = [1.0, 0.0, 0.5, 0.005, 0.3], [0.2, 0.2, 0.7, 0.0, 0.3]
    np.testing.assert_allclose(
        ours["rate"], [act.calcDerivative(ai, ui) for ui, ai in zip(u, a, strict=True)], rtol=1e-13
    )


def test_interface(computed):
    for key in ("damped", "classic"):
        out = {k: np.asarray(v) for k, v in computed[key].items()}
        np.testing.assert_allclose(out["A"], 1200.0 * 0.7 * out["fal"], rtol=1e-12)
        np.testing.assert_allclose(out["P"], 1200.0 * out["fpe"], rtol=1e-12)
        beta = 0.1 if key == "damped" else 0.0
        np.testing.assert_allclose(out["c"], 1200.0 * beta / (8.0 * 0.08), rtol=1e-14)
        np.testing.assert_allclose(out["fv_mult"], out["fv"], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(out["fv_slope"], out["fv_slope_fd"], rtol=1e-6, atol=1e-6)
        # The undamped velocity inverts f_V (the damped model: its exact inverse).
        np.testing.assert_allclose(out["fv_of_v_undamped"], F_V, atol=1e-12)
        np.testing.assert_allclose(out["z0"], [0.05])
        l_min = max(0.4441 * 0.08, 0.08 * math.sin(0.3) / 0.995)  # sin(acos(0.1)) = 0.995
        np.testing.assert_allclose(out["clamped_l"], [l_min, 0.05, 0.1], rtol=1e-12)
        np.testing.assert_array_equal(out["clamped_v"], [0.0, 0.1, -0.1])
    f_v_zero = np.asarray(computed["damped"]["fv"])[np.argmin(np.abs(V_NORM))]
    assert f_v_zero == pytest.approx(1.0, abs=1e-14)
    # Damped: f_V is flat beyond +-v_max, so no undamped velocity outside (0, 1.4); the
    # classic model's inverse curve is defined everywhere (lines beyond).
    assert np.all(np.isnan(np.asarray(computed["damped"]["v_outside"])))
    assert np.all(np.isfinite(np.asarray(computed["classic"]["v_outside"])))


def test_tendon(computed, osim):
    force, stiffness, fd = (np.asarray(a) for a in computed["tendon"])
    curve = osim.TendonForceLengthCurve(0.05)
    lt = np.linspace(0.9, 1.1, 21)
    ty, tdy = _theirs(curve, lt)
    np.testing.assert_allclose(force, 1200.0 * ty, atol=1e-8)
    np.testing.assert_allclose(stiffness, 1200.0 * tdy / 0.25, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(stiffness, fd, rtol=1e-5, atol=1e-2)
    assert isinstance(TENDON.curve(), BezierCurve)


def test_defaults_are_opensims(osim):
    """Every field default equals OpenSim 4.6's property default (curves included)."""
    from tendax.mtu import OSIM_MUSCLES

    m = osim.Millard2012EquilibriumMuscle()
    table = OSIM_MUSCLES["Millard2012EquilibriumMuscle"]
    for part, cls in (("muscle", MillardParams), ("tendon", MillardTendon)):
        d = cls()
        for prop, field in table[part].items():
            obj = m
            for name in prop.split("/")[:-1]:
                obj = getattr(m, f"get_{name}")()
            prop_ = obj.getPropertyByName(prop.split("/")[-1])
            text = prop_.toString()
            ours = getattr(d, field)
            if prop_.size() == 0:  # an empty optional property
                assert ours is None, prop
            else:
                assert float(ours) == pytest.approx(float(text), rel=1e-6), prop


# The bad values below lie outside the typical ranges too; the ValueError is the point.
@pytest.mark.filterwarnings("ignore::tendax.UnitWarning")
def test_bad_parameters():
    cases = [
        (dict(l_opt=-0.1), r"MillardParams.l_opt must be finite and > 0 m"),
        (dict(l_opt=0.0), r"MillardParams.l_opt must be finite and > 0 m"),
        (dict(F_max=float("nan")), r"MillardParams.F_max"),
        (dict(fal_transition_length=1.0), r"fal_min_length < fal_transition_length < 1"),
        (dict(fal_max_length=0.9), r"max_norm_active_fiber_length"),
        (dict(fal_shallow_slope=5.0), r"fal_shallow_slope \(shallow_ascending_slope\)"),
        (dict(fv_ecc_force_max=1.0), r"fv_ecc_force_max"),
        (dict(fv_iso_slope=0.5), r"fv_iso_slope"),
        (dict(fv_con_slope_near_vmax=1.0), r"fv_con_slope_near_vmax"),
        (dict(fv_ecc_slope_near_vmax=0.5), r"fv_ecc_slope_near_vmax"),
        (dict(fpe_strain_at_one=0.0), r"fpe_strain_at_one"),
        (dict(fpe_stiffness_one=3.0), r"all set or all None"),
        (
            dict(fpe_stiffness_low=0.2, fpe_stiffness_one=1.0, fpe_curviness=0.5),
            r"fpe_stiffness_one \(stiffness_at_one_norm_force\) must be > ",
        ),
        (dict(alpha_opt=1.6), r"alpha_opt"),
        (dict(a_min=1.0), r"a_min"),
        (dict(beta=0.0, a_min=0.001), r"a_min \(minimum_activation\) must be >= 0.01"),
    ]
    for kwargs, match in cases:
        with pytest.raises(ValueError, match=match):
            MillardParams(**kwargs).check()
    with pytest.raises(ValueError, match=r"MillardTendon.l_s must be finite and > 0 m"):
        MillardTendon(l_s=-0.2).check()
    with pytest.raises(ValueError, match="all set or all None"):
        MillardTendon(k_one=30.0).check()
    with pytest.raises(ValueError, match=r"k_one must be > 1/eps0"):
        MillardTendon(k_one=10.0, f_toe=0.5, curviness=0.5).check()
    # The defaults and a fully set optional curve are fine.
    MuscleTendonUnit(MillardParams(), MillardTendon()).check()
    MillardTendon(k_one=30.0, f_toe=0.5, curviness=0.5).check()
