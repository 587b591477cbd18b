"""tendax against OpenSim 4.6 on a whole gait model: gait10dof18musc's 18 Millard muscles.

`tendax.examples.path("gait10dof18musc.osim")` is opensim-core's
`gait10dof18musc_subject01.osim` (Apache-2.0; source and commit in its header, notice in
`tendax/examples/LICENSE-opensim-models.txt`): 18 `Millard2012EquilibriumMuscle`s, nine per
leg. `tests/data/gait10dof18musc_walk_q.sto` is its walking motion over opensim-core's
CMC window (t = 0.6-0.9 s, 31 rows, degrees; made by
`tests/data/make_gait10dof18musc_walk.py`). OpenSim poses the model at each row (all ten
coordinates) and records every muscle's MTU length (`getLength` after
`realizePosition`): the l_MT(t) of the model's geometry along real walking, t shifted
to start at 0.

tendax: `from_osim` reads the 18 muscles as one batch, `SplineLength` pairs each with
its own length record (natural cubic spline through the 31 samples) and
`Samples(hold="spline")` with its own excitation record (a phase-shifted
0.15 + 0.7 sin^2 at the same times, one per muscle), and one `simulate_contraction` at
rtol 1e-10 runs all 18 over the first 0.2 s of the window.

OpenSim reference: every muscle alone on the slider rig of
`tests/helpers.py::opensim_prescribed_rig`, a fresh `Millard2012EquilibriumMuscle` with
every property copied from the model's muscle (path aside), the coordinate a degree-3
`GCVSpline` through the same samples (the natural cubic spline, as `SplineLength`), the
excitation a `PrescribedController` of a `GCVSpline` through the same excitation
samples, `equilibrateMuscles`, `opensim.Manager` at accuracy 1e-9.
The MTUs move at t = 0 (walking), and OpenSim's equilibrium initialisation splits that
speed between fiber and tendon by a heuristic, tendax's does not (see
`test_opensim_millard.py`): the initial fiber lengths differ by 8e-5 to 4.4e-3 relative
(measured; asserted < 1e-2), so OpenSim's fiber length is set to tendax's initial one
and both integrate one initial state.

Measured, all 18 muscles, all integration error: tendon force 3.0e-9 to 1.6e-7 of each
muscle's peak force (peaks 461-4606 N), fiber length 7.9e-11 to 1.3e-8 relative,
activation 1.0e-9 to 1.2e-8 (with constant excitations 0.2-1.0 instead: force up to
3.4e-7, fiber length 2.1e-8). Asserted < 1e-6, < 2e-7 and < 1e-7 (>= 6x margin). Cost:
one compiled tendax solve of 18 muscles and 18 OpenSim runs of ~0.2 s each; 60 s for the
file on 2 cores at load 9 (shared by 5 agents) with the compiled program in tendax's
persistent cache, 4-5 min without; nearly all of it tendax's trace and compile.
"""

from pathlib import Path

import numpy as np
import pytest
from helpers import opensim_prescribed_rig, opensim_record

from tendax.examples import path as example_path
from tendax.mtu import OsimMuscles, Samples, SplineLength, from_osim, read_sto, simulate_contraction

try:
    import opensim as osim
except ImportError:  # the file's reading is tested without it
    osim = None
else:
    osim.Logger.setLevelString("Error")  # not the missing-mesh warnings, one per bone
    osim.Logger.removeFileSink()  # no opensim.log in the working directory
needs_opensim = pytest.mark.skipif(osim is None, reason="needs OpenSim 4.6 (pip opensim)")

MODEL = example_path("gait10dof18musc.osim")
MOTION = Path(__file__).parent / "data" / "gait10dof18musc_walk_q.sto"
NAMES = ("hamstrings_r", "bifemsh_r", "glut_max_r", "iliopsoas_r", "rect_fem_r", "vasti_r",
         "gastroc_r", "soleus_r", "tib_ant_r", "hamstrings_l", "bifemsh_l", "glut_max_l",
         "iliopsoas_l", "rect_fem_l", "vasti_l", "gastroc_l", "soleus_l", "tib_ant_l")


def _excitations(times):
    """One smooth excitation record per muscle, 0.15-0.85, phase-shifted (file order)."""
    phase = np.arange(len(NAMES))[:, None] / len(NAMES)
    return 0.15 + 0.7 * np.sin(np.pi * (times[None, :] / 0.3 + phase)) ** 2


def test_from_osim_reads_the_whole_model():
    muscles = from_osim(MODEL)
    assert isinstance(muscles, OsimMuscles)
    assert muscles.names == NAMES and muscles.muscle_class == "Millard2012EquilibriumMuscle"
    unit = muscles.unit.check()
    assert unit.muscle.F_max.shape == (18,)
    soleus = muscles.member("soleus_r")  # values from the file
    assert float(soleus.muscle.F_max) == 5137.0
    assert float(soleus.muscle.l_opt) == 0.050288844245806
    assert float(soleus.tendon.l_s) == 0.25144422122903
    assert float(soleus.muscle.alpha_opt) == 0.43633231
    assert float(soleus.muscle.fal_min_value) == 0.0  # set in the file (default 0.1)
    assert float(soleus.muscle.beta) == 0.1  # not in the file: OpenSim's default


