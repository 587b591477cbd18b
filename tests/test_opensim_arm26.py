"""tendax against OpenSim 4.6 on a real model: arm26's six `Thelen2003Muscle`.

`tests/data/arm26.osim` is opensim-core's `Applications/Forward/tests/resources/arm26.osim`
(Apache-2.0; source and commit in its header comment). OpenSim moves arm26's elbow
(`r_elbow_flex`) from 0.5 to 1.5 rad along a cosine ramp in 0.3 s (velocity 0 at both
ends), shoulder fixed, and records each muscle's MTU length (`getLength` after
`realizePosition`, wrapping included) at 101 times: the l_MT(t) of arm26's geometry.

tendax: `from_osim` reads the six muscles as one batch, `SplineLength` pairs each with its
own record (natural cubic spline through the 101 samples), and one `simulate_contraction`
at rtol 1e-10 runs all six at excitation 1.

OpenSim reference: each muscle alone on the slider rig of `test_opensim_crosscheck.py`
(ground -> muscle -> a body on a slider, MTU length = the slider coordinate), a fresh
`Thelen2003Muscle` with every property copied from arm26's muscle (path aside), the
coordinate prescribed by a degree-3 `GCVSpline` (no smoothing: the natural cubic spline,
as `SplineLength`) through the same samples, excitation 1
from a `PrescribedController`, `equilibrateMuscles`, `opensim.Manager` at accuracy 1e-9.
The elbow starts at rest, but the natural spline's end condition (zero curvature, not
zero slope) leaves the MTU moving at ~1 % of its peak speed at t = 0 (0.6-1.2 mm/s,
measured), which OpenSim's Thelen splits heuristically between fiber and tendon (see
`test_opensim_crosscheck.py`), tendax not: the initial fiber lengths differ by 0.3-4.3e-6
relative (measured, asserted < 2e-5), so OpenSim's is set to tendax's and both integrate
one initial state.

Measured (TRIlong, TRIlat, TRImed, BIClong, BICshort, BRA), all integration error:
tendon force 6.7, 4.6, 6.2, 2.0, 5.3, 3.5e-7 of each muscle's peak force; fiber length
1.7, 1.4, 1.7, 0.74, 1.2, 0.47e-8 relative. Asserted < 1e-5 and < 1e-6 (>= 15x margin;
the asked 1e-4 and 1e-5 are looser). One compiled tendax solve of the six, six short
OpenSim runs: ~12 s for the file on 2 cores, most of it tendax's compile.
"""

import numpy as np
import pytest
from helpers import opensim_prescribed_rig, opensim_record

osim = pytest.importorskip("opensim")
osim.Logger.setLevelString("Warn")  # not one info block per integrate() call
osim.Logger.removeFileSink()  # no opensim.log in the working directory

from pathlib import Path  # noqa: E402

from tendax.mtu import SplineLength, from_osim, simulate_contraction  # noqa: E402

ARM26 = Path(__file__).parent / "data" / "arm26.osim"
T1 = 0.3
TIMES = np.linspace(0.0, T1, 101)
Q0, Q1 = 0.5, 1.5  # elbow flexion, rad


def _elbow(t):
    return Q0 + (Q1 - Q0) * 0.5 * (1.0 - np.cos(np.pi * t / T1))


def _arm26_lengths():
    """Each muscle's MTU length along the elbow motion, in arm26's muscle order."""
    model = osim.Model(str(ARM26))
    state = model.initSystem()
    elbow = model.getCoordinateSet().get("r_elbow_flex")
    muscles = model.getMuscles()
    names = [muscles.get(i).getName() for i in range(muscles.getSize())]
    out = np.empty((len(names), TIMES.size))
    for k, t in enumerate(TIMES):
        elbow.setValue(state, float(_elbow(t)), False)
        model.realizePosition(state)
        for i in range(len(names)):
            out[i, k] = muscles.get(i).getLength(state)
    return model, names, out


def _rig(source, lengths):
    """One arm26 muscle (all properties but its path) on a slider following `lengths`."""
    spline = osim.GCVSpline()  # degree 3, no smoothing: the natural cubic spline
    spline.setDegree(3)
    for t, length in zip(TIMES, lengths, strict=True):
        spline.addPoint(float(t), float(length))
    m = osim.Thelen2003Muscle()
    for i in range(source.getNumProperties()):
        name = source.getPropertyByIndex(i).getName()
        if name not in ("components", "path"):
            m.updPropertyByName(name).assign(source.getPropertyByName(name))
    m.setName("m")
    return opensim_prescribed_rig(osim, m, spline, default=lengths[0]), m


def _simulate(source, lengths, fiber_length):
    model, m = _rig(source, lengths)
    return opensim_record(osim, model, m, fiber_length, TIMES, lambda s: (
        m.getTendonForce(s), m.getFiberLength(s), m.getLength(s)))


@pytest.fixture(scope="module")
def runs():
    model, names, lengths = _arm26_lengths()
    muscles = from_osim(ARM26)
    assert tuple(muscles.names) == tuple(names)
    ours = simulate_contraction(
        muscles.unit, SplineLength(TIMES, lengths), t1=T1, ts=TIMES, excitation=1.0,
        rtol=1e-10, atol=1e-12)
    theirs = []
    for i in range(len(names)):
        source = osim.Thelen2003Muscle.safeDownCast(model.getMuscles().get(i))
        theirs.append(_simulate(source, lengths[i], ours.fiber_length[i, 0]))
    return names, lengths, ours, theirs


def test_elbow_motion_moves_every_muscle(runs):
    names, lengths, _, _ = runs
    # flexion lengthens the triceps and shortens the flexors, by cm
    change = lengths[:, -1] - lengths[:, 0]
    report = dict(zip(names, change, strict=True))
    assert np.all(change[:3] > 0.005) and np.all(change[3:] < -0.005), report


@pytest.mark.parametrize("i", range(6))
def test_arm26_muscle_against_opensim(runs, i):
    names, lengths, ours, theirs = runs
    l_f0, (force, l_f, l_mt) = theirs[i]
    label = names[i]
    np.testing.assert_allclose(l_mt, lengths[i], rtol=1e-9, err_msg=label)
    np.testing.assert_allclose(ours.mtu_length[i], lengths[i], rtol=1e-12, err_msg=label)
    err0 = abs(l_f0 - ours.fiber_length[i, 0]) / l_f0
    peak = np.max(force)
    err_f = np.max(np.abs(ours.tendon_force[i] - force)) / peak
    err_l = np.max(np.abs(ours.fiber_length[i] - l_f) / l_f)
    assert err0 < 2e-5, f"{label}: initial fiber lengths differ by {err0:.2e}"
    assert err_f < 1e-5, f"{label}: tendon force off by {err_f:.2e} of the peak"
    assert err_l < 1e-6, f"{label}: fiber length off by {err_l:.2e} relative"
