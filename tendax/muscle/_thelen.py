"""The Thelen 2003 muscle as OpenSim 4.6 implements it (`Thelen2003Muscle`) [T03].

Thelen (2003), "Adjustment of muscle mechanics model parameters to simulate dynamic
contractions in older adults", *J. Biomech. Eng.* 125:70–77; the forms below are
those of OpenSim 4.6's `Thelen2003Muscle`, `MuscleFixedWidthPennationModel` and
`MuscleFirstOrderActivationDynamicModel` (read from its source), written in
normalised quantities: fiber length `l/l_opt`, fiber velocity `v/(v_max l_opt)`
(negative when shortening), tendon strain `l_T/l_s - 1`, forces over `F_max`.
Where OpenSim departs from the paper (`docs/muscle.md#thelen-2003`):

- the force-velocity relation is the paper's [T03, eqs. 6-7] *inverse* (velocity
  from force), extended by straight lines beyond `f_V = 0` and beyond
  `f_V = threshold F_len` (the paper's curve has asymptotes there);
- the tendon's toe constants are the exact solution of the paper's continuity
  conditions, `eps_toe = 99 e^3 / (166 e^3 - 67) eps0 = 0.608616 eps0` and
  `k_lin = 0.67 / (eps0 - eps_toe) = 1.711872 / eps0`, where the paper prints the
  rounded `0.609 eps0` and `1.712 / eps0`; the two curves differ by at most 0.20 %
  of the force (in the toe, near `eps_toe`; measured in `tests/test_muscle_thelen.py`);
- the passive force is zero below `l_opt` (the paper's exponential is negative there);
- activation and fiber length are clamped (`a_min`, the minimum fiber length of the
  pennation model), and a fiber at its minimum length cannot shorten;
- defaults `F_len = 1.4` and `eps0 = 0.04` (the paper's young-adult values are
  1.8 and 0.033; OpenSim changed them).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._internal._params import param
from .._internal._validate import is_concrete
from ._interface import AbstractFixedWidthMuscle

# Tendon toe region: F_toe = 0.33 at eps_toe, curvature k_toe = 3, and the exact toe
# strain eps_toe / eps0 = 99 e^3 / (166 e^3 - 67) that makes the linear part reach
# f_T = 1 at eps0 with a slope continuous at eps_toe.
_K_TOE = 3.0
_F_TOE = 0.33
_TOE_FRACTION = 99.0 * math.exp(3.0) / (166.0 * math.exp(3.0) - 67.0)


def thelen_active_force_length(l_norm, gamma=0.45):
    """Active force-length multiplier `f_L = exp(-(l - 1)^2 / gamma)` (-) [T03].

    **Arguments:** `l_norm`: fiber length over `l_opt` (-); `gamma`: the width,
    OpenSim `KshapeActive` (-).

    **Returns:** `f_L` (-), in `(0, 1]`.
    """
    x = jnp.asarray(l_norm, dtype=float) - 1.0
    return jnp.exp(-(x**2) / gamma)


def thelen_passive_force_length(l_norm, e0=0.6, k_pe=5.0):
    """Passive fiber force multiplier `f_PE` (-) [T03].

        f_PE = (exp(k_pe (l - 1)/e0) - 1) / (exp(k_pe) - 1)   l > 1,   0 otherwise

    so `f_PE(1 + e0) = 1`. OpenSim (and tendax) set it to zero below `l_opt`.

    **Arguments:** `l_norm` (-); `e0`: passive strain at `F_max`, OpenSim
    `FmaxMuscleStrain` (-); `k_pe`: exponential shape, `KshapePassive` (-).

    **Returns:** `f_PE` (-), >= 0.
    """
    x = jnp.maximum(jnp.asarray(l_norm, dtype=float) - 1.0, 0.0)
    return jnp.expm1(k_pe * x / e0) / jnp.expm1(jnp.asarray(k_pe, dtype=float))


def thelen_tendon_constants(eps0=0.04):
    """`(eps_toe, k_lin)` of the tendon curve for strain `eps0` at `F_max` (OpenSim's exact
    constants: `eps_toe = 0.608616 eps0`, `k_lin = 1.711872 / eps0`)."""
    eps_toe = _TOE_FRACTION * jnp.asarray(eps0, dtype=float)
    return eps_toe, (1.0 - _F_TOE) / (eps0 - eps_toe)


def thelen_tendon_force_length(strain, eps0=0.04):
    """Tendon force multiplier `f_T` (-) at tendon strain `l_T/l_s - 1` [T03].

        f_T = F_toe (exp(k_toe e / eps_toe) - 1) / (exp(k_toe) - 1)   0 < e <= eps_toe
            = k_lin (e - eps_toe) + F_toe                             e > eps_toe
            = 0                                                       e <= 0

    with `F_toe = 0.33`, `k_toe = 3` and `(eps_toe, k_lin)` from
    `thelen_tendon_constants` (so `f_T(eps0) = 1`, slope continuous at `eps_toe`).

    **Arguments:** `strain` (-); `eps0`: strain at `F_max`, OpenSim `FmaxTendonStrain` (-).

    **Returns:** `f_T` (-), >= 0.
    """
    e = jnp.asarray(strain, dtype=float)
    eps_toe, k_lin = thelen_tendon_constants(eps0)
    toe = _F_TOE / math.expm1(_K_TOE) * jnp.expm1(_K_TOE * jnp.clip(e, 0.0, eps_toe) / eps_toe)
    return jnp.where(e > eps_toe, k_lin * (e - eps_toe) + _F_TOE, toe)


def thelen_tendon_force_length_slope(strain, eps0=0.04):
    """`d f_T / d strain` (-), 0 at and below zero strain."""
    e = jnp.asarray(strain, dtype=float)
    eps_toe, k_lin = thelen_tendon_constants(eps0)
    toe = (_F_TOE / math.expm1(_K_TOE) * _K_TOE / eps_toe
           * jnp.exp(_K_TOE * jnp.clip(e, 0.0, eps_toe) / eps_toe))
    return jnp.where(e > eps_toe, k_lin, jnp.where(e > 0, toe, 0.0))


def _fv_constants(A_f, F_len, threshold):
    """Eccentric constant `k`, and `(f_1, w_1, slope_1)`: the force, velocity (over the
    activation's velocity scale) and `dw/df` where the eccentric curve is extended."""
    k = (2.0 + 2.0 / A_f) / (F_len - 1.0)
    f_1 = threshold * F_len
    w_1 = (f_1 - 1.0) / (k * (F_len - f_1))
    dw_1 = (F_len - 1.0) / (k * (F_len - f_1) ** 2)
    return k, f_1, w_1, dw_1


def thelen_velocity_scale(a):
    """`0.25 + 0.75 a` (-): the unloaded shortening velocity at activation `a`, over
    `v_max l_opt` [T03, eq. 6]."""
    return 0.25 + 0.75 * jnp.asarray(a, dtype=float)


def thelen_force_velocity_inverse(f_v, a, A_f=0.25, F_len=1.4, threshold=0.95):
    """Normalised fiber velocity `v/(v_max l_opt)` (-) at force-velocity multiplier `f_v`
    [T03, eqs. 6-7], as OpenSim's `calcdlceN`.

        w = (f - 1) / (1 + f / A_f)                          0 < f <= 1  (shortening)
          = (f - 1) (F_len - 1) / ((2 + 2/A_f)(F_len - f))   1 < f < threshold F_len
        v = (0.25 + 0.75 a) w

    extended by the tangent lines at `f = 0` and at `f = threshold F_len` (OpenSim;
    the paper's `w` has singularities at `f = -A_f` and at `f = F_len`).

    **Arguments:** `f_v` (-); `a`: activation (-), already clamped; `A_f` (OpenSim
    `Af`), `F_len` (`Flen`), `threshold` (`fv_linear_extrap_threshold`) (-).

    **Returns:** `v/(v_max l_opt)` (-), increasing in `f_v`.
    """
    f = jnp.asarray(f_v, dtype=float)
    k, f_1, w_1, dw_1 = _fv_constants(A_f, F_len, threshold)
    fc = jnp.clip(f, 0.0, 1.0)
    short = (fc - 1.0) / (1.0 + fc / A_f)
    below = -1.0 + (1.0 + 1.0 / A_f) * f
    fe = jnp.clip(f, 1.0, f_1)
    lengthen = (fe - 1.0) / (k * (F_len - fe))
    above = w_1 + dw_1 * (f - f_1)
    w = jnp.where(f <= 0, below, jnp.where(f <= 1, short, jnp.where(f < f_1, lengthen, above)))
    return thelen_velocity_scale(a) * w


def thelen_force_velocity(v_norm, a, A_f=0.25, F_len=1.4, threshold=0.95):
    """Force-velocity multiplier `f_V` (-) at `v/(v_max l_opt)`: the inverse of
    `thelen_force_velocity_inverse` (closed form, branch by branch).

        f_V = A_f (1 + w) / (A_f - w)               -1 < w <= 0
            = (1 + k F_len w) / (1 + k w)           0 < w < w_1,   k = (2 + 2/A_f)/(F_len - 1)

    with `w = v / (0.25 + 0.75 a)`, straight lines beyond (`f_V(-1) = 0`, `f_V(0) = 1`).

    **Arguments:** as `thelen_force_velocity_inverse`, `v_norm` (-) for `f_v`.

    **Returns:** `f_V` (-), increasing in `v_norm`.
    """
    w = jnp.asarray(v_norm, dtype=float) / thelen_velocity_scale(a)
    k, f_1, w_1, dw_1 = _fv_constants(A_f, F_len, threshold)
    wc = jnp.clip(w, -1.0, 0.0)
    short = A_f * (1.0 + wc) / (A_f - wc)
    below = (w + 1.0) / (1.0 + 1.0 / A_f)
    we = jnp.clip(w, 0.0, w_1)
    lengthen = (1.0 + k * F_len * we) / (1.0 + k * we)
    above = f_1 + (w - w_1) / dw_1
    return jnp.where(w <= -1, below, jnp.where(w <= 0, short,
                                                jnp.where(w < w_1, lengthen, above)))


def thelen_force_velocity_slope(v_norm, a, A_f=0.25, F_len=1.4, threshold=0.95):
    """`d f_V / d v_norm` (-), > 0; one-sided (right) at its kinks (`w = -1, 0, w_1`)."""
    scale = thelen_velocity_scale(a)
    w = jnp.asarray(v_norm, dtype=float) / scale
    k, f_1, w_1, dw_1 = _fv_constants(A_f, F_len, threshold)
    wc = jnp.clip(w, -1.0, 0.0)
    short = (1.0 + 1.0 / A_f) / (1.0 - wc / A_f) ** 2
    below = 1.0 / (1.0 + 1.0 / A_f)
    we = jnp.clip(w, 0.0, w_1)
    lengthen = k * (F_len - 1.0) / (1.0 + k * we) ** 2
    slope = jnp.where(w < -1, below, jnp.where(w < 0, short,
                                               jnp.where(w < w_1, lengthen, 1.0 / dw_1)))
    return slope / scale


def thelen_activation_rate(params: ThelenParams, u, a):
    """`da/dt` (1/s) of OpenSim's first-order activation dynamics [T03].

        a_c = clip(a, a_min, 1)
        da/dt = (u - a_c) / (tau_a (0.5 + 1.5 a_c))    u > a_c
              = (u - a_c) (0.5 + 1.5 a_c) / tau_d      otherwise

    (OpenSim clamps the activation to `[a_min, 1]`, the paper does not).

    **Arguments:** `params`: a `ThelenParams`; `u`: excitation (-); `a`: activation (-).

    **Returns:** `da/dt` (1/s).
    """
    a_c = params.clamp_activation(a)
    z = 0.5 + 1.5 * a_c
    tau = jnp.where(u > a_c, params.tau_a * z, params.tau_d / z)
    return (u - a_c) / tau


class ThelenParams(AbstractFixedWidthMuscle):
    """Parameters of the Thelen 2003 muscle (OpenSim `Thelen2003Muscle`) [T03].

    Defaults are OpenSim 4.6's. The tendon (slack length, `FmaxTendonStrain`) is a
    separate law (`tendax.mtu.ThelenTendon`), so any tendon can be put in series.
    Fields may be arrays with a leading batch axis.
    """

    F_max: ArrayLike = param(1000.0, unit="N", domain="positive", typical=(1e-3, 1e5))
    """Maximum isometric force (N), OpenSim `max_isometric_force`."""
    l_opt: ArrayLike = param(0.1, unit="m", domain="positive", typical=(1e-3, 0.6))
    """Optimal fiber length (m), `optimal_fiber_length`."""
    alpha_opt: ArrayLike = param(0.0, unit="rad", domain="nonnegative", typical=(1e-3, 1.5))
    """Pennation angle at the optimal fiber length (rad), `pennation_angle_at_optimal`."""
    v_max: ArrayLike = param(10.0, unit="1/s", domain="positive", typical=(0.1, 100.0))
    """Maximum contraction velocity in optimal fiber lengths per second (1/s),
    `max_contraction_velocity`."""
    e0: ArrayLike = param(0.6, unit="-", domain="positive", typical=(1e-2, 10.0))
    """Passive fiber strain at `F_max` (-), `FmaxMuscleStrain`."""
    k_pe: ArrayLike = param(5.0, unit="-", domain="positive", typical=(0.1, 50.0))
    """Passive force exponential shape (-), `KshapePassive`."""
    gamma: ArrayLike = param(0.45, unit="-", domain="positive", typical=(1e-2, 10.0))
    """Active force-length width (-), `KshapeActive`."""
    A_f: ArrayLike = param(0.25, unit="-", domain="positive", typical=(1e-2, 10.0))
    """Force-velocity shape (-), `Af`."""
    F_len: ArrayLike = param(1.4, unit="-", domain="positive", typical=(1.0, 5.0))
    """Maximum lengthening force over the isometric one (-), `Flen`, > 1."""
    fv_threshold: ArrayLike = param(0.95, unit="-", domain="positive", typical=(0.5, 1.0))
    """Fraction of `F_len` where the lengthening curve becomes a line (-),
    `fv_linear_extrap_threshold`, > 1/F_len."""
    alpha_max: ArrayLike = param(math.acos(0.1), unit="rad", domain="positive",
                                 typical=(1e-3, 1.5708))
    """Maximum pennation angle (rad), `maximum_pennation_angle`; fixes the minimum fiber
    length `l_opt sin(alpha_opt) / sin(alpha_max)`."""
    tau_a: ArrayLike = param(0.015, unit="s", domain="positive", typical=(1e-4, 1.0))
    """Activation time constant (s), `activation_time_constant`."""
    tau_d: ArrayLike = param(0.050, unit="s", domain="positive", typical=(1e-4, 1.0))
    """Deactivation time constant (s), `deactivation_time_constant`."""
    a_min: ArrayLike = param(0.01, unit="-", domain="open_fraction", typical=(0.01, 0.5))
    """Minimum activation (-), `minimum_activation` (OpenSim requires >= 0.01)."""
    a_0: ArrayLike = param(0.05, unit="-", domain="fraction", typical=(0.01, 1.0))
    """Initial activation (-), `default_activation`."""

    def check(self) -> ThelenParams:
        """`Params.check`, plus OpenSim's rules `F_len > 1` and `fv_threshold > 1/F_len`."""
        out = super().check()
        if not (is_concrete(out.F_len) and is_concrete(out.fv_threshold)):
            return out
        F_len, thr = np.asarray(out.F_len), np.asarray(out.fv_threshold)
        if np.any(F_len <= 1.0):
            raise ValueError(f"ThelenParams.F_len must be > 1 (OpenSim's Flen); got {F_len}.")
        if np.any(thr * F_len <= 1.0):
            raise ValueError("ThelenParams.fv_threshold must be > 1/F_len (OpenSim's "
                             f"fv_linear_extrap_threshold); got {thr} with F_len = {F_len}.")
        return out

    def clamp_activation(self, a):
        """`clip(a, a_min, 1)` (-), the activation the curves see."""
        return jnp.clip(a, self.a_min, 1.0)

    def minimum_fiber_length(self):
        """`l_opt sin(alpha_opt) / sin(alpha_max)` (m), OpenSim's fixed-width pennation
        bound (zero for a parallel-fibered muscle)."""
        return self.l_opt * jnp.sin(self.alpha_opt) / jnp.sin(self.alpha_max)

    def active_force_length(self, l_norm):
        """`f_L(l/l_opt)`, see `thelen_active_force_length`."""
        return thelen_active_force_length(l_norm, self.gamma)

    def passive_force_length(self, l_norm):
        """`f_PE(l/l_opt)`, see `thelen_passive_force_length`."""
        return thelen_passive_force_length(l_norm, self.e0, self.k_pe)

    def force_velocity(self, v_norm, a):
        """`f_V(v/(v_max l_opt))` at activation `a`, see `thelen_force_velocity`."""
        return thelen_force_velocity(v_norm, self.clamp_activation(a), self.A_f, self.F_len,
                                     self.fv_threshold)

    def activation_rate(self, u, a):
        """`da/dt` (1/s), see `thelen_activation_rate`."""
        return thelen_activation_rate(self, u, a)

    # -- the muscle-tendon unit's interface (`AbstractMuscle`)

    def optimal_fiber_length(self):
        """`l_opt` (m)."""
        return self.l_opt

    def pennation_at_optimal(self):
        """`alpha_opt` (rad)."""
        return self.alpha_opt

    def _velocity_scale(self):
        return self.v_max * self.l_opt

    def _fv_args(self, a):
        return self.clamp_activation(a), self.A_f, self.F_len, self.fv_threshold

    def fiber_force_parts(self, a, l):
        """`(F_max a_c f_L, F_max f_PE, 0)` [T03] at the clamped activation `a_c`:
        OpenSim's Thelen fiber is undamped."""
        ln = l / self.l_opt
        return (self.F_max * self.clamp_activation(a) * self.active_force_length(ln),
                self.F_max * self.passive_force_length(ln), jnp.zeros_like(ln))

    def force_velocity_multiplier(self, v, a):
        """`f_V(v / (v_max l_opt), a)` (see `thelen_force_velocity`)."""
        return thelen_force_velocity(v / self._velocity_scale(), *self._fv_args(a))

    def force_velocity_multiplier_slope(self, v, a):
        """`d f_V / d v` (s/m)."""
        scale = self._velocity_scale()
        return thelen_force_velocity_slope(v / scale, *self._fv_args(a)) / scale

    def undamped_fiber_velocity(self, f, a):
        """`f_V^{-1}(f, a) v_max l_opt` (m/s), OpenSim's `calcdlceN` in closed form."""
        return thelen_force_velocity_inverse(f, *self._fv_args(a)) * self._velocity_scale()

    def initial_activation_state(self):
        """`(a_0,)`."""
        return jnp.reshape(jnp.asarray(self.a_0, dtype=float), (1,))

    def activation_state_rate(self, u, z):
        """`(da/dt,)` (1/s), see `thelen_activation_rate`."""
        return jnp.reshape(self.activation_rate(u, z[0]), (1,))

    def activation(self, z):
        """The state's activation clipped to `[a_min, 1]`, as OpenSim reports it (the
        state may dip below `a_min` under a zero excitation; the curves never see it)."""
        return self.clamp_activation(z[..., -1])
