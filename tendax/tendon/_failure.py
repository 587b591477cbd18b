"""Fibril failure distributions of the damaged tendon law (`tendax.tendon.damage_curve`).

Every collagen fibril of the [M12] law breaks when its own material strain `eps_c`
(the mean axial strain of the collagen, `StressStrain.collagen_strain`) first reaches a
failure strain `u`. The failure strains of the fibrils of a tendon are spread with a
density `p(u)` on `u >= 0`; the **broken fraction** at collagen strain `e` is its
cumulative distribution

    D(e) = int_0^e p(u) du,        S(e) = 1 - D(e)   (the surviving fraction)

as in the recruitment-plus-failure models of Hurschler, Loitz-Ramage & Vanderby (1997,
J Biomech Eng 119:392, a Weibull distribution) and Gregory, Hazel & Shearer (2021,
J Mech Behav Biomed Mater 122:104665, a distribution of fibril rupture stretches).
Two distributions are provided, both `equinox.Module`s with the methods `broken(e)`,
`surviving(e)`, `density(e)` and `quantile(f)`; any Module with those methods plugs into
the damaged law, like the collagen laws of `tendax.tendon.ConstantCollagen`:

    Weibull:   D(e) = 1 - exp(-(e / scale)^shape)
    Gaussian:  D(e) = (Phi(z) - Phi(z_0)) / (1 - Phi(z_0)),   z = (e - mean)/std,
               z_0 = -mean/std   (the normal distribution truncated to u >= 0)

Strains are fractions (0.08 is 8 %): a failure strain of 1 (100 %) or more raises, since
collagen fibrils break at material strains of a few to some 20 % (it usually means the
value was given in percent).
"""

from __future__ import annotations

from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr, ndtri
from jaxtyping import ArrayLike

from .._internal._params import Params, check_fields, param
from ._params import TendonParams


def _check_strain_field(module, name: str):
    """Raise for a concrete failure strain >= 1, with the percent hint."""
    value = getattr(module, name)
    if isinstance(value, jax.core.Tracer):
        return
    v = np.asarray(jax.device_get(value), dtype=np.float64)
    if np.any(np.isfinite(v) & (v >= 1)):
        raise ValueError(
            f"{type(module).__name__}.{name} must be a strain fraction in (0, 1), got "
            f"{v.tolist() if v.ndim else float(v)!r}: strains are fractions (0.08 is 8 %), "
            "not percent; collagen fibrils fail at material strains below ~0.3."
        )


class AbstractFibrilFailure(Params):
    """A distribution of fibril failure strains `u >= 0` (the collagen material strain
    at which a fibril breaks). Subclasses define `broken`, `surviving`, `density` and
    `quantile`, elementwise and differentiable in the strain and in every field.

    Concrete field values are checked at construction (`ValueError` naming the field);
    the entry points check again, and guard traced values, with `check()`.
    """

    strain_fields: ClassVar[tuple[str, ...]] = ()
    """The fields that are failure strains (a value >= 1 raises with the percent hint)."""

    def __check_init__(self):
        leaves = jax.tree_util.tree_leaves(self)
        if all(not isinstance(x, jax.core.Tracer) for x in leaves):
            for name in self.strain_fields:
                _check_strain_field(self, name)
            check_fields(self, warn=False)  # the unit warning comes once, from check()

    def check(self):
        """Check every field; return the (guarded) Module.

        **Raises:** `ValueError` naming a bad field (a failure strain given in percent,
        a non-positive shape or width).
        """
        for name in self.strain_fields:
            _check_strain_field(self, name)
        return super().check()

    def broken(self, strain: ArrayLike):
        """Broken fraction `D(e)` (-) at collagen strain `e` (the CDF)."""
        raise NotImplementedError

    def surviving(self, strain: ArrayLike):
        """Surviving fraction `S(e) = 1 - D(e)` (-), accurate in its tail."""
        raise NotImplementedError

    def density(self, strain: ArrayLike):
        """Density `p(e) = dD/de` (-)."""
        raise NotImplementedError

    def quantile(self, fraction: ArrayLike):
        """The collagen strain `e` with `D(e) = fraction`, `0 < fraction < 1`."""
        raise NotImplementedError


