"""The [M12] collagen tendon swapped into the muscles of a whole OpenSim model.

`tendax.mtu.with_collagen_tendons` puts the multiscale collagen tendon in every muscle
of gait10dof18musc (`x_o = l_s`, `A_t = F_max / sigma_t(eps0)`), and
`tendax.mtu.peak_force_gradients` gives every muscle's peak force and its derivatives
with respect to the microstructure (`V_f`, `r_a`) from one batched forward-mode solve.
Three muscles with the stiffest demands on their tendons (`vasti_r`, `gastroc_r`,
`soleus_r`) along the shipped walking lengths (OpenSim's geometry,
`tendax/examples/gait10dof18musc_walk_Length.sto`), each with its own spline excitation,
over 0.1 s. Checks:

- the scale, at the curve level: each collagen tendon is slack at `l_s` and carries
  `F_max` at `l_s (1 + eps0)` (0.049, the file's Millard tendons), to 1e-12;
- the gradients against central differences of the same compiled program (rel. step
  1e-4), to 1e-4: the differences of the adaptive solve (rtol 1e-10) are noisy at ~3e-5
  (measured for gastroc_r's `V_f`: 1.6e-5 at step 1e-4, 2.8e-5 at 1e-3, of opposite
  signs); a missed dependence (the table's, the initial equilibrium's) is O(1);
- a limit: a microstructure fitted to Millard's normalised tendon curve
  (least squares over eps in [0, 1.6 eps0] of `sigma_t(eps) / sigma_t(eps0)` against
  `f_T(1 + eps)`, 81 strains, fitting `r_a` and `r_f`, the rest [M12, Table 1]:
  `r_a = 0.0374`, `r_f = 6.89 um`; largest curve difference 1.03 % of `F_max`) makes the
  swapped model reproduce the Millard-tendon forces of the same muscles: everywhere within
  the two curves' largest difference over the strains the tendons reach (a series
  spring's force moves by at most its curve's change at a fixed length; the fiber takes
  up part of it). Measured: force gaps 9.3e-4 (vasti_r), 7.2e-3 (gastroc_r) and 7.3e-3
  (soleus_r) of `F_max`, curve gaps 1.04e-2.

Cost: two compiled programs (the Millard solve; the collagen solve with its two
tangents, reused for the forces, the limit and the 8 finite-difference solves). Measured
at load 9-12 on the shared 2 cores: 7 min for the file, 5.3 min of it the compile of the
forward-mode program (cold: its first run without host callbacks; JAX's persistent cache
can keep it), 20 s for the 4 finite-difference solves.
"""

import equinox as eqx
import jax
import numpy as np
import pytest
from helpers import assert_grad_matches_fd

import tendax
import tendax.examples
from tendax.mtu import (
    CollagenTendon,
    OsimMuscles,
    Samples,
    SplineLength,
    from_osim,
    peak_force_gradients,
    simulate_contraction,
    with_collagen_tendons,
)

NAMES = ("vasti_r", "gastroc_r", "soleus_r")
T1 = 0.1
TS = np.linspace(0.0, T1, 11)
RTOL, ATOL = 1e-10, 1e-12
FIELDS = ("V_f", "r_a")
MILLARD_FIT = dict(r_a=0.0374, r_f=6.89e-6)  # the fit of the module docstring


@pytest.fixture(scope="module")
def model():
    whole = from_osim(tendax.examples.path("gait10dof18musc.osim"))
    k = np.array([whole.index(n) for n in NAMES])
    muscles = OsimMuscles(unit=jax.tree.map(lambda x: x[k], whole.unit), names=NAMES,
                          muscle_class=whole.muscle_class)
    path = SplineLength.from_sto(tendax.examples.path("gait10dof18musc_walk_Length.sto"),
                                 NAMES)
    times = np.asarray(path.times)
    phase = np.arange(len(NAMES))[:, None] / len(NAMES)
    excitation = Samples(times, 0.15 + 0.7 * np.sin(np.pi * (times / 0.3 + phase)) ** 2,
                         hold="spline")
    return muscles, path, excitation


def _solve(muscles, path, excitation):
    return peak_force_gradients(muscles, path, FIELDS, t1=T1, ts=TS, excitation=excitation,
                                rtol=RTOL, atol=ATOL)


@pytest.fixture(scope="module")
def swapped(model):
    muscles, path, excitation = model
    collagen = with_collagen_tendons(muscles)
    return collagen, _solve(collagen, path, excitation)


