"""tendax against OpenSim 4.6 itself: one `Millard2012EquilibriumMuscle` on a slider.

The rig of `test_opensim_crosscheck.py`: ground -> muscle -> a body on a slider joint whose
coordinate is prescribed (`l_MT(t) = 0.3 m + speed t`), excitation 1 from a
`PrescribedController`, the muscle equilibrated at t = 0 (`equilibrateMuscles`), integrated
by `opensim.Manager` (accuracy 1e-9). tendax: the same muscle read back from the `.osim`
file OpenSim wrote (`tendax.mtu.from_osim`), the same `Isokinetic` path,
`simulate_contraction` at rtol 1e-10. Fixed end (speed 0), isokinetic stretch (+0.1 m/s)
and shortening (-0.1 m/s), 0.3 s each, one batched solve; for the damped model (OpenSim's
default `fiber_damping = 0.1`) and the classic undamped one (`fiber_damping = 0`), which
reuse one compiled program.

As for Thelen's muscle, OpenSim starts a moving MTU from a heuristic split of the MTU
velocity between fiber and tendon (by their stiffnesses, `estimateMuscleFiberState`),
tendax from a still tendon; they differ by up to 4e-4 m of fiber length at ±0.1 m/s
(measured), so OpenSim's fiber length is set to tendax's initial one and both integrate
the same initial state.
"""

import numpy as np
import pytest
from helpers import opensim_prescribed_rig, opensim_record

osim = pytest.importorskip("opensim")
osim.Logger.setLevelString("Warn")  # not one info block per integrate() call
osim.Logger.removeFileSink()  # no opensim.log in the working directory

from tendax.mtu import Isokinetic, MillardTendon, from_osim, simulate_contraction  # noqa: E402
from tendax.muscle import MillardParams  # noqa: E402

T1 = 0.3
TS = np.linspace(0.0, T1, 16)
SPEEDS = np.array([0.0, 0.1, -0.1])
L_MT0 = 0.3
ALPHA, A_0 = 0.2, 0.02
LABELS = [(0, "fixed end"), (1, "stretch"), (2, "shortening")]


def _model(speed, damping, excitation=1.0, setup=None):
    m = osim.Millard2012EquilibriumMuscle()
    m.setName("m")
    m.set_pennation_angle_at_optimal(ALPHA)
    m.set_default_activation(A_0)
    m.set_fiber_damping(damping)
    if setup is not None:
        setup(m)
    model = opensim_prescribed_rig(osim, m, osim.LinearFunction(float(speed), L_MT0),
                                   excitation=excitation)
    return model, m

def _simulate(speed, damping, fiber_length, excitation=1.0):
    model, m = _model(speed, damping, excitation)
    return opensim_record(osim, model, m, fiber_length, TS, lambda s: (
        m.getTendonForce(s), m.getFiberLength(s), m.getFiberVelocity(s),
        m.getActivation(s), m.getLength(s)))[1]


def _runs(tmp_path_factory, damping, excitation=1.0):
    path = tmp_path_factory.mktemp("osim") / "millard.osim"
    _model(0.0, damping)[0].printToXML(str(path))
    unit = from_osim(path, "m")
    assert isinstance(unit.muscle, MillardParams) and isinstance(unit.tendon, MillardTendon)
    assert float(unit.muscle.alpha_opt) == ALPHA and float(unit.muscle.a_0) == A_0
    assert float(unit.muscle.beta) == damping
    ours = simulate_contraction(
        unit,
        Isokinetic(length=L_MT0, speed=SPEEDS, t_start=0.0, duration=T1),
        t1=T1,
        ts=TS,
        excitation=excitation,
        rtol=1e-10,
        atol=1e-12,
    )
    theirs = [
        _simulate(s, damping, ours.fiber_length[i, 0], excitation) for i, s in enumerate(SPEEDS)
    ]
    return ours, theirs


@pytest.fixture(scope="module")
def damped_runs(tmp_path_factory):
    return _runs(tmp_path_factory, 0.1)


