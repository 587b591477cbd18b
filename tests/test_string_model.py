"""The string model's coefficients and vector field against hand-computed values [P14]."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

import tendax
from tendax.string import StringParams, vector_field


def test_table1_coefficients():
    # MODELS.md §1 table: W, omega_n^2, beta, alpha, A_T (4-5 significant digits).
    p = StringParams.human_tendon()
    np.testing.assert_allclose(p.A_T, 7.0686e-6, rtol=1e-4)
    np.testing.assert_allclose(p.W, 16.449, rtol=1e-4)
    np.testing.assert_allclose(p.omega_n2, 471.24, rtol=1e-5)
    np.testing.assert_allclose(math.sqrt(p.omega_n2) / (2 * math.pi), 3.455, rtol=1e-3)
    np.testing.assert_allclose(p.beta, 1.2732e7, rtol=1e-4)
    np.testing.assert_allclose(p.alpha, 5.8487e7, rtol=1e-4)


@pytest.mark.parametrize("forcing", ["additive", "parametric"])
def test_vector_field_hand_values(forcing):
    p = StringParams()
    y = jnp.array([0.01, -0.002, 0.3, -0.04])
    t, f = 0.3, 1.5
    x1, x2, x3, x4 = 0.01, -0.002, 0.3, -0.04
    A = math.pi * 0.003**2 / 4
    alpha = math.pi**2 * 20e6 / (1000 * 0.15**3)
    beta = 20e7 * 0.003 * 0.15 / (1000 * A)
    W = math.pi**2 / (4 * 0.15)
    wn2 = 20e6 * A / (0.15 * 2.0)
    z0 = 0.01 * math.cos(2 * math.pi * f * t)
    if forcing == "additive":
        dx3 = -beta * x3 - alpha * x2 * x1 - alpha * W * x1**3 - alpha * z0
    else:
        dx3 = -beta * x3 - alpha * (z0 + x2 + W * x1**2) * x1
    dx4 = -wn2 * x2 - wn2 * W * x1**2
    got = vector_field(t, y, (p, f, forcing))
    np.testing.assert_allclose(got, [x3, x4, dx3, dx4], rtol=1e-13)


def test_unknown_forcing_raises():
    with pytest.raises(ValueError, match="forcing"):
        vector_field(0.0, jnp.zeros(4), (StringParams(), 1.0, "multiplicative"))


def test_public_surface():
    assert tendax.string.StringParams is tendax.StringParams
    assert isinstance(tendax.__version__, str)
