"""The dissipative string model of a tendon pulling a mass [P14].

Piovesan & Panza, *A dissipative string model for human tendons*, ASME IDETC 2014
(DETC2014-34304), cleaned in `../shared/spec/MODELS.md` §1. A tendon string
with fluid damping (first transverse mode `X1`) pulls a mass `M` (longitudinal
position `X2`); the muscle commands the extension `z0(t) = Z cos(2 pi f t)`.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike

from .._internal._validate import check_choice, check_module_fields

FORCINGS = ("additive", "parametric")


class StringParams(eqx.Module):
    """Parameters of the dissipative string model [P14, Table 1].

    The defaults are the human-tendon values of [P14, Table 1]. Every field may be a
    scalar or an array with a leading batch axis (for `tendax.string.sweep`).
    """

    d_T: ArrayLike = 0.003
    """Tendon diameter (m)."""
    L: ArrayLike = 0.15
    """Tendon length (m)."""
    M: ArrayLike = 2.0
    """Mass of bones and teguments pulled by the tendon (kg)."""
    rho: ArrayLike = 1000.0
    """Tendon density (kg/m^3)."""
    E: ArrayLike = 20e6
    """Young's modulus of the tendon (Pa)."""
    eta: ArrayLike = 20e7
    """Distributed fluid damping (N s/m^2), printed `20e07` in [P14, Table 1]."""
    Z: ArrayLike = 0.01
    """Amplitude of the muscle command `z0 = Z cos(2 pi f t)` (m) [P14, eq. 16]."""

    @classmethod
    def human_tendon(cls) -> StringParams:
        """The human-tendon set of [P14, Table 1] (the defaults)."""
        return cls()

    @property
    def A_T(self):
        """Cross-section `pi d_T^2 / 4` (m^2); 7.0686e-6 for Table 1."""
        return math.pi * jnp.asarray(self.d_T) ** 2 / 4

    @property
    def W(self):
        """Curvature module `W = pi^2 / (4 L)` (1/m) [P14, eq. 13]."""
        return math.pi**2 / (4 * jnp.asarray(self.L))

    @property
    def omega_n2(self):
        """Squared longitudinal natural frequency `E A_T / (L M)` (1/s^2) [P14, eq. 13]."""
        return self.E * self.A_T / (self.L * self.M)

    @property
    def beta(self):
        """Transverse damping rate `eta d_T L / (rho A_T)` (1/s) [P14, eq. 13]."""
        return self.eta * self.d_T * self.L / (self.rho * self.A_T)

    @property
    def alpha(self):
        """Tension coefficient `pi^2 E / (rho L^3)` (1/(m s^2)) [P14, eq. 11]."""
        return math.pi**2 * self.E / (self.rho * jnp.asarray(self.L) ** 3)

    def check(self) -> StringParams:
        """Raise `ValueError` for a non-positive or NaN parameter; return `self`."""
        check_module_fields(
            self,
            {
                "d_T": "positive",
                "L": "positive",
                "M": "positive",
                "rho": "positive",
                "E": "positive",
                "eta": "nonnegative",
                "Z": "finite",
            },
        )
        return self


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
    the tension as derived in eq. 14 (see `../shared/spec/MODELS.md` §1).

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
