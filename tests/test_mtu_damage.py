"""The damaged tendon as a state of the muscle-tendon unit (`DamagedCollagenTendon`).

One compiled program (a batch of two DeGroote contractions along `Isokinetic` paths,
started at rest with a slack tendon, full excitation) serves every damaged solve:
an eccentric stretch that breaks a fraction of the fibrils, then the next isometric
contraction of the damaged unit against the virgin one. Checks: the undamaged limit
against `CollagenTendon`; the force along the solved strain path against
`tendax.tendon.damage_cycle` evaluated on that path (an independent evaluation of the
history-dependent law, by `stress_strain` without the tables); `eps_max` and `D` never
decrease.
"""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_close_rel

from tendax import TendonParams
from tendax.mtu import (
    CollagenTendon,
    DamagedCollagenTendon,
    Isokinetic,
    MuscleTendonUnit,
    simulate_contraction,
    solve_contraction,
)
from tendax.mtu._damaged_tendon import RELAXATION_TIME
from tendax.muscle import DeGrooteParams
from tendax.tendon import WeibullFailure, damage_cycle

TENDON = TendonParams.human_patellar(x_o=0.2)
MUSCLE = DeGrooteParams(F_max=1000.0, l_opt=0.1)
WEAK = WeibullFailure(scale=0.02, shape=6.0)  # fibrils that break within the contraction
FAR = WeibullFailure(scale=0.3, shape=60.0)  # D < 1e-50 at the strains reached
L0 = 0.1 * float(np.cos(MUSCLE.pennation_at_optimal())) + 0.2 * 1.02
TS = jnp.linspace(0.0, 0.4, 201)
SPEEDS = jnp.array([0.2, 0.0])  # (eccentric stretch, isometric), m/s


def _path(speeds):
    return Isokinetic(length=L0, speed=speeds, t_start=0.15, duration=0.1)


def _run(tendon, speeds=SPEEDS):
    path = _path(speeds)
    return simulate_contraction(MuscleTendonUnit(MUSCLE, tendon), path, t1=0.4, ts=TS,
                                excitation=1.0, initial="slack_tendon")


def _damaged(failure, eps_max):
    return DamagedCollagenTendon(TENDON, failure, eps_max=jnp.asarray(eps_max, dtype=float))


@pytest.fixture(scope="module")
def virgin():
    """(eccentric, isometric) of the virgin weak tendon."""
    return _run(_damaged(WEAK, [0.0, 0.0]))


@pytest.fixture(scope="module")
def after(virgin):
    """Isometric contractions of the virgin unit and of the unit the eccentric one
    damaged (started from its final `eps_max`): the same program."""
    e_final = float(virgin.state[0, -1, -1])
    return _run(_damaged(WEAK, [0.0, e_final]), jnp.zeros(2))


def _elastic(res):
    """`F_T - eta_t v_T` (N), `v_T = l_MT' - l' / cos(alpha)`."""
    v_MT = np.stack([jax.vmap(_path(float(v)).velocity)(TS) for v in SPEEDS])
    v_T = v_MT - np.asarray(res.fiber_velocity) / np.cos(np.asarray(res.pennation))
    return np.asarray(res.tendon_force) - float(TENDON.eta_t) * v_T


def test_undamaged_limit_is_the_collagen_tendon():
    far = _run(_damaged(FAR, [0.0, 0.0]))
    ref = _run(CollagenTendon(TENDON))
    # The tables differ only by interpolation (1e-7 N); the rest is solver error.
    # Measured: 8.4e-7 of the peak force, 3.4e-8 of the fiber length.
    for k in range(2):
        assert_close_rel(far.tendon_force[k], ref.tendon_force[k], 1e-5, f"force {k}")
        assert_close_rel(far.fiber_length[k], ref.fiber_length[k], 1e-6, f"fiber {k}")


def test_force_along_the_path_is_the_damage_cycle(virgin):
    eps = np.asarray(virgin.tendon_length) / float(TENDON.x_o) - 1.0
    for k in range(2):
        cyc = damage_cycle(TENDON, WEAK, jnp.asarray(eps[k]), TS)
        # The state relaxes onto the running maximum (lag <= tau max eps', the force
        # takes max(eps, state) and never sees it); damage_cycle's maximum is over the
        # save times, which can miss the peak between them by O(dt^2 eps'') only.
        lag = cyc.eps_max - np.asarray(virgin.state[k, :, -1])
        eps_rate = np.max(np.abs(np.gradient(eps[k], np.asarray(TS))))
        assert np.all(lag <= RELAXATION_TIME * eps_rate + 1e-9) and np.all(lag >= -1e-6)
        assert abs(lag[-1]) < 1e-6
        # Measured: 4.8e-6 of the peak (eccentric), 4e-11 (isometric).
        assert_close_rel(_elastic(virgin)[k], cyc.force - cyc.sigma_eta * TENDON.A_t, 2e-5,
                         f"elastic force {k}")


