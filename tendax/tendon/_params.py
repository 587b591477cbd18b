"""Parameters of the multiscale tendon law [M12, Table 1] and its presets."""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike

from .._internal._params import Params, param
from ._collagen import AbstractCollagen, ConstantCollagen


class TendonParams(Params):
    """Parameters of the multiscale tendon law [M12, Table 1]; defaults: cat soleus.

    Every float field may be a scalar or an array with a leading batch axis (a batch
    of parameter sets); `stress_strain` and friends then map over the batch. Values
    are SI (m, Pa): one far outside its typical range warns (`tendax.UnitWarning`),
    e.g. `r_f = 4.0` meant as 4 µm.
    """

    r_a: ArrayLike = param(0.075, unit="-", domain="nonnegative", typical=(1e-3, 0.5))
    """Crimp aspect ratio `H_o / L_o` (-), Yamamoto et al. (2007) [M12, Table 1]."""
    L_o: ArrayLike = param(200e-6, unit="m", domain="positive", typical=(1e-6, 2e-3))
    """Crimp period (chord of one period at rest) (m), Hansen et al. (2002)."""
    r_f: ArrayLike = param(4e-6, unit="m", domain="positive", typical=(1e-8, 1e-4))
    """Collagen fiber radius (m), Kannus (2000)."""
    E_hat: ArrayLike = param(1e9, unit="Pa", domain="positive", typical=(1e6, 1e11))
    """Collagen modulus `Ê` (Pa), Fung (1981)."""
    V_f: ArrayLike = param(0.5, unit="-", domain="fraction", typical=(1e-2, 1.0))
    """Collagen volume fraction (-), Sasaki & Odajima (1996)."""
    E_m: ArrayLike = param(1e6, unit="Pa", domain="positive", typical=(1e2, 1e9))
    """Matrix modulus (Pa) [M12, Table 1]."""
    x_o: ArrayLike = param(0.055, unit="m", domain="positive", typical=(1e-3, 1.0))
    """Tendon rest length (m), Rack & Westbury (1984)."""
    A_t: ArrayLike = param(2.4e-6, unit="m^2", domain="positive", typical=(1e-9, 1e-2))
    """Tendon cross-section area (m^2), Rack & Westbury (1984)."""
    eta_t: ArrayLike = param(4.0, unit="N s/m", domain="nonnegative", typical=(1e-4, 1e5))
    """Kelvin--Voigt dashpot (N s/m): the middle of the 2--6 N s/m that gives the
    physiological 10--30 % hysteresis in [M12, Fig. 3b] (Table 1 has no value)."""
    collagen: AbstractCollagen = eqx.field(default_factory=ConstantCollagen)
    """Collagen material law (`ConstantCollagen()`: `E_c = Ê`, the [M12] default)."""

    @classmethod
    def cat_soleus(cls, **overrides) -> TendonParams:
        """Cat soleus tendon, [M12, Table 1] (the defaults); `overrides` replace fields."""
        return cls(**overrides)

    @classmethod
    def human_patellar(cls, **overrides) -> TendonParams:
        """Human patellar tendon, [M12, Table 1]: `L_o` 100 µm, `r_f` 10 µm (Yahia &
        Drouin 1988), `Ê` 2.5 GPa, `x_o` 48 mm, `A_t` 84 mm^2 (Maganaris et al. 2004)."""
        base = dict(L_o=100e-6, r_f=10e-6, E_hat=2.5e9, x_o=0.048, A_t=84.0e-6)
        return cls(**{**base, **overrides})

    @classmethod
    def slides_tendon(cls, **overrides) -> TendonParams:
        """The tendon set of M. Marino's lecture slides on [M12]: `L_o` 240 µm
        (Hansen et al. 2002), `H_o` 10.8 µm (`r_a = 0.045`, Maceri et al. 2009),
        `r_f` 4 µm (Kannus 2000), `V_f` 50 % (Silver et al. 2001), `E_m` 1 MPa
        (Lavagnino et al. 2008). `Ê` 1 GPa is **assumed** inside the slides'
        0.1--40 GPa (Fratzl 2008); `x_o`, `A_t` (not given) are the cat soleus ones."""
        base = dict(r_a=10.8 / 240.0, L_o=240e-6, r_f=4e-6, E_hat=1e9)
        return cls(**{**base, **overrides})

    @property
    def crimp_amplitude_o(self):
        """Rest crimp amplitude `H_o = r_a L_o` (m)."""
        return jnp.asarray(self.r_a) * self.L_o

    @property
    def toe_strain(self):
        """Toe-region extent `eps*_f = pi^2 r_a^2` (-) [M12, eq. 2]."""
        return math.pi**2 * jnp.asarray(self.r_a) ** 2

    def check(self) -> TendonParams:
        """Check every field and the collagen law; return the (guarded) Module.

        **Raises:** `ValueError` naming a bad field, or a collagen law that is not a
        `tendax.tendon.AbstractCollagen`.
        """
        if not isinstance(self.collagen, AbstractCollagen):
            raise ValueError("TendonParams.collagen must be a tendax.tendon.AbstractCollagen "
                             "(ConstantCollagen, WormLikeChainCollagen, or your subclass "
                             f"implementing modulus(strain, E_hat)); got "
                             f"{type(self.collagen).__name__}.")
        return super().check()
