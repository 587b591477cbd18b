"""tendax against OpenSim 4.6 itself: one DeGroote–Fregly or Thelen muscle on a slider.

OpenSim model: ground -> `DeGrooteFregly2016Muscle` (or `Thelen2003Muscle`) -> a body
on a slider joint whose coordinate is prescribed (`l_MT(t) = 0.3 m + speed t`), excitation 1 from a
`PrescribedController`, muscles equilibrated at t = 0 (`equilibrateMuscles`), integrated
by `opensim.Manager` (Runge–Kutta–Merson, accuracy 1e-9). tendax: the same muscle read
back from the `.osim` file OpenSim wrote (`tendax.mtu.from_osim`), the same
`Isokinetic` path, `simulate_contraction` at rtol 1e-10. Fixed end (speed 0),
isokinetic stretch (+0.1 m/s) and shortening (-0.1 m/s), 0.3 s each, one batched solve.

OpenSim 4.6 keeps the activation time constants in function statics (the first
DeGroote muscle of a process fixes them for all: measured), so the model uses the
default constants, like every other OpenSim check of this suite.

Thelen: OpenSim's `Thelen2003Muscle` starts a moving MTU from a heuristic split of
the MTU velocity between fiber and tendon (by their stiffnesses), tendax from a still
tendon (as DeGroote's); they differ by 1.6e-5 of the fiber length at ±0.1 m/s
(measured), so OpenSim's fiber length is set to tendax's initial one and the two
integrate the same initial state.
"""

import numpy as np
import pytest
from helpers import opensim_prescribed_rig, opensim_record

osim = pytest.importorskip("opensim")
osim.Logger.setLevelString("Warn")  # not one info block per integrate() call
osim.Logger.removeFileSink()  # no opensim.log in the working directory

from tendax.mtu import Isokinetic, from_osim, simulate_contraction  # noqa: E402
from tendax.muscle import ThelenParams  # noqa: E402

T1 = 0.3
TS = np.linspace(0.0, T1, 16)
SPEEDS = np.array([0.0, 0.1, -0.1])
L_MT0 = 0.3
ALPHA, A_0 = 0.2, 0.02


def _model(speed, cls="DeGrooteFregly2016Muscle", excitation=1.0):
    m = getattr(osim, cls)()
    m.setName("m")
    m.set_pennation_angle_at_optimal(ALPHA)
    m.set_default_activation(A_0)
    model = opensim_prescribed_rig(osim, m, osim.LinearFunction(float(speed), L_MT0),
                                   excitation=excitation)
    return model, m

def _simulate(speed, cls="DeGrooteFregly2016Muscle", fiber_length=None, excitation=1.0,
              ts=TS):
    model, m = _model(speed, cls, excitation)
    return opensim_record(osim, model, m, fiber_length, ts, lambda state: (
        m.getTendonForce(state), m.getFiberLength(state), m.getFiberVelocity(state),
        m.getActivation(state), m.getLength(state),
        m.getStateVariableValue(state, "activation")))[1]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    path = tmp_path_factory.mktemp("osim") / "one_muscle.osim"
    _model(0.0)[0].printToXML(str(path))
    unit = from_osim(path, "m")
    assert float(unit.muscle.alpha_opt) == ALPHA and float(unit.muscle.a_0) == A_0
    ours = simulate_contraction(
        unit, Isokinetic(length=L_MT0, speed=SPEEDS, t_start=0.0, duration=T1), t1=T1,
        ts=TS, excitation=1.0, rtol=1e-10, atol=1e-12)
    theirs = [_simulate(s) for s in SPEEDS]
    return ours, theirs


@pytest.fixture(scope="module")
def thelen_runs(tmp_path_factory):
    path = tmp_path_factory.mktemp("osim") / "thelen.osim"
    _model(0.0, "Thelen2003Muscle")[0].printToXML(str(path))
    unit = from_osim(path, "m")
    assert isinstance(unit.muscle, ThelenParams) and float(unit.muscle.alpha_opt) == ALPHA
    ours = simulate_contraction(
        unit, Isokinetic(length=L_MT0, speed=SPEEDS, t_start=0.0, duration=T1), t1=T1,
        ts=TS, excitation=1.0, rtol=1e-10, atol=1e-12)
    theirs = [_simulate(s, "Thelen2003Muscle", ours.fiber_length[i, 0])
              for i, s in enumerate(SPEEDS)]
    return ours, theirs


