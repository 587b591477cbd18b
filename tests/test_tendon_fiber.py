"""Crimped-fiber averages and the apparent modulus [M12 eq. 3] against closed forms.

Closed forms (MODELS.md §2), with `k = 2 pi H / L_c` and `m = -k^2`:
`l = L_c (2/pi) E(m)`, `<cos^2 a> = (L_c/l) (2/pi) K(m)`,
`<f^2> = H^2 (2/pi) [E(m) - ((1-m) K(m) + (2m-1) E(m)) / (3m)] / ((2/pi) E(m))`.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate, special

from tendax.tendon import apparent_modulus, arc_length, crimp_averages

RATIOS = [0.01, 0.075, 0.2, 0.25]


def closed_forms(H, L):
    k = 2 * np.pi * H / L
    m = -(k**2)
    E, K = special.ellipe(m), special.ellipk(m)
    l = L * 2 / np.pi * E
    cos = L / l
    cos2 = cos * 2 / np.pi * K
    int_cos2_g = E - ((1 - m) * K + (2 * m - 1) * E) / (3 * m)  # int_0^pi/2 cos^2 D
    f2 = H**2 * int_cos2_g / E
    return l, cos, cos2, f2


def quad_reference(H, L):
    """Independent adaptive quadrature along x of the arc integrals."""
    w = 2 * np.pi / L
    ds = lambda x: np.sqrt(1 + (H * w * np.cos(w * x)) ** 2)
    kw = dict(epsabs=0, epsrel=1e-13, limit=200)
    l = integrate.quad(ds, 0, L, **kw)[0]
    cos2 = integrate.quad(lambda x: 1 / ds(x), 0, L, **kw)[0] / l
    f2 = integrate.quad(lambda x: (H * np.sin(w * x)) ** 2 * ds(x), 0, L, **kw)[0] / l
    return l, L / l, cos2, f2


@pytest.mark.parametrize("r_a", RATIOS)
def test_averages_against_elliptic_closed_forms(r_a):
    # Spectral quadrature with 64 points: machine precision up to r_a = 0.25
    # (error ~ exp(-64 asinh(1/k)) < 1e-16), so 1e-13 leaves room for rounding only.
    L = 200e-6
    av = crimp_averages(r_a * L, L)
    l, cos, cos2, f2 = closed_forms(r_a * L, L)
    np.testing.assert_allclose(av.arc_length, l, rtol=1e-13)
    np.testing.assert_allclose(arc_length(r_a * L, L), l, rtol=1e-13)
    np.testing.assert_allclose(av.mean_cos, cos, rtol=1e-13)
    np.testing.assert_allclose(av.mean_cos2, cos2, rtol=1e-13)
    np.testing.assert_allclose(av.mean_f2, f2, rtol=1e-13)


@pytest.mark.parametrize("r_a", RATIOS)
def test_averages_against_fine_quadrature(r_a):
    # scipy.quad at epsrel 1e-13 is an independent reference; 1e-12 covers its error.
    L = 240e-6
    av = crimp_averages(r_a * L, L)
    ref = quad_reference(r_a * L, L)
    got = (av.arc_length, av.mean_cos, av.mean_cos2, av.mean_f2)
    np.testing.assert_allclose(got, ref, rtol=1e-12)


def test_quadrature_converged_at_64_points():
    # Doubling the points changes nothing beyond rounding: converged to machine precision.
    H, L = 0.075 * 200e-6, 200e-6
    a, b = crimp_averages(H, L, n=64), crimp_averages(H, L, n=128)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_allclose(x, y, rtol=2e-15)


def test_small_amplitude_limits():
    # Series in k = 2 pi r_a: l/L = 1 + k^2/4, <cos a> = 1 - k^2/4, <cos^2 a> = 1 - k^2/2,
    # <f^2> = H^2/2 (1 + k^2/8 ...); the neglected terms are O(k^4) (k^2 for f^2 shift).
    L = 100e-6
    r_a = 1e-3
    k = 2 * np.pi * r_a
    av = crimp_averages(r_a * L, L)
    np.testing.assert_allclose(av.arc_length / L, 1 + k**2 / 4, atol=k**4)
    np.testing.assert_allclose(av.arc_length / L, 1 + np.pi**2 * r_a**2, atol=k**4)  # eq. 2
    np.testing.assert_allclose(av.mean_cos, 1 - k**2 / 4, atol=k**4)
    np.testing.assert_allclose(av.mean_cos2, 1 - k**2 / 2, atol=k**4)
    np.testing.assert_allclose(av.mean_f2 / (r_a * L) ** 2, 0.5, atol=k**2)


def test_straight_fiber_modulus_is_collagen_modulus():
    # H = 0: <cos a> = <cos^2 a> = 1, <f^2> = 0, so eq. 3 gives E_f = E_c exactly.
    np.testing.assert_allclose(apparent_modulus(1e9, 0.0, 200e-6, 4e-6), 1e9, rtol=1e-15)


@pytest.mark.parametrize(
    "H, L, r_f, E_c",
    [(0.075 * 200e-6, 200e-6, 4e-6, 1e9), (0.075 * 100e-6, 100e-6, 10e-6, 2.5e9)],
    ids=["cat_soleus", "human_patellar"],
)
def test_apparent_modulus_table1(H, L, r_f, E_c):
    # Eq. 3 by hand from the elliptic closed forms: rtol 1e-13 (both are exact).
    _, cos, cos2, f2 = closed_forms(H, L)
    expected = E_c * cos / (cos2 + 4 * f2 / r_f**2)
    np.testing.assert_allclose(apparent_modulus(E_c, H, L, r_f), expected, rtol=1e-13)


def test_cat_soleus_bending_factor_about_28():
    # MODELS.md §2: 4<f^2>/r_f^2 "~ 28" at rest for the cat soleus (27.42 exactly:
    # H^2/2 corrected by the arc weighting), so E_f ~ E_c/30 and E_t ~ E_lin/29.
    H, L, r_f = 15e-6, 200e-6, 4e-6
    av = crimp_averages(H, L)
    bending = 4 * av.mean_f2 / r_f**2
    assert 27.0 < float(bending) < 28.5, bending
    ratio = float(apparent_modulus(1.0, H, L, r_f))
    assert 1 / 30.5 < ratio < 1 / 29.0, 1 / ratio


def test_gradient_of_averages():
    # d<f^2>/dH against a central difference (step 1e-6 relative: truncation ~1e-12),
    # and a finite gradient at H = 0 (no sqrt(0) in the quadrature).
    L = 200e-6
    fn = lambda H: crimp_averages(H, L).mean_f2
    H = 15e-6
    h = 1e-6 * H
    fd = (fn(H + h) - fn(H - h)) / (2 * h)
    np.testing.assert_allclose(jax.grad(fn)(H), fd, rtol=1e-7)
    g0 = jax.grad(lambda H: apparent_modulus(1e9, H, L, 4e-6))(0.0)
    assert np.isfinite(g0) and abs(float(g0)) < 1e-3  # E_f is even in H
    assert jnp.all(jnp.isfinite(jax.grad(lambda H: crimp_averages(H, L).mean_cos)(0.0)))
