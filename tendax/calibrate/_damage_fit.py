"""Calibrating the fibril failure law to a stress--strain curve to rupture.

The damaged tendon law (`tendax.tendon.damage_curve`, `docs/tendon.md`, "Damage, yield
and rupture") on its loading path, compared with measured stresses at measured strains:
the residuals `(sigma_t(eps_i) - sigma_i) / s`, with `s` the noise level (or the RMS of the
stresses). The params of the fit are a `DamagedTendon`, the tendon and its failure
distribution in one Module, so `free` names fields of either, dotted:
`"failure.scale"`, `"failure.shape"`, `"tendon.E_hat"`. Forward-mode solves (`jax.linearize`
columns, a handful of parameters), as `TendonResiduals`.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._fit import fit
from ._residuals import AbstractResiduals

FAILURE_FREE = ("failure.scale", "failure.shape")
"""The default free fields of `fit_failure`: the Weibull scale and shape."""


class DamagedTendon(eqx.Module):
    """A tendon and its fibril failure distribution, the params Module of a damage fit."""

    tendon: eqx.Module
    """A `tendax.tendon.TendonParams`."""
    failure: eqx.Module
    """A fibril failure distribution (`WeibullFailure`, `GaussianFailure`,
    `YieldingFailure`)."""


@dataclasses.dataclass(frozen=True)
class DamageResiduals(AbstractResiduals):
    """Scaled residuals of the damaged law on its loading path: `(sigma_t(eps) - y) /
    scale` with `data = {"x": strains (-), "y": stresses (Pa), "scale": (Pa)}` and the
    params a `DamagedTendon`; forward-mode solves."""

    rtol: float = 1e-8
    atol: float = 1e-10
    jac_mode = "forward"

    def observed(self, data):
        """The scaled observations in the layout of the residuals."""
        return data["y"] / data["scale"]

    def predict(self, params: DamagedTendon, data):
        """Model stress `sigma_t` (Pa) at the strains `data["x"]`."""
        from ..tendon import damage_curve

        return damage_curve(params.tendon, params.failure, data["x"], rtol=self.rtol,
                            atol=self.atol, adjoint="forward", throw=False).sigma_t

    def __call__(self, params, data):
        return (self.predict(params, data) - data["y"]) / data["scale"]


def damage_data(strain, stress, *, noise=None) -> dict:
    """The data pytree of `DamageResiduals` from strains (-) and stresses (Pa).

    **Raises:** `ValueError` for arrays that are not 1-D of one length >= 2, not finite,
    strains given in percent (any >= 1), or `noise <= 0`.
    """
    x, y = (np.asarray(v, dtype=float) for v in (strain, stress))
    if x.ndim != 1 or x.shape != y.shape or x.size < 2:
        raise ValueError(f"strain and stress must be 1-D arrays of one length >= 2, got "
                         f"shapes {x.shape} and {y.shape}.")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("strain and stress must be finite (no NaN/inf).")
    if np.any(np.abs(x) >= 1):
        raise ValueError(f"strains are fractions (0.05 is 5 %), got max {float(x.max())!r}: "
                         "divide percent by 100.")
    if noise is not None:
        if not np.all(np.asarray(noise) > 0):
            raise ValueError(f"noise (the stress noise level, Pa) must be > 0, got {noise!r}.")
        scale = float(noise)
    else:
        scale = float(np.sqrt(np.mean(y**2)))
    return {"x": jnp.asarray(x), "y": jnp.asarray(y), "scale": jnp.asarray(scale)}


def fit_failure(strain, stress, tendon, failure, *, free=FAILURE_FREE, noise=None,
                rtol: float = 1e-8, atol: float = 1e-10, **kwargs):
    """Fit the fibril failure law (and any tendon field) to a stress--strain curve to rupture.

    Minimises `0.5 sum(((sigma_t(eps_i) - sigma_i) / s)^2)` over the `free` fields of
    `DamagedTendon(tendon, failure)` with `tendax.calibrate.fit` (L-BFGS, Gauss--Newton
    covariance, goodness-of-fit verdict). With `noise` the residuals are in noise units
    and the verdict is a chi-square test; the standard errors then need no rescaling.

    **Arguments:**

    - `strain`, `stress`: the measured curve, 1-D, strains as fractions, stresses in Pa.
    - `tendon`, `failure`: the start (`TendonParams`, a failure distribution).
    - `free`: fields to fit, dotted (default the Weibull `failure.scale`, `failure.shape`;
      add e.g. `"tendon.E_hat"`).
    - `noise`: the stress noise level (Pa), or None (scale by the RMS stress).
    - `rtol`, `atol`: tolerances of the strain ODE.
    - `kwargs`: passed to `tendax.calibrate.fit` (`steps`, `progress`, ...).

    **Returns:** a `FitResult` whose `params` is the fitted `DamagedTendon`.

    **Raises:** `ValueError` as `damage_data` and `fit` (an unknown free field, ...).
    """
    data = damage_data(strain, stress, noise=noise)
    kwargs.setdefault("noise_known", noise is not None)
    return fit(DamageResiduals(rtol=rtol, atol=atol), DamagedTendon(tendon, failure), data,
               free=free, **kwargs)
