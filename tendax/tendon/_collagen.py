"""Collagen material laws: the modulus `E_c` of the fiber material [M12 §2.1].

A law is an `AbstractCollagen`: its method `modulus(strain, E_hat)` returns the
tangent modulus `E_c` (Pa) at the collagen *material* strain `strain` (the mean
axial stretch of the fiber material, not the chord strain: while the fiber is
crimped it barely stretches). `E_hat` is the collagen modulus of [M12, Table 1].
Any subclass plugs into `TendonParams(collagen=...)`; its float fields are
differentiable parameters like the others.
"""

from __future__ import annotations

import abc

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._internal._params import Params, param

BOLTZMANN = 1.380649e-23
"""Boltzmann constant (J/K), exact in SI 2019."""


class AbstractCollagen(Params):
    """A collagen material law (abstract: implement `modulus`)."""

    @abc.abstractmethod
    def modulus(self, strain: ArrayLike, E_hat: ArrayLike):
        """Tangent modulus `E_c` (Pa) at collagen material strain `strain` (-), given
        the [M12] collagen modulus `E_hat` (Pa)."""


class ConstantCollagen(AbstractCollagen):
    """`E_c = E_hat`: the default law of [M12] (Table 1 gives one modulus).

    With it the straight-fiber response is the linear upper bound of [M12, eq. 11].
    """

    def modulus(self, strain: ArrayLike, E_hat: ArrayLike):
        """`E_c = E_hat` (Pa) at every strain."""
        return jnp.asarray(E_hat) * jnp.ones_like(jnp.asarray(strain, dtype=float))


class WormLikeChainCollagen(AbstractCollagen):
    """Entropic kink straightening in series with backbone stretching (reconstruction).

        1/E_c = 1/E_s(eps) + 1/E_hat
        E_s   = rho_o k_B T / (l_p A_m) * ( 1 / (2 (1 - rho)^3) + 1 ),  rho = rho_o (1 + eps)

    `E_s` is the tangent of the Marko--Siggia (1995) worm-like-chain force
    `F(rho) = k_B T / l_p [1/(4 (1-rho)^2) - 1/4 + rho]` divided by the molecular
    area, with `rho` the end-to-end / contour ratio (`docs/tendon.md#collagen-material-law`;
    the [M12] lecture slides derive the molecular tangent modulus from it). The
    contour length cancels from the tangent modulus with respect to the strain
    `eps = r / r_o - 1`, so it is not a parameter. For `rho >= 1` the kinks are gone
    and `E_c = E_hat`; `(1 - rho)^3` is clipped at 0, which keeps `E_c` twice
    continuously differentiable there. `E_c` rises from `E_s(0) E_hat/(E_s(0) +
    E_hat)` at zero strain to `E_hat`: a heel region on top of the geometric toe.
    """

    persistence_length: ArrayLike = param(
        14.5e-9, unit="m", domain="positive", typical=(1e-10, 1e-6))
    """`l_p` (m): 14.5 nm for the type-I collagen monomer, Sun, Luo, Fertala & An,
    Biochem. Biophys. Res. Commun. 295 (2002) 382--386."""
    molecule_area: ArrayLike = param(
        1.767e-18, unit="m^2", domain="positive", typical=(1e-20, 1e-15))
    """`A_m` (m^2): `pi (0.75 nm)^2` for the 1.5 nm diameter of the triple helix
    (Buehler, PNAS 103 (2006) 12285)."""
    rho_o: ArrayLike = param(0.9, unit="-", domain="fraction", typical=(1e-3, 1.0))
    """End-to-end / contour ratio at zero strain (-), **assumed** (no source in
    [M12]): 0.9 gives `E_s(0) = 75 MPa` and straight kinks at 11 % strain."""
    temperature: ArrayLike = param(310.0, unit="K", domain="positive", typical=(250.0, 350.0))
    """Absolute temperature `T` (K): body temperature, 37 C."""

    def modulus(self, strain: ArrayLike, E_hat: ArrayLike):
        """Series modulus `E_c` (Pa) at collagen material strain `strain`."""
        eps = jnp.asarray(strain, dtype=float)
        rho = self.rho_o * (1 + eps)
        q = jnp.maximum(1 - rho, 0.0) ** 3
        c = self.rho_o * BOLTZMANN * self.temperature / (
            self.persistence_length * self.molecule_area
        )
        # 1/E_s = 2q / (c (1 + 2q)) written without the 1/q pole, so rho >= 1 is finite.
        compliance = 2 * q / (c * (1 + 2 * q)) + 1 / jnp.asarray(E_hat)
        return 1 / compliance

    def check(self) -> WormLikeChainCollagen:
        """Check every field (`rho_o` in (0, 1]); return the (guarded) Module.

        **Raises:** `ValueError` naming a bad field.
        """
        out = super().check()
        if not isinstance(self.rho_o, jax.core.Tracer) and np.any(np.asarray(self.rho_o) <= 0):
            raise ValueError(f"WormLikeChainCollagen.rho_o must lie in (0, 1], got {self.rho_o!r}.")
        return out
