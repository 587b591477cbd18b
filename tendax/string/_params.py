"""Parameters of the dissipative string model [P14, Table 1]."""

from __future__ import annotations

import math

import jax.numpy as jnp
from jaxtyping import ArrayLike

from .._internal._params import Params, param


class StringParams(Params):
    """Parameters of the dissipative string model [P14, Table 1].

    The defaults are the human-tendon values of [P14, Table 1]. Every field may be a
    scalar or an array with a leading batch axis `B`: `tendax.string.sweep` (and
    every other entry point) then maps over that axis, sharing the scalar fields.
    Values are SI; one far outside its typical range warns (`tendax.UnitWarning`).
    """

    d_T: ArrayLike = param(0.003, unit="m", domain="positive", typical=(1e-4, 0.05))
    """Tendon diameter (m)."""
    L: ArrayLike = param(0.15, unit="m", domain="positive", typical=(5e-3, 1.0))
    """Tendon length (m)."""
    M: ArrayLike = param(2.0, unit="kg", domain="positive", typical=(1e-3, 500.0))
    """Mass of bones and teguments pulled by the tendon (kg)."""
    rho: ArrayLike = param(1000.0, unit="kg/m^3", domain="positive", typical=(300.0, 3000.0))
    """Tendon density (kg/m^3)."""
    E: ArrayLike = param(20e6, unit="Pa", domain="positive", typical=(1e5, 5e9))
    """Young's modulus of the tendon (Pa)."""
    eta: ArrayLike = param(20e7, unit="N s/m^2", domain="nonnegative", typical=(1e3, 1e13))
    """Distributed fluid damping (N s/m^2), printed `20e07` in [P14, Table 1]."""
    Z: ArrayLike = param(0.01, unit="m", domain="real", typical=(1e-6, 0.1))
    """Amplitude of the muscle command `z0 = Z cos(2 pi f t)` (m) [P14, eq. 16]."""

    @classmethod
    def human_tendon(cls, **overrides) -> StringParams:
        """The human-tendon set of [P14, Table 1] (the defaults); `overrides` replace
        fields, e.g. `StringParams.human_tendon(E=25e6)`."""
        return cls(**overrides)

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