@pytest.fixture(scope="module")
def classic_runs(tmp_path_factory):
    return _runs(tmp_path_factory, 0.0)


def _compare(
    ours,
    theirs,
    i,
    label,
    tol_force,
    tol_length,
    tol_velocity,
    tol_activation,
    force_scale=None,
    velocity_scale=None,
):
    force, l_f, v_f, a, l_mt = theirs[i]
    np.testing.assert_allclose(ours.mtu_length[i], l_mt, rtol=1e-12, err_msg=label)
    scale = np.max(force) if force_scale is None else force_scale
    err_f = np.max(np.abs(ours.tendon_force[i] - force)) / scale
    assert err_f < tol_force, f"{label}: tendon force off by {err_f:.2e} of {scale:.3g} N"
    np.testing.assert_allclose(ours.fiber_length[i], l_f, rtol=tol_length, err_msg=label)
    v_scale = np.max(np.abs(v_f)) if velocity_scale is None else velocity_scale
    err_v = np.max(np.abs(ours.fiber_velocity[i] - v_f)) / v_scale
    assert err_v < tol_velocity, f"{label}: fiber velocity off by {err_v:.2e} of its largest"
    np.testing.assert_allclose(ours.activation[i], a, rtol=0, atol=tol_activation, err_msg=label)


@pytest.mark.parametrize("i,label", LABELS)
def test_damped_against_opensim(damped_runs, i, label):
    # The same equations, so what is left is integration error: measured tendon force
    # 2.0-5.8e-8 of the peak, fiber length 1.4-4.4e-9 relative, fiber velocity
    # 2.9e-8-6.5e-7 of its largest value, activation 4-7e-9 (far inside the asked 1e-5
    # of the peak force). Asserted with >= 10x margin.
    _compare(
        *damped_runs,
        i,
        label,
        tol_force=1e-6,
        tol_length=1e-7,
        tol_velocity=1e-5,
        tol_activation=1e-7,
    )


@pytest.mark.parametrize("i,label", LABELS)
def test_classic_against_opensim(classic_runs, i, label):
    # The undamped model, fiber velocity from OpenSim's ForceVelocityInverseCurve:
    # measured tendon force 2.0-5.9e-8 of the peak, fiber length 1.4-3.9e-9 relative,
    # velocity 3.0e-8-6.8e-7 of its largest value, activation 5-8e-9.
    _compare(
        *classic_runs,
        i,
        label,
        tol_force=1e-6,
        tol_length=1e-7,
        tol_velocity=1e-5,
        tol_activation=1e-7,
    )


def test_passive_stretch_against_opensim(tmp_path_factory):
    # Zero excitation (the damped model; the compiled program of `damped_runs`). OpenSim
    # clamps the activation at minimum_activation and reports it clamped, as tendax does
    # (both let the state itself fall below it: OpenSim does not clamp the excitation).
    # The forces are small (peak 3-130 N), so they are compared on F_max = 1000 N and the
    # velocities on v_max l_opt = 1 m/s: measured tendon force 1.8-5.8e-8 F_max (the
    # integrators' 1e-8 relative error on the fiber length times the tendon stiffness),
    # fiber length 6e-9-1.3e-8 relative, activation 1e-10.
    ours, theirs = _runs(tmp_path_factory, 0.1, excitation=0.0)
    assert np.min(ours.activation) >= 0.01 - 1e-12
    for i, label in LABELS:
        _compare(
            ours,
            theirs,
            i,
            f"passive, {label}",
            tol_force=5e-7,
            tol_length=1e-7,
            tol_velocity=1e-5,
            tol_activation=1e-7,
            force_scale=1000.0,
            velocity_scale=1.0,
        )


