"""The dissipative string model of a tendon pulling a mass [P14].

Piovesan & Panza, *A dissipative string model for human tendons*, ASME IDETC 2014
(DETC2014-34304), described in `docs/string.md`. A tendon string
with fluid damping (first transverse mode `X1`) pulls a mass `M` (longitudinal
position `X2`); the muscle commands the extension `z0(t) = Z cos(2 pi f t)`.
"""

from __future__ import annotations

import jax.numpy as jnp

from .._internal._validate import check_choice
from ._params import StringParams

FORCINGS = ("additive", "parametric")


def muscle_command(params: StringParams, freq, t):
    """Muscle extension `z0(t) = Z cos(2 pi f t)` (m) [P14, eq. 16]."""
    return params.Z * jnp.cos(2 * jnp.pi * freq * t)


def vector_field(t, y, args):
    """Right-hand side of the first-order string model [P14, eq. 17].

    State `y = (X1, X2, X3, X4) = (X1, X2, X1', X2')`:

        X1' = X3
        X2' = X4
        X3' = -beta X3 - alpha X2 X1 - alpha W X1^3 - alpha z0          (additive)
        X3' = -beta X3 - alpha (z0 + X2 + W X1^2) X1                    (parametric)
        X4' = -omega_n^2 X2 - omega_n^2 W X1^2

    The additive form is eqs. 15/17 as printed; the parametric form keeps `z0` inside
    the tension as derived in eq. 14 (see `docs/string.md#forcing-additive-or-parametric`).

    **Arguments:**

    - `t`: time (s).
    - `y`: state, shape `(4,)`.
    - `args`: `(params, freq, forcing)` with `params` a `StringParams`, `freq` the
      forcing frequency (Hz) and `forcing` `"additive"` or `"parametric"`.

    **Returns:** `dy/dt`, shape `(4,)`.

    **Raises:** `ValueError` for an unknown `forcing`.
    """
    params, freq, forcing = args
    check_choice("forcing", forcing, FORCINGS)
    x1, x2, x3, x4 = y[0], y[1], y[2], y[3]
    alpha, beta, W, wn2 = params.alpha, params.beta, params.W, params.omega_n2
    z0 = muscle_command(params, freq, t)
    if forcing == "additive":
        dx3 = -beta * x3 - alpha * x2 * x1 - alpha * W * x1**3 - alpha * z0
    else:
        dx3 = -beta * x3 - alpha * (z0 + x2 + W * x1**2) * x1
    dx4 = -wn2 * x2 - wn2 * W * x1**2
    return jnp.stack([x3, x4, dx3, dx4])