TS = np.linspace(0.0, 0.2, 11)


def _walk_lengths():
    """`(OpenSim model, times (31,), lengths (18, 31))`: every muscle's MTU length along
    the walking rows."""
    model = osim.Model(str(MODEL))
    state = model.initSystem()
    table = read_sto(MOTION)
    coords = model.getCoordinateSet()
    muscles = model.getMuscles()
    out = np.empty((muscles.getSize(), table.time.size))
    for k in range(table.time.size):
        for j, label in enumerate(table.labels):
            c = coords.get(label)
            q = float(table.data[k, j])
            if c.getMotionType() == 1:  # rotational: the file is in degrees
                q = np.deg2rad(q)
            c.setValue(state, q, False)
        model.realizePosition(state)
        for i in range(muscles.getSize()):
            out[i, k] = muscles.get(i).getLength(state)
    return model, np.asarray(table.time) - table.time[0], out


def _spline(times, values):
    spline = osim.GCVSpline()  # degree 3, no smoothing: the natural cubic spline
    spline.setDegree(3)
    for t, value in zip(times, values, strict=True):
        spline.addPoint(float(t), float(value))
    return spline


def _rig(source, times, lengths, excitation):
    spline = _spline(times, lengths)
    m = osim.Millard2012EquilibriumMuscle()
    for i in range(source.getNumProperties()):
        name = source.getPropertyByIndex(i).getName()
        if name not in ("components", "path", "GeometryPath"):
            m.updPropertyByName(name).assign(source.getPropertyByName(name))
    m.setName("m")
    model = opensim_prescribed_rig(osim, m, spline, excitation=_spline(times, excitation),
                                   default=lengths[0])
    return model, m


def _simulate(source, times, lengths, excitation, fiber_length):
    model, m = _rig(source, times, lengths, excitation)
    return opensim_record(osim, model, m, fiber_length, TS, lambda s: (
        m.getTendonForce(s), m.getFiberLength(s), m.getActivation(s), m.getLength(s)))


@pytest.fixture(scope="module")
def runs():
    model, times, lengths = _walk_lengths()
    muscles = from_osim(MODEL)
    ours = simulate_contraction(
        muscles.unit, SplineLength(times, lengths), t1=float(TS[-1]), ts=TS,
        excitation=Samples(times, _excitations(times), hold="spline"),
        rtol=1e-10, atol=1e-12)
    theirs = []
    for i in range(len(NAMES)):
        source = osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(i))
        theirs.append(_simulate(source, times, lengths[i], _excitations(times)[i],
                                ours.fiber_length[i, 0]))
    return times, lengths, ours, theirs


@needs_opensim
def test_walking_moves_every_muscle(runs):
    _, lengths, ours, _ = runs
    swing = np.ptp(lengths, axis=1)
    # each MTU moves by mm to cm over the window, none by more than 6 cm
    assert np.all((swing > 0.005) & (swing < 0.06)), dict(zip(NAMES, swing, strict=True))
    np.testing.assert_allclose(ours.mtu_length[:, 0], lengths[:, 0], rtol=1e-12)


@needs_opensim
def test_every_muscle_is_plausible(runs):
    # all 18 from one batched solve: finite, pulling, below the eccentric force limit
    _, _, ours, _ = runs
    F_max = from_osim(MODEL).unit.muscle.F_max
    force = np.asarray(ours.tendon_force)
    assert np.all(np.isfinite(force)) and np.all(force > 0)
    assert np.all(force.max(axis=1) < 1.4 * np.asarray(F_max))
    assert np.all(np.asarray(ours.num_steps) > 0)  # (a failed member would have raised)


@needs_opensim
@pytest.mark.parametrize("name", NAMES)
def test_gait_muscle_against_opensim(runs, name):
    _, lengths, ours, theirs = runs
    i = NAMES.index(name)
    l_f0, (force, l_f, a, l_mt) = theirs[i]
    np.testing.assert_allclose(ours.mtu_length[i], l_mt, rtol=1e-9, err_msg=name)
    err0 = abs(l_f0 - ours.fiber_length[i, 0]) / l_f0
    peak = np.max(force)
    err_f = np.max(np.abs(ours.tendon_force[i] - force)) / peak
    err_l = np.max(np.abs(ours.fiber_length[i] - l_f) / l_f)
    err_a = np.max(np.abs(ours.activation[i] - a))
    print(f"{name}: peak {peak:.1f} N, initial fiber {err0:.1e}, force {err_f:.2e}, "
          f"fiber length {err_l:.2e}, activation {err_a:.1e}")
    assert err0 < 1e-2, f"{name}: initial fiber lengths differ by {err0:.2e}"
    assert err_f < 1e-6, f"{name}: tendon force off by {err_f:.2e} of the peak"
    assert err_l < 2e-7, f"{name}: fiber length off by {err_l:.2e} relative"
    assert err_a < 1e-7, f"{name}: activation off by {err_a:.2e}"
