"""Rotation numbers, locking and frequency ratios against systems with known answers."""

import jax.numpy as jnp
import numpy as np
import pytest

from tendax.dynamics import (
    frequency_ratio,
    locked_period,
    poincare_section,
    rotation_number,
    spectral_peak,
)

N_PERIODS = 100
SPP = 32


def forced_oscillator(t, y, args):
    # x'' + w0^2 x = cos(2 pi t): free frequency w0 / (2 pi) against forcing 1 Hz.
    (w0,) = args
    return jnp.stack([y[1], -(w0**2) * y[0] + jnp.cos(2 * jnp.pi * t)])


@pytest.fixture(scope="module", params=[(1 + 5**0.5) / 2, 2.3], ids=["golden", "23/10"])
def oscillator(request):
    ratio = request.param
    w0 = 2 * np.pi * ratio
    section, portrait = poincare_section(
        forced_oscillator, jnp.zeros(2), (jnp.asarray(w0),), period=1.0,
        n_periods=N_PERIODS, samples_per_period=SPP, rtol=1e-10, atol=1e-12,
    )
    # Exact centre of the section's ellipse: the forced response B cos(2 pi k) = B.
    centre = jnp.array([1.0 / (w0**2 - (2 * np.pi) ** 2), 0.0])
    return ratio, w0, section, portrait, centre


def test_rotation_number_of_forced_oscillator(oscillator):
    ratio, w0, section, _, centre = oscillator
    expected = ratio % 1.0
    # About the exact centre, with x' scaled by w0, the rotation is uniform: only the
    # solver's phase error (rtol 1e-10 over 100 periods) enters.
    got = rotation_number(section.points, centre=centre, scale=jnp.array([1.0, w0]))
    assert abs(float(got) - expected) < 1e-8
    # About the mean of the points (the default) the lifted winding differs from the
    # exact one by less than one turn in all, so |error| < 1 / K.
    got_mean = rotation_number(section.points)
    assert abs(float(got_mean) - expected) < 1.0 / N_PERIODS


def test_locked_period_tells_rational_from_irrational(oscillator):
    ratio, _, section, _, _ = oscillator
    q = locked_period(section.points, tol=1e-6 * float(jnp.max(jnp.abs(section.points))))
    # 23/10: the section closes after exactly 10 iterates; golden: never (its best
    # approximants up to q = 20 miss by > 3% of a turn, far above the tolerance).
    assert q == (10 if ratio == 2.3 else 0)


def test_spectral_peak_and_lifted_ratio(oscillator):
    ratio, w0, section, portrait, centre = oscillator
    x = np.asarray(portrait.ys[:, 0])
    peak = spectral_peak(x, 1.0 / SPP, exclude_harmonics_of=1.0)
    # Hann window + parabolic interpolation: well below the 0.01 Hz bin width.
    assert abs(peak - ratio) < 1e-3 * ratio
    rho = rotation_number(section.points, centre=centre, scale=jnp.array([1.0, w0]))
    lifted = float(frequency_ratio(rho, peak))
    assert abs(lifted - ratio) < 1e-8


def circle_map(omega, k, n, theta0=0.1):
    """Lifted standard circle map theta -> theta + omega - k/(2 pi) sin(2 pi theta)."""
    theta = np.empty(n)
    t = theta0
    for i in range(n):
        t = t + omega - k / (2 * np.pi) * np.sin(2 * np.pi * t)
        theta[i] = t
    return theta


def on_ellipse(theta):
    # An off-centre ellipse, clockwise for increasing theta like a (x, x') portrait.
    a = 2 * np.pi * theta
    return np.stack([3.0 + np.cos(a), -0.3 * np.sin(a)], axis=-1)


@pytest.mark.parametrize("omega,k", [(0.6180339887, 0.0), (0.3, 0.6), (0.8, 0.5)])
def test_rotation_number_of_circle_map(omega, k):
    n = 4000
    theta = circle_map(omega, k, n)
    exact = (theta[-1] - theta[0]) / (n - 1)
    got = float(rotation_number(on_ellipse(theta)))
    # The angle about the ellipse's mean and the map's own angle differ by less than
    # half a turn at each end, so the two lifted averages agree within 1 / (n - 1).
    assert abs(got - exact % 1.0) < 1.0 / (n - 1)


def test_circle_map_locks_in_the_half_tongue():
    # K = 0.95, Omega = 0.49 lies inside the 1/2 Arnold tongue: after a transient
    # the orbit is period 2 and rho = 1/2 exactly (the increments alternate).
    theta = circle_map(0.49, 0.95, 1200)[1000:]
    pts = on_ellipse(theta)
    assert locked_period(pts, tol=1e-9) == 2
    assert abs(float(rotation_number(pts)) - 0.5) < 1e-9
    # Outside locking (K = 0) the same Omega is not periodic up to q = 20.
    free = on_ellipse(circle_map(0.49, 0.0, 200))
    assert locked_period(free, tol=1e-9) == 0


def test_fixed_point_and_batching():
    rng = np.random.default_rng(0)
    fixed = 1.0 + 1e-12 * rng.standard_normal((50, 2))
    assert float(rotation_number(fixed, tol=1e-10)) == 0.0
    a = on_ellipse(circle_map(0.3, 0.6, 300))
    b = on_ellipse(circle_map(0.8, 0.5, 300))
    batched = rotation_number(np.stack([a, b]))
    assert batched.shape == (2,)
    np.testing.assert_allclose(batched, [rotation_number(a), rotation_number(b)],
                               rtol=1e-13)
    assert list(locked_period(np.stack([a, a]), tol=1e-9)) == [0, 0]


def test_bad_input_raises():
    with pytest.raises(ValueError, match="shape"):
        rotation_number(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="tol"):
        locked_period(np.zeros((30, 2)), tol=0.0)
    with pytest.raises(ValueError, match="max_period"):
        locked_period(np.zeros((10, 2)), tol=1.0, max_period=20)
    with pytest.raises(ValueError, match="dt"):
        spectral_peak(np.zeros(64), -1.0)
