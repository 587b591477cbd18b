"""Crimped collagen-fiber geometry: arc averages and the apparent modulus [M12 eq. 3].

One period of the fiber centre line is the sinusoid `f(x) = H sin(2 pi x / L_c)`
over the chord `L_c` (`docs/tendon.md#apparent-fiber-modulus`). With `theta = 2 pi x / L_c`,
`k = 2 pi H / L_c` (the crimp slope amplitude) and `g(theta) = sqrt(1 + k^2 cos^2
theta) = ds/dx`, the averages along the arc `<q> = (1/l) int q ds` are

    l         = L_c mean(g)                      (arc length of one period)
    <cos a>   = L_c / l        = 1 / mean(g)
    <cos^2 a> = mean(1/g) / mean(g)
    <f^2>     = H^2 mean(sin^2(theta) g) / mean(g)

where `mean` is the average over one period in `theta`. The integrands are smooth
and periodic (analytic in a strip of half-width `asinh(1/k)`), so the rectangle
rule on `n` equispaced points converges like `exp(-n asinh(1/k))`: `n = 64`
reaches machine precision for aspect ratios `H / L_c` up to about 0.25.
"""

from __future__ import annotations

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike

N_QUADRATURE = 64
"""Quadrature points over one crimp period (machine precision for `H/L_c <= 0.25`)."""


class CrimpAverages(eqx.Module):
    """Arc-length averages over one crimp period [M12 eq. 3]."""

    arc_length: Array
    """Arc length `l` of one period (m); `L_c (2/pi) E(-k^2)` in closed form."""
    mean_cos: Array
    """`<cos a> = L_c / l`, `a` the angle between the tangent and the chord."""
    mean_cos2: Array
    """`<cos^2 a>`, the axial-compliance average."""
    mean_f2: Array
    """`<f^2>` (m^2), the bending-compliance average (`H^2/2` for small crimp)."""


def _nodes(n: int):
    return 2 * math.pi * jnp.arange(n) / n


@functools.partial(jax.jit, static_argnames="n")
def crimp_averages(
    amplitude: ArrayLike, chord: ArrayLike, *, n: int = N_QUADRATURE
) -> CrimpAverages:
    """Averages of a sinusoidal fiber `f(x) = H sin(2 pi x / L_c)` along its arc.

    Rectangle rule on `n` equispaced points of one period (spectrally accurate for a
    smooth periodic integrand; see the module docstring). Jittable, differentiable
    (also at `H = 0`), and broadcasting over `amplitude` and `chord`.

    **Arguments:**

    - `amplitude`: crimp amplitude `H` (m), >= 0.
    - `chord`: chord length of one period `L_c` (m), > 0.
    - `n`: quadrature points (static).

    **Returns:** a `CrimpAverages`.
    """
    H = jnp.asarray(amplitude, dtype=float)
    L = jnp.asarray(chord, dtype=float)
    theta = _nodes(n)
    k = (2 * math.pi * H / L)[..., None]
    g = jnp.sqrt(1 + (k * jnp.cos(theta)) ** 2)
    mean_g = jnp.mean(g, axis=-1)
    return CrimpAverages(
        arc_length=L * mean_g,
        mean_cos=1 / mean_g,
        mean_cos2=jnp.mean(1 / g, axis=-1) / mean_g,
        mean_f2=H**2 * jnp.mean(jnp.sin(theta) ** 2 * g, axis=-1) / mean_g,
    )


def arc_length(amplitude: ArrayLike, chord: ArrayLike, *, n: int = N_QUADRATURE):
    """Arc length of one crimp period (m), `L_c (2/pi) E(i 2 pi H/L_c)` [M12 §2.1].

    Close to `L_c (1 + pi^2 (H/L_c)^2)` for small crimp, which gives the toe extent
    `eps*_f = pi^2 r_a^2` of [M12, eq. 2].
    """
    return crimp_averages(amplitude, chord, n=n).arc_length


def compliance_factor(averages: CrimpAverages, fiber_radius: ArrayLike):
    """`<cos^2 a> + 4 <f^2> / r_f^2`: axial plus bending compliance of [M12, eq. 3]."""
    return averages.mean_cos2 + 4 * averages.mean_f2 / jnp.asarray(fiber_radius) ** 2


@functools.partial(jax.jit, static_argnames="n")
def apparent_modulus(
    collagen_modulus: ArrayLike,
    amplitude: ArrayLike,
    chord: ArrayLike,
    fiber_radius: ArrayLike,
    *,
    n: int = N_QUADRATURE,
):
    """Apparent along-the-chord fiber modulus [M12, eq. 3].

        E_f = E_c <cos a> / ( <cos^2 a> + 4 <f^2> / r_f^2 )

    from complementary energy of a crimped beam under a chord force: axial
    compliance `<cos^2 a>/(E_c A)` plus bending compliance `<f^2>/(E_c I)`, with
    `A/I = 4/r_f^2`. A straight fiber (`H = 0`) gives `E_f = E_c`.

    **Arguments:**

    - `collagen_modulus`: collagen material modulus `E_c` (Pa).
    - `amplitude`: crimp amplitude `H` (m); `chord`: period chord `L_c` (m).
    - `fiber_radius`: fiber radius `r_f` (m).

    **Returns:** `E_f` (Pa), broadcast over the inputs.
    """
    av = crimp_averages(amplitude, chord, n=n)
    return jnp.asarray(collagen_modulus) * av.mean_cos / compliance_factor(av, fiber_radius)
