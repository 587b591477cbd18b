"""Poincaré-section tools on systems with known answers."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from tendax.dynamics import count_distinct, poincare_section, section_spread, section_times

OMEGA0, ZETA = 2.0, 0.2


def forced_oscillator(t, y, args):
    # x'' + 2 zeta w0 x' + w0^2 x = cos(W t)
    W = args
    return jnp.stack([y[1], -2 * ZETA * OMEGA0 * y[1] - OMEGA0**2 * y[0] + jnp.cos(W * t)])


def steady_state(t, W):
    # Analytic periodic solution of the forced damped oscillator.
    H = 1.0 / complex(OMEGA0**2 - W**2, 2 * ZETA * OMEGA0 * W)
    z = H * np.exp(1j * W * t)
    return np.stack([z.real, (1j * W * z).real], axis=-1)


def test_section_of_damped_forced_oscillator_is_one_point():
    W = 1.3
    sec, portrait = poincare_section(forced_oscillator, jnp.zeros(2), W, period=2 * math.pi / W,
                                     n_periods=5, n_transient=40, samples_per_period=32,
                                     rtol=1e-10, atol=1e-12)
    expected = steady_state(np.asarray(sec.ts), W)
    # the transient decays like exp(-zeta w0 t) = exp(-77): the section is the periodic point
    np.testing.assert_allclose(sec.points, expected, atol=1e-8)
    assert count_distinct(sec.points, tol=1e-6) == 1
    assert float(jnp.max(section_spread(sec.points))) <= 1e-8
    assert portrait.ys.shape == (5 * 32 + 1, 2)
    np.testing.assert_allclose(portrait.ys, steady_state(np.asarray(portrait.ts), W), atol=1e-8)


def test_count_distinct_finds_period_three():
    t = np.arange(30.0)  # stroboscopic samples of a period-3 response
    pts = np.stack([np.cos(2 * np.pi * t / 3), np.sin(2 * np.pi * t / 3)], axis=1)
    pts += 1e-9 * np.random.default_rng(0).standard_normal(pts.shape)
    assert count_distinct(pts, tol=1e-6) == 3
    # irrational rotation: every point distinct
    t_irr = np.arange(30.0) * (math.sqrt(5) - 1) / 2
    pts_irr = np.stack([np.cos(2 * np.pi * t_irr), np.sin(2 * np.pi * t_irr)], axis=1)
    assert count_distinct(pts_irr, tol=1e-3) == 30
    batched = count_distinct(np.stack([pts, pts_irr]), tol=1e-6)
    np.testing.assert_array_equal(batched, [3, 30])


def test_section_times():
    np.testing.assert_allclose(section_times(2.0, 3, n_transient=2), [1.0, 1.5, 2.0], rtol=1e-15)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_bad_period_and_tol(bad):
    with pytest.raises(ValueError):
        poincare_section(forced_oscillator, jnp.zeros(2), 1.0, period=bad, n_periods=2)
    with pytest.raises(ValueError):
        count_distinct(np.zeros((3, 2)), tol=bad)
    with pytest.raises(ValueError):
        section_times(bad, 3)