def _compare(ours, theirs, i, label, tol_force, tol_length, tol_velocity):
    force, l_f, v_f, a, l_mt = theirs[i][:5]
    np.testing.assert_allclose(ours.mtu_length[i], l_mt, rtol=1e-12, err_msg=label)
    peak = np.max(force)
    err_f = np.max(np.abs(ours.tendon_force[i] - force)) / peak
    assert err_f < tol_force, f"{label}: tendon force off by {err_f:.2e} of the peak"
    np.testing.assert_allclose(ours.fiber_length[i], l_f, rtol=tol_length, err_msg=label)
    v_scale = np.max(np.abs(v_f))
    err_v = np.max(np.abs(ours.fiber_velocity[i] - v_f)) / v_scale
    assert err_v < tol_velocity, f"{label}: fiber velocity off by {err_v:.2e} of its largest"
    np.testing.assert_allclose(ours.activation[i], a, rtol=0, atol=1e-6, err_msg=label)


LABELS = [(0, "fixed end"), (1, "stretch"), (2, "shortening")]


@pytest.mark.parametrize("i,label", LABELS)
def test_against_opensim(runs, i, label):
    # The same equations, so what is left is integration error, far below the asked 1 %:
    # measured 0.6-1.1e-8 of the peak force, fiber length 3-6e-10 relative, velocity
    # 1e-8-9e-8 of its largest value, activation 4-6e-9. Asserted with 100x margin.
    _compare(*runs, i, label, tol_force=1e-6, tol_length=1e-7, tol_velocity=1e-5)


@pytest.mark.parametrize("i,label", LABELS)
def test_thelen_against_opensim(thelen_runs, i, label):
    # Integration error again, larger than DeGroote's because OpenSim's error control
    # steps across the kinks of Thelen's f_V: measured tendon force 0.5-5.6e-7 of the
    # peak, fiber length 2e-9-3e-8 relative, velocity 8e-8-2.1e-6 of its largest value,
    # activation 4-7e-9. Asserted with >= 10x margin (the asked 1 % is far above).
    _compare(*thelen_runs, i, label, tol_force=1e-5, tol_length=1e-6, tol_velocity=5e-5)


def test_thelen_passive_stretch_against_opensim(tmp_path):
    # Zero excitation, stretched at 0.1 m/s: OpenSim reports the activation clamped at
    # its minimum_activation (0.01; Thelen2003Muscle's getActivation is
    # clampActivation(state)), while its state keeps falling below it, through 0 (its
    # calcDerivative clamps the activation, not the excitation: the rate stays
    # -a_min (0.5 + 1.5 a_min) / tau_d). tendax follows both: the reported activation
    # and the curves see the clamped value, the state is OpenSim's (asserted to 1e-7,
    # against a state that falls to about -0.02). Same tolerances as the active runs.
    path = tmp_path / "thelen.osim"
    _model(0.0, "Thelen2003Muscle")[0].printToXML(str(path))
    unit = from_osim(path, "m")
    ours = simulate_contraction(
        unit, Isokinetic(length=L_MT0, speed=np.array([0.1]), t_start=0.0, duration=T1),
        t1=T1, ts=TS, excitation=0.0, rtol=1e-10, atol=1e-12)
    theirs = [_simulate(0.1, "Thelen2003Muscle", ours.fiber_length[0, 0], excitation=0.0)]
    assert np.min(ours.activation) >= float(unit.muscle.a_min)
    state = theirs[0][5]
    assert float(np.min(state)) < 0.0  # OpenSim's own state dips below 0
    np.testing.assert_allclose(ours.state[0, :, 1], state, rtol=0, atol=1e-7)
    _compare(ours, theirs, 0, "passive stretch", tol_force=1e-5, tol_length=1e-6,
             tol_velocity=5e-5)


def test_degroote_passive_stretch_against_opensim(tmp_path):
    # Zero excitation, stretched at 0.1 m/s, while the activation decays from 0.02 to
    # 2e-5 (0.1 s). Both solve the explicit, undamped fiber; past ~0.14 s (activation
    # 1e-6) OpenSim's integrator slows to a halt (297 s to reach 0.15 s, measured) and
    # tendax needs a_min or fiber damping (test_muscle_passive.py).
    # Measured: force 1.4e-9 of the peak; fiber length and activation agree to 9 digits.
    path = tmp_path / "one.osim"
    _model(0.0)[0].printToXML(str(path))
    unit = from_osim(path, "m")
    ts = np.array([0.0, 0.01, 0.02, 0.05, 0.08, 0.1])
    ours = simulate_contraction(
        unit, Isokinetic(length=L_MT0, speed=np.array([0.1]), t_start=0.0, duration=T1),
        t1=0.1, ts=ts, excitation=0.0, rtol=1e-10, atol=1e-12)
    force, l_f, _, a = _simulate(0.1, excitation=0.0, ts=ts)[:4]
    assert float(np.min(a)) < 1e-4  # well into the passive regime
    assert np.max(np.abs(ours.tendon_force[0] - force)) / np.max(force) < 1e-6
    np.testing.assert_allclose(ours.fiber_length[0], l_f, rtol=1e-7)
    np.testing.assert_allclose(ours.activation[0], a, rtol=1e-6, atol=1e-12)
