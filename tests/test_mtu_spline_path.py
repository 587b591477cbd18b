"""`tendax.mtu.SplineLength`: the natural cubic spline of sampled MTU lengths.

Checked against `scipy.interpolate.CubicSpline(bc_type="natural")` (values, first and
second derivatives), for C² continuity at the knots, for `jax.grad` with respect to the
samples (central differences), for its jump times (the two ends only) and its input
errors; then one short DeGroote MTU solve: a spline of an `Isokinetic` ramp gives the
ramp's tendon force (the same as the 1 kHz `SampledLength` record of it), in far fewer
solver steps than that record.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from tendax.mtu import (
    DeGrooteTendon,
    Isokinetic,
    MuscleTendonUnit,
    SampledLength,
    SplineLength,
    simulate_contraction,
    solve_contraction,
)
from tendax.muscle import DeGrooteParams

RNG = np.random.default_rng(7)
T = np.sort(np.concatenate([[0.0, 1.0], RNG.uniform(0.0, 1.0, 9)]))  # uneven, 11 knots
Y = 0.3 + 0.02 * np.sin(6 * T) + 0.005 * RNG.standard_normal(T.size)  # m


@jax.jit
def _eval(path, t):
    """Length (m), velocity (m/s) and acceleration (m/s^2), in one compiled program."""
    return path(t), path.velocity(t), path.acceleration(t)


def test_matches_scipy_natural_spline():
    path = SplineLength(T, Y)
    ref = CubicSpline(T, Y, bc_type="natural")
    t = np.linspace(0.0, 1.0, 2001)[:-1]  # t_N itself is outside (velocity 0 there)
    l, v, a = _eval(path, t)
    np.testing.assert_allclose(l, ref(t), rtol=0, atol=1e-12)
    np.testing.assert_allclose(v, ref(t, 1), rtol=0, atol=1e-12)
    np.testing.assert_allclose(a, ref(t, 2), rtol=0, atol=1e-10)
    np.testing.assert_allclose(_eval(path, T)[0], Y, rtol=0, atol=1e-14)  # interpolates
    # Natural: zero second derivative at both ends.
    np.testing.assert_allclose(_eval(path, np.array([T[0], T[-1] - 1e-13]))[2], 0.0,
                               rtol=0, atol=1e-9)
    # vmap of the evaluation.
    np.testing.assert_allclose(jax.vmap(path.velocity)(t), ref(t, 1), rtol=0, atol=1e-12)


def test_constant_outside_the_samples():
    path = SplineLength(T + 0.1, Y)
    before, after = np.array([0.0, 0.05]), np.array([1.1, 1.5, 9.0])
    for t, end in ((before, Y[0]), (after, Y[-1])):
        l, v, a = _eval(path, t)
        np.testing.assert_array_equal(l, end)
        np.testing.assert_array_equal(v, 0.0)
        np.testing.assert_array_equal(a, 0.0)


def test_c2_at_the_knots():
    path = SplineLength(T, Y)
    # At each inner knot the polynomial of the segment on its left, evaluated at its
    # right end, against the one on its right (what `path` evaluates at the knot).
    b, c, d = np.asarray(path.coefficients)
    h = np.diff(T)[:-1]
    knots = T[1:-1]
    left_l = Y[:-2] + b[:-1] * h + c[:-1] * h**2 + d[:-1] * h**3
    left_v = b[:-1] + 2 * c[:-1] * h + 3 * d[:-1] * h**2
    left_a = 2 * c[:-1] + 6 * d[:-1] * h
    l, v, a = _eval(path, knots)
    np.testing.assert_allclose(left_l, l, rtol=0, atol=1e-14)
    np.testing.assert_allclose(left_v, v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(left_a, a, rtol=0, atol=1e-9)
    # And from outside: just left and right of each knot (differences O(eps)).
    eps = 1e-10
    for left, right in zip(_eval(path, knots - eps), _eval(path, knots + eps), strict=True):
        assert np.max(np.abs(np.asarray(right) - np.asarray(left))) < 1e-6


def test_grad_with_respect_to_the_samples():
    @jax.jit
    def at(y, t):
        path = SplineLength(T, y)  # traced lengths: the coefficients follow them
        return path(t) + 0.1 * path.velocity(t)

    eps = 1e-6
    steps = eps * np.eye(Y.size)
    for t in (0.37, 0.91):
        g = np.asarray(jax.jit(jax.grad(at))(jnp.asarray(Y), t))
        fd = (jax.vmap(at, (0, None))(Y + steps, t) - jax.vmap(at, (0, None))(Y - steps, t))
        fd = np.asarray(fd) / (2 * eps)
        np.testing.assert_allclose(g, fd, rtol=0, atol=1e-8)
    # The spline is linear in the samples: the gradient is scipy's basis at t.
    basis = CubicSpline(T, np.eye(T.size), bc_type="natural")(0.37)
    g = jax.grad(lambda y: SplineLength(T, y)(0.37))(jnp.asarray(Y))
    np.testing.assert_allclose(g, basis, rtol=0, atol=1e-12)


def test_vmap_over_a_batch_of_splines():
    ys = np.stack([Y, Y + 0.01, 2 * Y])
    vals = jax.vmap(lambda y: SplineLength(T, y)(0.42))(jnp.asarray(ys))
    np.testing.assert_allclose(vals, CubicSpline(T, ys.T, bc_type="natural")(0.42),
                               rtol=0, atol=1e-12)


def test_no_jump_times_between_samples():
    jumps = np.asarray(SplineLength(T, Y).jump_ts())
    np.testing.assert_array_equal(jumps, [T[0], T[-1]])
    assert np.asarray(SampledLength(T, Y).jump_ts()).size == T.size


def test_bad_inputs(tmp_path):
    with pytest.raises(ValueError, match="strictly increasing"):
        SplineLength([0.0, 0.2, 0.1], [0.3, 0.3, 0.3])
    with pytest.raises(ValueError, match="strictly increasing"):
        SplineLength([0.0, 0.1, 0.1], [0.3, 0.3, 0.3])
    with pytest.raises(ValueError, match="strictly increasing"):
        SplineLength([0.0, np.nan, 0.2], [0.3, 0.3, 0.3])
    with pytest.raises(ValueError, match=">= 3"):
        SplineLength([0.0, 0.1], [0.3, 0.3])
    with pytest.raises(ValueError, match="shapes"):
        SplineLength([0.0, 0.1, 0.2], [0.3, 0.3])
    with pytest.raises(ValueError, match="SplineLength.lengths must be finite"):
        SplineLength([0.0, 0.1, 0.2], [0.3, np.inf, 0.3])
    with pytest.raises(ValueError, match="SplineLength.lengths must be finite and > 0"):
        SplineLength([0.0, 0.1, 0.2], [0.3, -0.3, 0.3])
    with pytest.raises(ValueError, match="Convert mm"):
        SplineLength([0.0, 0.1, 0.2], [300.0, 290.0, 280.0])  # mm passed as m
    f = tmp_path / "lmt.csv"
    f.write_text("t [ms], l_MT [mm]\n0, 300\n100, 290\n200, 285\n300, 285\n")
    path = SplineLength.from_csv(f)  # converted to s and m
    ref = CubicSpline([0.0, 0.1, 0.2, 0.3], [0.3, 0.29, 0.285, 0.285], bc_type="natural")
    np.testing.assert_allclose(path(0.15), ref(0.15), rtol=0, atol=1e-14)
    f.write_text("t [s], l_MT [mm]\n0, 300\n0.1, 290\n")
    with pytest.raises(ValueError, match=">= 3"):
        SplineLength.from_csv(f)


# ---- one short MTU solve (0.1 s, DeGroote muscle and tendon) --------------------------

T1 = 0.1
TS = np.linspace(0.0, T1, 11)


@eqx.filter_jit
def _solve(unit, path):
    return solve_contraction(unit, path, jnp.asarray(TS), T1, excitation=1.0)


def test_spline_of_a_ramp_is_the_ramp_in_fewer_steps():
    unit = MuscleTendonUnit(
        DeGrooteParams(F_max=800.0, l_opt=0.09, alpha_opt=0.3, v_max=10.0, beta=0.02),
        DeGrooteTendon(l_s=0.2)).check()
    ramp = Isokinetic(length=0.29, speed=0.1, t_start=0.0, duration=T1)
    t_rec = np.linspace(0.0, T1, 101)  # a 1 kHz record of the ramp
    spline = SplineLength(t_rec, ramp(t_rec))
    sampled = SampledLength(t_rec, ramp(t_rec))
    # A spline (M = 0) and a linear interpolation of samples of a line are the line: both
    # records are the Isokinetic ramp, length and velocity, to rounding (so one solve of
    # each stands in for a third, of the ramp itself: three compiles would take ~10 s).
    t = np.linspace(0.0, T1, 1001)[:-1]
    for p in (spline, sampled):
        np.testing.assert_allclose(p(t), ramp(t), rtol=0, atol=1e-14)
        np.testing.assert_allclose(p.velocity(t), ramp.velocity(t), rtol=0, atol=1e-11)
    r_spline, r_sampled = _solve(unit, spline), _solve(unit, sampled)
    F = np.asarray(r_sampled.tendon_force)
    assert np.all(np.isfinite(F)) and np.max(F) > 100.0
    # Same path, rtol 1e-8 on the state: the forces agree to the solver's error
    # (measured 4e-7 of the peak force; the spline's peak force equals the Isokinetic
    # ramp's to 3e-10 of it, measured).
    assert np.max(np.abs(np.asarray(r_spline.tendon_force) - F)) / np.max(F) < 2e-6
    # The linear record restarts the solver at each of its 101 samples, the spline not
    # (measured 200 steps against 45).
    steps_spline, steps_sampled = int(r_spline.num_steps), int(r_sampled.num_steps)
    assert steps_sampled >= 100
    assert steps_sampled >= 3 * steps_spline, (steps_sampled, steps_spline)


def test_one_record_per_member_of_a_batch():
    # Two muscles, each along its own record, in one simulate_contraction: member m
    # equals the one-muscle solve along record m (the same program as above, reused).
    t_rec = np.linspace(0.0, T1, 101)
    records = np.stack([0.29 + 0.1 * t_rec, 0.30 + 0.05 * np.sin(20 * t_rec)])  # m
    F_max = np.array([800.0, 600.0])
    muscles = DeGrooteParams(F_max=F_max, l_opt=0.09, alpha_opt=0.3, v_max=10.0, beta=0.02)
    unit = MuscleTendonUnit(muscles, DeGrooteTendon(l_s=0.2))
    path = SplineLength(t_rec, records)
    assert path.n_records == 2 and path.coefficients.shape == (2, 3, 100)
    both = simulate_contraction(unit, path, t1=T1, ts=TS, excitation=1.0)
    assert both.tendon_force.shape == (2, TS.size)
    for m in range(2):
        one = MuscleTendonUnit(eqx.tree_at(lambda p: p.F_max, muscles, F_max[m]),
                               DeGrooteTendon(l_s=0.2)).check()
        ref = _solve(one, SplineLength(t_rec, records[m]))
        np.testing.assert_allclose(both.mtu_length[m], ref.mtu_length, rtol=1e-14)
        F = np.asarray(ref.tendon_force)
        assert np.max(np.abs(np.asarray(both.tendon_force[m]) - F)) <= 1e-9 * np.max(F)
    with pytest.raises(ValueError, match="path: 2 records need a unit of one muscle or a 1-D "
                                         "batch of 2"):
        bad = eqx.tree_at(lambda p: p.F_max, muscles, np.array([800.0, 700.0, 600.0]))
        simulate_contraction(MuscleTendonUnit(bad, DeGrooteTendon(l_s=0.2)), path, t1=T1)


def test_one_excitation_record_per_member():
    # Per-muscle excitations (e.g. CMC controls): Samples of shape (M, N) pair record m
    # with member m, like a SplineLength of M records; member m equals the one-muscle solve.
    from tendax.muscle import Samples

    t_rec = np.linspace(0.0, T1, 101)
    records = np.stack([0.29 + 0.1 * t_rec, 0.30 + 0.05 * np.sin(20 * t_rec)])  # m
    u = np.stack([np.full(101, 1.0), 0.3 + 0.5 * t_rec / T1])  # -
    F_max = np.array([800.0, 600.0])
    muscles = DeGrooteParams(F_max=F_max, l_opt=0.09, alpha_opt=0.3, v_max=10.0, beta=0.02)
    both = simulate_contraction(MuscleTendonUnit(muscles, DeGrooteTendon(l_s=0.2)),
                                SplineLength(t_rec, records), t1=T1, ts=TS,
                                excitation=Samples(t_rec, u), rtol=1e-10, atol=1e-12)
    for m in range(2):
        one = MuscleTendonUnit(eqx.tree_at(lambda p: p.F_max, muscles, F_max[m]),
                               DeGrooteTendon(l_s=0.2))
        ref = simulate_contraction(one, SplineLength(t_rec, records[m]), t1=T1, ts=TS,
                                   excitation=Samples(t_rec, u[m]), rtol=1e-10, atol=1e-12)
        F = np.asarray(ref.tendon_force)
        # Batched, a member's steps can part from the single solve's by a flipped
        # acceptance (batched linear algebra rounds differently): measured up to 1.1e-8
        # of the peak at the last save time, ~1e-12 elsewhere; the solver's rtol is 1e-10.
        assert np.max(np.abs(np.asarray(both.tendon_force[m]) - F)) <= 1e-7 * np.max(F)
    assert not np.allclose(both.activation[0], both.activation[1])  # they differ
    with pytest.raises(ValueError, match="different numbers of records"):
        simulate_contraction(MuscleTendonUnit(muscles, DeGrooteTendon(l_s=0.2)),
                             SplineLength(t_rec, records), t1=T1,
                             excitation=Samples(t_rec, np.stack([u[0]] * 3)))
