"""Fibril yield before rupture: `YieldingFailure` (`docs/tendon.md`, "Fibril yield").

Gregory, Hazel & Shearer (2021, J Mech Behav Biomed Mater 122:104665) split the stress of
a collagen fibril into an elastic and a plastic part and give the fibril yield strains and
rupture strains each a distribution of their own. tendax adds that to the brittle fibrils
of `tendax.tendon._damage` in the variable used there, the collagen material strain `c`
(`StressStrain.collagen_strain`), with a bilinear post-yield fibril (a **project
decision**: the simplest law with one extra number): a fibril that yields at `c = y`
carries, while it is not broken,

    sigma_y(c) = Sigma(c)                               c <= y
               = Sigma(y) + h (Sigma(c) - Sigma(y))     c >  y

with `Sigma(c)` the intact fibril stress (`StressStrain.sigma_f` at the strain where the
collagen strain is `c`) and `h` in [0, 1] the post-yield fraction of the fibril's tangent
(`h = 0`: elastic--perfectly plastic; `h = 1`: no yield, the brittle law exactly).
Yield strains `y` (density `q`, CDF `Y`) and rupture strains `u` (density `p`, survival
`S`) are independent; a fibril that reaches its rupture strain first breaks unyielded.
On the loading path the fibril integral is

    sigma_fib(c) = S(c) int_0^inf q(y) sigma_y(c) dy
                 = S(c) [ Sigma(c) - (1 - h) (Y(c) Sigma(c) - J(c)) ],
    J(c)         = int_0^c q(y) Sigma(y) dy

(`J` is carried as a fourth state of the strain ODE: `dJ/d eps = q(c) Sigma (dc/d eps)`),
and since `d(Y Sigma - J)/d eps = Y E_f`, the loading tangent is

    d sigma_fib / d eps = S E_f (1 - (1 - h) Y) - p (dc/d eps) G,    G = the bracket.

The plastic (permanent) strain of a yielded fibril makes its unloading path depend on
where it yielded, which the one-geometry [M12] law does not carry: the yield is modelled
on the loading path (`damage_curve`, `rupture_strain`, `rupture_force`, `tendax.grid`),
and `damage_cycle` refuses a `YieldingFailure`.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike

from .._internal._params import param
from ._failure import AbstractFibrilFailure, GaussianFailure, WeibullFailure


def _default_yielding():
    return GaussianFailure(mean=0.03, std=0.005)


class YieldingFailure(AbstractFibrilFailure):
    """Fibrils that yield, then rupture: a rupture distribution, a yield distribution and
    the post-yield tangent fraction `hardening` (module docstring; Gregory, Hazel &
    Shearer 2021 for the two distributions). `broken`, `surviving`, `density` and
    `quantile` are the rupture distribution's, so the damage `D` and the rupture point
    are those of `rupture`; the yield changes the stress the unbroken fibrils carry.

    Defaults: **assumed** (rupture `WeibullFailure()`, yield Gaussian at 3.0 +- 0.5 %
    collagen strain, perfectly plastic).
    """

    rupture: AbstractFibrilFailure = eqx.field(default_factory=WeibullFailure)
    """Distribution of the fibril rupture strains (collagen strain, -)."""
    yielding: AbstractFibrilFailure = eqx.field(default_factory=_default_yielding)
    """Distribution of the fibril yield strains (collagen strain, -): `broken(c)` is read
    as the fraction of fibrils yielded at `c`."""
    hardening: ArrayLike = param(0.0, unit="-", domain="fraction", typical=(0.0, 1.0))
    """Post-yield tangent of a fibril as a fraction `h` of its elastic tangent (-):
    0 elastic--perfectly plastic, 1 no yield."""

    def broken(self, strain: ArrayLike):
        """Broken (ruptured) fraction `D(c)` of the rupture distribution."""
        return self.rupture.broken(strain)

    def surviving(self, strain: ArrayLike):
        """Unbroken fraction `S(c)` of the rupture distribution."""
        return self.rupture.surviving(strain)

    def density(self, strain: ArrayLike):
        """Rupture density `p(c)`."""
        return self.rupture.density(strain)

    def quantile(self, fraction: ArrayLike):
        """The collagen strain at which `fraction` of the fibrils has ruptured."""
        return self.rupture.quantile(fraction)

    def yielded(self, strain: ArrayLike):
        """Yielded fraction `Y(c)` (-), broken or not."""
        return self.yielding.broken(strain)

    def carried(self, sigma_f, J, strain):
        """`G = Sigma - (1 - h) (Y Sigma - J)` (Pa): the mean stress of the unbroken
        fibrils, from the intact stress `sigma_f`, the yield integral `J` (Pa) and the
        collagen strain."""
        return sigma_f - (1 - self.hardening) * (self.yielded(strain) * sigma_f - J)

    def tangent_factor(self, strain):
        """`1 - (1 - h) Y(c)`: `d G / d eps = E_f` times this."""
        return 1 - (1 - self.hardening) * self.yielded(strain)


def yield_rate(fail: AbstractFibrilFailure, sigma_f_hat, collagen_strain, collagen_rate):
    """`dJ/dt / Ê = q(c) (sigma_f/Ê) dc/dt` (0 for a brittle `fail`)."""
    if not isinstance(fail, YieldingFailure):
        return jnp.zeros_like(sigma_f_hat)
    return fail.yielding.density(collagen_strain) * sigma_f_hat * collagen_rate