def test_from_osim_reads_every_curve_property(tmp_path):
    """A muscle with every curve property changed, written by OpenSim itself."""

    def setup(m):
        m.set_max_isometric_force(2500.0)
        m.set_optimal_fiber_length(0.087)
        m.set_tendon_slack_length(0.136)
        m.set_max_contraction_velocity(8.0)
        m.set_activation_time_constant(0.012)
        m.set_deactivation_time_constant(0.05)
        m.set_minimum_activation(0.02)
        m.setMinControl(0.02)  # OpenSim: min_control >= minimum_activation
        m.set_maximum_pennation_angle(1.3)
        m.upd_ActiveForceLengthCurve().setActiveFiberLengths(0.5, 0.7, 1.7, 0.6)
        fv = m.upd_ForceVelocityCurve()
        fv.setCurveShape(0.0, 0.2, 4.5, 0.0, 0.12, 1.5)
        fv.setConcentricCurviness(0.5)
        fv.setEccentricCurviness(0.8)
        m.upd_FiberForceLengthCurve().setCurveStrains(0.05, 0.65)
        m.upd_FiberForceLengthCurve().setOptionalProperties(0.25, 3.5, 0.6)
        m.upd_TendonForceLengthCurve().setStrainAtOneNormForce(0.06)
        m.upd_TendonForceLengthCurve().setOptionalProperties(30.0, 0.6, 0.4)

    model, m = _model(0.0, 0.1, setup=setup)
    path = tmp_path / "curves.osim"
    model.printToXML(str(path))
    unit = from_osim(path, "m")
    mu, t = unit.muscle, unit.tendon
    fal, fv = m.get_ActiveForceLengthCurve(), m.get_ForceVelocityCurve()
    fpe, fse = m.get_FiberForceLengthCurve(), m.get_TendonForceLengthCurve()
    got = [
        mu.F_max,
        mu.l_opt,
        t.l_s,
        mu.v_max,
        mu.tau_a,
        mu.tau_d,
        mu.a_min,
        mu.alpha_max,
        mu.fal_min_length,
        mu.fal_transition_length,
        mu.fal_max_length,
        mu.fal_shallow_slope,
        mu.fal_min_value,
        mu.fv_con_slope_near_vmax,
        mu.fv_iso_slope,
        mu.fv_ecc_slope_near_vmax,
        mu.fv_ecc_force_max,
        mu.fv_con_curviness,
        mu.fv_ecc_curviness,
        mu.fpe_strain_at_zero,
        mu.fpe_strain_at_one,
        mu.fpe_stiffness_low,
        mu.fpe_stiffness_one,
        mu.fpe_curviness,
        t.eps0,
        t.k_one,
        t.f_toe,
        t.curviness,
    ]
    want = [
        m.get_max_isometric_force(),
        m.get_optimal_fiber_length(),
        m.get_tendon_slack_length(),
        m.get_max_contraction_velocity(),
        m.get_activation_time_constant(),
        m.get_deactivation_time_constant(),
        m.get_minimum_activation(),
        m.get_maximum_pennation_angle(),
        fal.get_min_norm_active_fiber_length(),
        fal.get_transition_norm_fiber_length(),
        fal.get_max_norm_active_fiber_length(),
        fal.get_shallow_ascending_slope(),
        fal.get_minimum_value(),
        fv.get_concentric_slope_near_vmax(),
        fv.get_isometric_slope(),
        fv.get_eccentric_slope_near_vmax(),
        fv.get_max_eccentric_velocity_force_multiplier(),
        fv.get_concentric_curviness(),
        fv.get_eccentric_curviness(),
        fpe.get_strain_at_zero_force(),
        fpe.get_strain_at_one_norm_force(),
        fpe.get_stiffness_at_low_force(),
        fpe.get_stiffness_at_one_norm_force(),
        fpe.get_curviness(),
        fse.get_strain_at_one_norm_force(),
        fse.get_stiffness_at_one_norm_force(),
        fse.get_norm_force_at_toe_end(),
        fse.get_curviness(),
    ]
    np.testing.assert_allclose(np.array(got, dtype=float), want, rtol=1e-15)
    unit.check()


def test_rigid_tendon_is_refused(tmp_path):
    model, _ = _model(0.0, 0.1, setup=lambda m: m.set_ignore_tendon_compliance(True))
    path = tmp_path / "rigid.osim"
    model.printToXML(str(path))
    with pytest.raises(ValueError, match="ignore_tendon_compliance = true"):
        from_osim(path, "m")