class WeibullFailure(AbstractFibrilFailure):
    """Weibull fibril failure strains: `D(e) = 1 - exp(-(e / scale)^shape)`.

    The weakest-link distribution of brittle fibres (Weibull 1951), used for collagen
    fibrils by Hurschler, Loitz-Ramage & Vanderby (1997). Defaults: **assumed** (scale
    4.5 %, shape 6, a relative spread of about 20 %): with `TendonParams.human_patellar()`
    they put the peak stress near 6 % tissue strain. `patellar_fascicle` gives values
    calibrated to Haraldsson et al. (2005).
    """

    strain_fields: ClassVar[tuple[str, ...]] = ("scale",)

    scale: ArrayLike = param(0.045, unit="-", domain="open_fraction", typical=(5e-3, 0.3))
    """Scale `lambda` (-): the collagen strain at which `1 - 1/e` (63 %) of the fibrils
    have failed. Typical 0.02--0.2 (a fraction, not percent)."""
    shape: ArrayLike = param(6.0, unit="-", domain="positive", typical=(0.5, 200.0))
    """Weibull modulus `k` (-): the larger, the narrower (relative spread about
    `1.28 / k`); 3--20 for fibrils. `k -> inf` breaks every fibril at `scale`."""

    def _power(self, strain):
        x = jnp.asarray(strain, dtype=float) / self.scale
        pos = x > 0
        # x^k, with a zero (and finite derivatives in k) at and below x = 0.
        return pos, jnp.where(pos, jnp.where(pos, x, 1.0) ** self.shape, 0.0)

    def broken(self, strain: ArrayLike):
        """`D(e) = 1 - exp(-(e/scale)^shape)`, 0 for `e <= 0`."""
        return -jnp.expm1(-self._power(strain)[1])

    def surviving(self, strain: ArrayLike):
        """`S(e) = exp(-(e/scale)^shape)`."""
        return jnp.exp(-self._power(strain)[1])

    def density(self, strain: ArrayLike):
        """`p(e) = (shape/scale) (e/scale)^(shape-1) exp(-(e/scale)^shape)`, 0 for `e <= 0`."""
        e = jnp.asarray(strain, dtype=float)
        pos, xk = self._power(e)
        safe = jnp.where(pos, e, 1.0)
        return jnp.where(pos, self.shape * xk / safe * jnp.exp(-xk), 0.0)

    def quantile(self, fraction: ArrayLike):
        """`e = scale (-ln(1 - f))^(1/shape)`."""
        return self.scale * (-jnp.log1p(-jnp.asarray(fraction, dtype=float))) ** (1 / self.shape)