def test_swap_keeps_names_and_scale(model):
    muscles, _, _ = model
    collagen = with_collagen_tendons(muscles)
    assert collagen.names == NAMES and isinstance(collagen.unit.tendon, CollagenTendon)
    p = collagen.unit.tendon.params
    l_s, eps0 = np.asarray(muscles.unit.tendon.l_s), np.asarray(muscles.unit.tendon.eps0)
    np.testing.assert_array_equal(np.asarray(p.x_o), l_s)
    assert float(p.V_f) == 0.5 and float(p.r_a) == 0.075  # the microstructure kept
    F_max = np.asarray(muscles.unit.muscle.F_max)
    for k in range(len(NAMES)):
        tendon = CollagenTendon(jax_tree_take(p, k)).prepare()
        force = float(tendon.elastic_force(l_s[k] * (1 + eps0[k]), None))
        assert abs(force - F_max[k]) <= 1e-12 * F_max[k], NAMES[k]
        assert float(tendon.elastic_force(l_s[k], None)) == 0.0


def jax_tree_take(tree, k):
    return jax.tree.map(lambda x: x[k] if np.ndim(x) else x, tree)


def test_bad_swaps_are_refused(model):
    muscles, _, _ = model
    with pytest.raises(ValueError, match="reference_strain must lie"):
        with_collagen_tendons(muscles, reference_strain=0.5)
    with pytest.raises(ValueError, match="tendon_model"):
        with_collagen_tendons(muscles, tendon_model="quadratic")
    with pytest.raises(ValueError, match="CollagenTendons"):
        peak_force_gradients(muscles, None, t1=T1)
    collagen = with_collagen_tendons(muscles)
    with pytest.raises(ValueError, match="not a microstructure field"):
        peak_force_gradients(collagen, None, ("A_t",), t1=T1)


def test_gradients_match_finite_differences(model, swapped):
    muscles, path, excitation = model
    collagen, (res, grads) = swapped
    assert all(grads[f].shape == (len(NAMES),) for f in FIELDS)
    memo = {}

    def peaks(values):
        key = tuple(sorted(values.items()))
        if key not in memo:
            unit = eqx.tree_at(lambda u: [getattr(u.tendon.params, f) for f in FIELDS],
                               collagen.unit, [values[f] for f in FIELDS])
            memo[key] = np.asarray(_solve(OsimMuscles(unit, NAMES, collagen.muscle_class),
                                          path, excitation)[0].peak_force())
        return memo[key]

    base = {f: float(getattr(collagen.unit.tendon.params, f)) for f in FIELDS}
    for k, name in enumerate(NAMES):
        assert_grad_matches_fd(lambda v, k=k: peaks(v)[k], base,
                               {f: grads[f][k] for f in FIELDS}, rel_step=1e-4, rtol=1e-4)
        # more collagen: a stiffer tendon, more force; more crimp: a softer one, less.
        assert grads["V_f"][k] > 0 > grads["r_a"][k], name


def test_millard_fitted_collagen_reproduces_millard_forces(model):
    muscles, path, excitation = model
    millard = simulate_contraction(muscles.unit, path, t1=T1, ts=TS, excitation=excitation,
                                   rtol=RTOL, atol=ATOL)
    fitted = with_collagen_tendons(muscles, tendax.TendonParams(**MILLARD_FIT))
    res, _ = _solve(fitted, path, excitation)
    F_max = np.asarray(muscles.unit.muscle.F_max)
    for k, name in enumerate(NAMES):
        # the curves' largest difference over the strains either tendon reaches
        l_s = float(muscles.unit.tendon.l_s[k])
        reach = max(float(np.max(millard.tendon_length[k])), float(np.max(res.tendon_length[k])))
        l_T = np.linspace(l_s, reach, 201)
        member = jax_tree_take(fitted.unit.tendon.params, k)
        table = CollagenTendon(member).prepare()
        own = jax_tree_take(muscles.unit.tendon, k)
        curve_gap = np.max(np.abs(np.asarray(table.elastic_force(l_T, None))
                                  - np.asarray(own.elastic_force(l_T, F_max[k]))))
        gap = np.max(np.abs(np.asarray(res.tendon_force[k] - millard.tendon_force[k])))
        print(f"{name}: force gap {gap / F_max[k]:.2e} F_max, curve gap "
              f"{curve_gap / F_max[k]:.2e} F_max, peak {float(millard.peak_force()[k]):.0f} N")
        assert gap <= curve_gap, name
        assert curve_gap <= 0.0105 * F_max[k], name  # the fit, rounded
