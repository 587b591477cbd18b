"""Parameters of the Hill-type muscle [M12, Table 2]."""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import ArrayLike

from .._internal._params import param
from . import _hill
from ._activation import activation_rate
from ._interface import AbstractMuscle


class MuscleParams(AbstractMuscle):
    """Parameters of the Hill-type muscle [M12, Table 2] (cat soleus defaults).

    Every field may be a scalar or an array with a leading batch axis (a batch of
    muscles); `fixed_end_contraction` then maps over it. Values are SI (N, m, s):
    one far outside its typical range warns (`tendax.UnitWarning`), e.g.
    `l_opt = 40.8` meant as 40.8 mm. `l_o` (length at `t = 0`) equals `l_opt` in
    [M12] §4.1.
    """

    F_max: ArrayLike = param(36.0, unit="N", domain="positive", typical=(1e-3, 1e5))
    """Isometric maximum force at full activation (N)."""
    A_m: ArrayLike = param(1.33e-6, unit="m^2", domain="positive", typical=(1e-9, 1e-1))
    """Muscle cross-section (m^2); reported, not used by the FEC equations."""
    l_opt: ArrayLike = param(0.0408, unit="m", domain="positive", typical=(1e-3, 0.6))
    """Optimal length, where `f_l = 1` (m)."""
    l_o: ArrayLike = param(0.0408, unit="m", domain="positive", typical=(1e-3, 0.6))
    """Rest (initial) length `l(0)` (m); the passive force starts there [M12, eq. 16]."""
    eta_m: ArrayLike = param(8.0, unit="N s/m", domain="nonnegative", typical=(1e-4, 1e4))
    """Damping of the parallel damper DM (N s/m)."""
    v_m: ArrayLike = param(-0.19, unit="m/s", domain="negative", typical=(1e-3, 50.0))
    """Maximum shortening speed (m/s), negative [M12, eq. 18]."""
    C_s: ArrayLike = param(0.15, unit="-", domain="positive", typical=(1e-3, 10.0))
    """Force-velocity shape constant of shortening (-)."""
    C_l: ArrayLike = param(0.0734, unit="-", domain="positive", typical=(1e-3, 10.0))
    """Force-velocity shape constant of lengthening (-)."""
    C_m: ArrayLike = param(1.5, unit="-", domain="positive", typical=(1e-2, 10.0))
    """Force-velocity asymptote for fast lengthening (-), `f_v -> C_m`."""
    C_sh: ArrayLike = param(0.35, unit="-", domain="positive", typical=(1e-2, 10.0))
    """Width of the Gaussian force-length curve (-) [M12, eq. 17]."""
    C_pe: ArrayLike = param(10.0, unit="-", domain="positive", typical=(1e-2, 100.0))
    """Passive-force exponent (-) [M12, eq. 16]."""
    C_pm: ArrayLike = param(0.55, unit="-", domain="positive", typical=(1e-2, 10.0))
    """Passive strain at which `F_km = F_max` (-) [M12, eq. 16]."""
    T_ne: ArrayLike = param(0.035, unit="s", domain="positive", typical=(1e-5, 10.0))
    """Neural excitation time constant (s) [M12, eq. 13]."""
    T_a: ArrayLike = param(0.01, unit="s", domain="positive", typical=(1e-5, 10.0))
    """Activation time constant (s) [M12, eq. 14]."""

    @classmethod
    def cat_soleus(cls, **overrides) -> MuscleParams:
        """The cat soleus muscle of [M12, Table 2], with `l_o = l_opt` (the defaults);
        `overrides` replace fields, e.g. `MuscleParams.cat_soleus(F_max=40.0)`."""
        return cls(**overrides)

    # -- the muscle-tendon unit's interface (`AbstractMuscle`); parallel-fibered

    def optimal_fiber_length(self):
        """`l_opt` (m)."""
        return self.l_opt

    def fiber_force_parts(self, a, l):
        """`(F_max a f_l(l), F_km(l), eta_m)` [M12, eqs. 15-17]."""
        return (self.F_max * a * _hill.force_length(self, l), _hill.passive_force(self, l),
                self.eta_m)

    def force_velocity_multiplier(self, v, a):
        """`f_v(v)` [M12, eq. 18]; independent of the activation."""
        del a
        return _hill.force_velocity(self, v)

    def force_velocity_multiplier_slope(self, v, a):
        """`d f_v / d v` (s/m) [M12, eq. 18]."""
        del a
        return _hill.force_velocity_slope(self, v)

    def initial_activation_state(self):
        """`(n_e, n_a) = (0, 0)`: at rest [M12 §3.3]."""
        return jnp.zeros(2)

    def activation_state_rate(self, u, z):
        """`(n_e', n_a')` (1/s) [M12, eqs. 13-14]."""
        dn_e, dn_a = activation_rate(self, u, z[0], z[1])
        return jnp.stack([dn_e, dn_a])