class GaussianFailure(AbstractFibrilFailure):
    """Normal fibril failure strains, truncated to `u >= 0`:

        D(e) = (Phi(z) - Phi(z_0)) / (1 - Phi(z_0)),   z = (e - mean)/std,   z_0 = -mean/std

    `Phi` the standard normal CDF (the truncation changes nothing visible for
    `mean >= 3 std`). A Gaussian spread of fibril rupture stretches is one of the
    distributions Gregory, Hazel & Shearer (2021) combine. Defaults: **assumed** (mean
    4.2 %, std 0.8 %): with `TendonParams.human_patellar()` the peak stress is near 6 %
    tissue strain, as with the `WeibullFailure` defaults.
    """

    strain_fields: ClassVar[tuple[str, ...]] = ("mean",)

    mean: ArrayLike = param(0.042, unit="-", domain="open_fraction", typical=(5e-3, 0.3))
    """Mean failure strain `mu` (-) of the untruncated normal. Typical 0.02--0.2."""
    std: ArrayLike = param(0.008, unit="-", domain="positive", typical=(1e-7, 0.1))
    """Standard deviation `s` (-). `s -> 0` breaks every fibril at `mean`."""

    def _z(self, strain):
        return (jnp.asarray(strain, dtype=float) - self.mean) / self.std

    def _kept(self):
        """`1 - Phi(z_0) = Phi(mean/std)`, the mass of the normal on `u >= 0`."""
        return ndtr(jnp.asarray(self.mean) / self.std)

    def broken(self, strain: ArrayLike):
        """`D(e)`, 0 for `e <= 0`."""
        e = jnp.asarray(strain, dtype=float)
        d = (ndtr(self._z(e)) - ndtr(-jnp.asarray(self.mean) / self.std)) / self._kept()
        return jnp.where(e > 0, d, 0.0)

    def surviving(self, strain: ArrayLike):
        """`S(e) = Phi(-z) / Phi(mean/std)`, 1 for `e <= 0`."""
        e = jnp.asarray(strain, dtype=float)
        return jnp.where(e > 0, ndtr(-self._z(e)) / self._kept(), 1.0)

    def density(self, strain: ArrayLike):
        """`p(e) = exp(-z^2/2) / (sqrt(2 pi) std Phi(mean/std))`, 0 for `e < 0`."""
        e = jnp.asarray(strain, dtype=float)
        z = self._z(e)
        p = jnp.exp(-0.5 * z**2) / (jnp.sqrt(2 * jnp.pi) * self.std * self._kept())
        return jnp.where(e >= 0, p, 0.0)

    def quantile(self, fraction: ArrayLike):
        """`e = mean - std Phi^-1((1 - f) Phi(mean/std))` (from the survival side)."""
        f = jnp.asarray(fraction, dtype=float)
        return self.mean - self.std * ndtri((1 - f) * self._kept())


def require_failure(failure) -> AbstractFibrilFailure:
    """`failure.check()`; `TypeError` unless it is a fibril failure distribution (an
    `AbstractFibrilFailure`, the interface the damage solves call)."""
    if not isinstance(failure, AbstractFibrilFailure):
        raise TypeError(
            f"failure must be a fibril failure distribution (an AbstractFibrilFailure: "
            f"WeibullFailure, GaussianFailure, YieldingFailure, or your own subclass), got "
            f"{type(failure).__name__}. Check the order of the arguments."
        )
    return failure.check()


#: Human patellar tendon fascicles (Haraldsson et al. 2005): the collagen modulus `E_hat`
#: (Pa) and the Weibull failure strains fitted to the mean yield strain, yield stress and
#: peak stress of each region, on `TendonParams.human_patellar()` otherwise.
HARALDSSON_2005 = {
    "anterior": {"E_hat": 2.92e9, "scale": 0.0731, "shape": 8.59},
    "posterior": {"E_hat": 1.20e9, "scale": 0.0800, "shape": 14.7},
}


def patellar_fascicle(region: str = "anterior"):
    """A human patellar tendon fascicle and its fibril failure, calibrated to
    Haraldsson et al., J Appl Physiol 98 (2005) 1006 (mean +- SD of the fascicles):

    | region | yield strain | yield stress | peak stress |
    |---|---|---|---|
    | anterior | 6.8 +- 1.0 % | 56.6 +- 10.4 MPa | 76.0 +- 9.5 MPa |
    | posterior | 8.7 +- 1.4 % | 31.6 +- 2.9 MPa | 38.5 +- 3.9 MPa |

    `TendonParams.human_patellar()` with the collagen modulus `E_hat` and a
    `WeibullFailure` (`scale`, `shape`) fitted to the three means (three parameters, three
    numbers: a calibration, not a validation; `HARALDSSON_2005`). Yield is read as the
    point of largest loading tangent `E_t` (the end of the linear region, where fibril
    failure starts to soften the tendon), a **project decision**; the peak stress is the
    maximum of `sigma_t` (`damage_curve`).

    **Arguments:** `region`: `"anterior"` or `"posterior"`.

    **Returns:** `(TendonParams, WeibullFailure)`.

    **Raises:** `ValueError` for another region.
    """
    if region not in HARALDSSON_2005:
        raise ValueError(f"region must be one of {sorted(HARALDSSON_2005)}, got {region!r}.")
    fit = HARALDSSON_2005[region]
    return (
        TendonParams.human_patellar(E_hat=fit["E_hat"]),
        WeibullFailure(scale=fit["scale"], shape=fit["shape"]),
    )