def test_damage_never_decreases(virgin, after):
    for res in (virgin, after):
        tendon = _damaged(WEAK, 0.0)
        e_max = np.asarray(res.state[..., -1])
        D = np.asarray(tendon.damage(jnp.asarray(e_max)))
        assert np.all(np.diff(e_max, axis=-1) >= -1e-12)
        assert np.all(np.diff(D, axis=-1) >= -1e-12)
        eps = np.asarray(res.tendon_length) / float(TENDON.x_o) - 1.0
        # the state is the running maximum of the strain, to its lag tau eps' (or the
        # peak missed between save times)
        lag = np.maximum.accumulate(np.maximum(eps, e_max[..., :1]), axis=-1) - e_max
        eps_rate = np.max(np.abs(np.gradient(eps, np.asarray(TS), axis=-1)))
        assert np.all(lag <= RELAXATION_TIME * eps_rate + 1e-9) and np.all(lag >= -1e-6)


def test_eccentric_damage_weakens_the_next_contraction(virgin, after):
    tendon = _damaged(WEAK, 0.0)
    D_ecc = float(tendon.damage(virgin.state[0, -1, -1]))
    D_iso = float(tendon.damage(virgin.state[1, -1, -1]))
    # Measured: D = 0.0985 after the stretch, 0.0104 after an isometric contraction alone.
    assert 0.08 < D_ecc < 0.12 and D_iso < 0.2 * D_ecc
    F_virgin, F_damaged = (float(f) for f in after.tendon_force[:, -1])
    eps_virgin, eps_damaged = (float(x) for x in (after.tendon_length[:, -1] / TENDON.x_o - 1))
    # The damaged unit (same MTU length, same excitation) is weaker and more compliant:
    # measured 0.10 % less force (1017.4 against 1018.5 N: the muscle sets it) at 9.1 %
    # more tendon strain (2.137 % against 1.958 %).
    assert F_damaged < (1 - 5e-4) * F_virgin
    assert eps_damaged / F_damaged > 1.08 * eps_virgin / F_virgin
    # Reloading below the previous maximum adds no damage.
    D_after = np.asarray(tendon.damage(after.state[1, :, -1]))
    np.testing.assert_allclose(D_after, D_ecc, rtol=1e-9)


@pytest.mark.slow  # its own forward-mode program: 38 s (cache warm) to 107 s at load ~9
def test_forward_derivative_of_the_damage_state_matches_fd():
    """d eps_max(t1) / d scale of the eccentric stretch, forward mode through the solve,
    against a central difference (two members of the fixtures' program)."""
    path = _path(0.2)

    def final_eps_max(scale):
        unit = MuscleTendonUnit(MUSCLE, DamagedCollagenTendon(
            TENDON, WeibullFailure(scale=scale, shape=6.0)))
        res = solve_contraction(unit, path, TS[-1:], 0.4, excitation=1.0,
                                initial="slack_tendon", adjoint=diffrax.ForwardMode())
        return res.state[-1, -1]

    s, h = 0.02, 1e-5
    slope = jax.jit(lambda x: jax.jvp(final_eps_max, (x,), (jnp.ones(()),))[1])(jnp.asarray(s))
    pm = _run(_damaged(WeibullFailure(scale=jnp.array([s + h, s - h]), shape=6.0),
                       [0.0, 0.0]), jnp.full(2, 0.2))
    fd = float(pm.state[0, -1, -1] - pm.state[1, -1, -1]) / (2 * h)
    # Measured: -1.7408 (rtol 1e-8; -1.7322 at rtol 1e-10) against the difference -1.7332
    # (h = 1e-5; -1.7256 at h = 1e-6: the adaptive steps change with the parameter, so
    # at rtol 1e-8 both are good to a few 1e-3).
    np.testing.assert_allclose(float(slope), fd, rtol=1e-2)


def test_equilibrium_start_is_on_the_rising_branch():
    """The equilibrium start looks for the fiber length only up to the damaged tendon's
    peak force: a weak tendon under a fully activated DeGroote fiber starts near 1 %
    strain with almost no fibril broken (searched up to 100 % strain it started on the
    ruptured branch, eps = 0.32 with D = 1), and the start balances the forces."""
    tendon = DamagedCollagenTendon(TENDON, WeibullFailure(scale=0.03, shape=4.0))
    unit = MuscleTendonUnit(MUSCLE, tendon)
    table = tendon.prepare()
    peak = float(table.longest_rising_length())
    assert 1.02 * 0.2 < peak < 1.2 * 0.2  # past the toe, far below 100 % strain
    res = simulate_contraction(unit, _path(0.0), t1=0.05, ts=jnp.linspace(0.0, 0.05, 6),
                               excitation=1.0)
    eps0 = float(res.tendon_length[0]) / 0.2 - 1.0
    assert 0.0 < eps0 < peak / 0.2 - 1.0
    assert float(tendon.damage(res.state[0, -1])) < 0.01
