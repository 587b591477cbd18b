"""The DeGroote–Fregly 2016 muscle: parameters and its analytic curves [DeGroote 2016].

De Groote, Kinney, Rao & Fregly (2016), *Ann. Biomed. Eng.* 44:2922–2936, with the
constants of its supplementary material as OpenSim's `DeGrooteFregly2016Muscle`
uses them (`docs/muscle.md#degroote-fregly-2016`). Every curve is smooth (no branch)
and elementwise, in normalised quantities: fiber length `l/l_opt`, fiber velocity
`v / (v_max l_opt)` (negative when shortening), tendon length `l_T / l_s`, forces over
`F_max`. `tests/test_muscle_degroote.py` checks each against OpenSim 4.6 to 1e-12.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._internal._params import param
from .._internal._validate import is_concrete
from ._interface import AbstractMuscle

# Active force-length: three Gaussian-like terms `b1 exp(-(x - b2)^2 / (2 (b3 + b4 x)^2))`
# [DeGroote 2016, Supplementary]; the third is OpenSim's b13..b43 (its b33 = sqrt(2)/4).
_FL_TERMS = (
    (0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465),
    (0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188),
    (0.1, 1.0, 0.5 * math.sqrt(0.5), 0.0),
)
# Force-velocity `d1 asinh(d2 v + d3) + d4` [DeGroote 2016, Supplementary]: d2, d3 are the
# paper's; d1, d4 are OpenSim's refit, so that f_v(-1) = 0 and f_v(0) = 1 exactly.
_FV_D1 = -0.3211346127989808
_FV_D2 = -8.149
_FV_D3 = -0.374
_FV_D4 = 0.8825327733249912
# Passive fiber force exponent and the normalised length where it is zero (OpenSim's kPE
# and its minimum normalised fiber length) [DeGroote 2016, Supplementary].
_PE_K = 4.0
_PE_L_MIN = 0.2
# Tendon `c1 exp(k_T (l_T - c2)) - c3` [DeGroote 2016, Supplementary]. The paper has
# c1 = 0.2, c2 = 0.995, c3 = 0.25 (f_T(1) = -0.013, a compressive tendon at its slack
# length); OpenSim 4.6 shifts it to c2 = 1, c3 = c1 so that f_T(1) = 0, and tendax
# follows OpenSim (measured: its calcTendonForceMultiplier(1) is exactly 0).
_T_C1 = 0.2
_T_C2 = 1.0
_T_C3 = 0.2


def degroote_active_force_length(l_norm, width_scale=1.0):
    """Active force-length multiplier `f_L` (-) [DeGroote 2016, Supplementary].

        f_L(x) = sum_i b1i exp(-(x - b2i)^2 / (2 (b3i + b4i x)^2)),
        x = (l_norm - 1) / width_scale + 1

    (`width_scale`, OpenSim's `active_force_width_scale`, widens the curve about
    its peak `f_L(1) = 1`).

    **Arguments:** `l_norm`: fiber length over `l_opt` (-); `width_scale` (-), >= 1.

    **Returns:** `f_L` (-), in `(0, 1]`.
    """
    x = (jnp.asarray(l_norm, dtype=float) - 1.0) / width_scale + 1.0
    return sum(b1 * jnp.exp(-0.5 * (x - b2) ** 2 / (b3 + b4 * x) ** 2)
               for b1, b2, b3, b4 in _FL_TERMS)


def degroote_force_velocity(v_norm):
    """Force-velocity multiplier `f_V` (-) [DeGroote 2016, Supplementary].

        f_V(v) = d1 asinh(d2 v + d3) + d4

    increasing, `f_V(-1) = 0`, `f_V(0) = 1`, defined for every `v` (negative below
    `-1`, growing like `log` when lengthening).

    **Arguments:** `v_norm`: fiber velocity over `v_max l_opt` (-), < 0 shortening.

    **Returns:** `f_V` (-).
    """
    return _FV_D1 * jnp.arcsinh(_FV_D2 * jnp.asarray(v_norm, dtype=float) + _FV_D3) + _FV_D4


def degroote_force_velocity_slope(v_norm):
    """`d f_V / d v_norm` (-), > 0 everywhere."""
    z = _FV_D2 * jnp.asarray(v_norm, dtype=float) + _FV_D3
    return _FV_D1 * _FV_D2 / jnp.sqrt(z**2 + 1.0)


def degroote_force_velocity_inverse(f):
    """The normalised velocity with `f_V(v) = f` (-): `(sinh((f - d4)/d1) - d3) / d2`."""
    return (jnp.sinh((jnp.asarray(f, dtype=float) - _FV_D4) / _FV_D1) - _FV_D3) / _FV_D2


def degroote_passive_force_length(l_norm, e0=0.6):
    """Passive fiber force multiplier `f_PE` (-) [DeGroote 2016, Supplementary].

        f_PE(l) = (exp(k (l - 1)/e0) - exp(k (l_min - 1)/e0)) / (exp(k) - exp(k (l_min - 1)/e0))

    with `k = 4`, `l_min = 0.2`: zero at `l = 0.2`, one at `l = 1 + e0` (OpenSim's
    offset form of the paper's curve).

    **Arguments:** `l_norm`: fiber length over `l_opt` (-); `e0`: passive strain at
    which `f_PE = 1` (-).

    **Returns:** `f_PE` (-), negative below `l_min`.
    """
    offset = jnp.exp(_PE_K * (_PE_L_MIN - 1.0) / e0)
    num = jnp.exp(_PE_K * (jnp.asarray(l_norm, dtype=float) - 1.0) / e0) - offset
    return num / (jnp.exp(_PE_K) - offset)


def degroote_tendon_stiffness_constant(eps0=0.049):
    """`k_T = ln((1 + c3)/c1) / (1 + eps0 - c2)` (-), so that `f_T(1 + eps0) = 1`."""
    return math.log((1.0 + _T_C3) / _T_C1) / (1.0 + jnp.asarray(eps0, dtype=float) - _T_C2)


def degroote_tendon_force_length(lt_norm, eps0=0.049):
    """Tendon force multiplier `f_T` (-) [DeGroote 2016, Supplementary].

        f_T(l) = c1 exp(k_T (l - c2)) - c3,   c1 = c3 = 0.2, c2 = 1

    with `k_T` from `tendon_stiffness_constant(eps0)`: `f_T(1) = 0`, `f_T(1 + eps0) = 1`.
    These are OpenSim 4.6's constants; the paper's `c2 = 0.995, c3 = 0.25` leave
    `f_T(1) = -0.013` (`docs/muscle.md#degroote-fregly-2016`). Negative (a compressive
    tendon) below the slack length, as in OpenSim.

    **Arguments:** `lt_norm`: tendon length over its slack length (-); `eps0`:
    tendon strain at `F_max` (-).

    **Returns:** `f_T` (-).
    """
    k = degroote_tendon_stiffness_constant(eps0)
    return _T_C1 * jnp.exp(k * (jnp.asarray(lt_norm, dtype=float) - _T_C2)) - _T_C3


def degroote_tendon_force_length_slope(lt_norm, eps0=0.049):
    """`d f_T / d (l_T/l_s)` (-)."""
    k = degroote_tendon_stiffness_constant(eps0)
    return _T_C1 * k * jnp.exp(k * (jnp.asarray(lt_norm, dtype=float) - _T_C2))


def degroote_activation_rate(params: DeGrooteParams, e, a):
    """`da/dt` (1/s) of the DeGroote activation dynamics [DeGroote 2016].

        f = tanh(b (e - a)) / 2,   z = 0.5 + 1.5 a
        da/dt = ((f + 1/2) / (tau_a z) + (1/2 - f) z / tau_d) (e - a)

    a smooth switch between activation (`e > a`, time constant `tau_a z`) and
    deactivation (`tau_d / z`).

    **Arguments:** `params`: a `DeGrooteParams`; `e`: excitation (-); `a`: activation (-).

    **Returns:** `da/dt` (1/s).
    """
    z = 0.5 + 1.5 * a
    f = 0.5 * jnp.tanh(params.b * (e - a))
    rate = (f + 0.5) / (params.tau_a * z) + (0.5 - f) * z / params.tau_d
    return rate * (e - a)


class DeGrooteParams(AbstractMuscle):
    """Parameters of the DeGroote–Fregly 2016 muscle (OpenSim `DeGrooteFregly2016Muscle`).

    Defaults are OpenSim 4.6's. The tendon (slack length, `tendon_strain_at_one_norm_force`)
    is a separate law (`tendax.mtu.DeGrooteTendon`), so any tendon can be put in series.
    Fields may be arrays with a leading batch axis.

    **Passive and low activation.** An undamped fiber in an undamped tendon moves at
    `v = f_V^{-1}((F_T / cos - F_max f_PE) / (F_max a f_L))`, which has no limit as
    `a f_L -> 0`: the vector field's stiffness grows like `1 / a`, and below
    `a ~ 1e-12` float64 cannot resolve the numerator at all. OpenSim 4.6's explicit
    formulation (the tendon force as state) divides by the same `a f_L`: measured on a
    passive stretch at zero excitation, its integrator takes 5 s to reach 0.1 s
    (activation 1.8e-5) and 297 s to reach 0.15 s (5e-7); its `fiber_damping` does not
    help there, since that formulation leaves the damping out of the velocity
    (measured: the tendon force at 0.1 s is the same to 5e-9 with `fiber_damping` 0 and
    0.1). tendax keeps OpenSim's model by default and offers the two formulations that
    OpenSim's other muscles use where `a -> 0` (`Millard2012EquilibriumMuscle`: "Minimum
    activation cannot be less than 0.01 when using the classic Hill model with an
    elastic tendon due to a singularity in the state derivative for an activation of
    0", unless the fiber is damped):

    - `a_min > 0` (OpenSim's minimum activation, 0.01 in Thelen and Millard): the curves
      and the reported activation see `max(a, a_min)`, so the velocity stays finite; the
      activation state itself follows DeGroote's dynamics unclamped (it never leaves
      `[0, 1]` for an excitation in `[0, 1]`, and is OpenSim's state);
    - `beta > 0` (fiber damping, as OpenSim's implicit formulation and De Groote et al.
      recommend for optimal control): the velocity solves `A f_V(v) + P + c v = F_T /
      cos` (`tendax.mtu.fiber_velocity_root`), bounded by `|F_T / cos - P - A| / c` even
      at `a = 0`, where the fiber is a spring-damper.

    `tendax.mtu.simulate_contraction` refuses (`ValueError`) a constant excitation
    below 0.01 for an undamped fiber with `a_min = 0` in an undamped tendon, and a
    solve that fails as the activation falls says to set one of the two.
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
    tau_a: ArrayLike = param(0.015, unit="s", domain="positive", typical=(1e-4, 1.0))
    """Activation time constant (s), `activation_time_constant`."""
    tau_d: ArrayLike = param(0.060, unit="s", domain="positive", typical=(1e-4, 1.0))
    """Deactivation time constant (s), `deactivation_time_constant`."""
    b: ArrayLike = param(0.1, unit="-", domain="positive", typical=(1e-3, 1e3))
    """Smoothing of the tanh switch (-), `activation_dynamics_smoothing`."""
    a_0: ArrayLike = param(0.5, unit="-", domain="positive", typical=(1e-4, 1.0))
    """Initial activation (-), `default_activation` (> 0: the velocity solve needs
    `a f_L > 0` when neither the fiber nor the tendon is damped and `a_min = 0`)."""
    e0: ArrayLike = param(0.6, unit="-", domain="positive", typical=(1e-2, 10.0))
    """Passive fiber strain at one normalised force (-),
    `passive_fiber_strain_at_one_norm_force`."""
    width_scale: ArrayLike = param(1.0, unit="-", domain="positive", typical=(1.0, 10.0))
    """Active force-length width scale (-), `active_force_width_scale`, >= 1."""
    beta: ArrayLike = param(0.0, unit="-", domain="nonnegative", typical=(1e-4, 10.0))
    """Fiber damping (-), `fiber_damping`: force `F_max beta v_norm`."""
    a_min: ArrayLike = param(0.0, unit="-", domain="nonnegative", typical=(1e-3, 0.1))
    """Minimum activation (-) the curves see, `max(a, a_min)`: 0, as OpenSim's
    `DeGrooteFregly2016Muscle` (which has none); give 0.01 (or `beta > 0`) for a
    passive or low-activation contraction (see the class docstring)."""

    def check(self) -> DeGrooteParams:
        """`Params.check`, plus `a_min < 1` (a minimum activation, -)."""
        out = super().check()
        if is_concrete(out.a_min) and np.any(np.asarray(out.a_min) >= 1.0):
            raise ValueError(f"DeGrooteParams.a_min (a minimum activation) must be < 1; got "
                             f"{np.asarray(out.a_min)}.")
        return out

    def active_force_length(self, l_norm):
        """`f_L(l/l_opt)` with this muscle's `width_scale` (see `degroote_active_force_length`)."""
        return degroote_active_force_length(l_norm, self.width_scale)

    def passive_force_length(self, l_norm):
        """`f_PE(l/l_opt)` with this muscle's `e0` (see `degroote_passive_force_length`)."""
        return degroote_passive_force_length(l_norm, self.e0)

    def activation_rate(self, e, a):
        """`da/dt` (1/s), see `degroote_activation_rate`."""
        return degroote_activation_rate(self, e, a)

    # -- the muscle-tendon unit's interface (`AbstractMuscle`)

    def optimal_fiber_length(self):
        """`l_opt` (m)."""
        return self.l_opt

    def pennation_at_optimal(self):
        """`alpha_opt` (rad)."""
        return self.alpha_opt

    def _velocity_scale(self):
        return self.v_max * self.l_opt

    def check_constant_excitation(self, excitation: float, t1, tendon_damping) -> None:
        """`ValueError` for a constant excitation below 0.01 (OpenSim's minimum activation)
        driving a fiber that is undamped, with `a_min = 0`, in an undamped tendon, whose
        activation would decay below 1e-6 by `t1`, when all are concrete: its velocity
        has no limit as the activation decays ("Passive and low activation" above), so
        the solve would run out of steps (OpenSim's explicit formulation slows to a halt
        the same way, past activation 1e-6).

        The decay estimate is DeGroote's rate as `a -> 0` at zero excitation,
        `a_0 exp(-(1/tau_a + 1/(4 tau_d)) t1)`."""
        fields = (self.tau_a, self.tau_d, self.a_0, self.beta, self.a_min, tendon_damping, t1)
        if excitation >= 0.01 or not all(is_concrete(x) for x in fields):
            return
        rate = 1.0 / np.asarray(self.tau_a) + 0.25 / np.asarray(self.tau_d)
        low = np.asarray(self.a_0) * np.exp(-rate * float(t1)) < 1e-6
        undamped = ((np.asarray(self.beta) == 0) & (np.asarray(self.a_min) == 0)
                    & (np.asarray(tendon_damping) == 0))
        if np.any(undamped & low):
            raise ValueError(
                f"excitation={excitation!r}: an undamped DeGroote fiber (beta = 0) in an "
                "undamped tendon has no finite fiber velocity as its activation decays "
                "toward 0 (a passive muscle; OpenSim's DeGrooteFregly2016Muscle cannot "
                "integrate it either). Give the muscle a minimum activation "
                "(DeGrooteParams(a_min=0.01), OpenSim's minimum_activation of its other "
                "muscles) or fiber damping (DeGrooteParams(beta=0.01), OpenSim's "
                "fiber_damping).")

    def clamp_activation(self, a):
        """`max(a, a_min)` (-), the activation the curves see (`a` itself for the
        default `a_min = 0`, as OpenSim)."""
        return jnp.maximum(a, self.a_min)

    def fiber_force_parts(self, a, l):
        """`(F_max a_c f_L, F_max f_PE, F_max beta / (v_max l_opt))` [DeGroote 2016,
        Supplementary] at `a_c = max(a, a_min)`: the fiber force is
        `F_max (a_c f_L f_V + f_PE + beta v_norm)`."""
        ln = l / self.l_opt
        return (self.F_max * self.clamp_activation(a) * self.active_force_length(ln),
                self.F_max * self.passive_force_length(ln),
                self.F_max * self.beta / self._velocity_scale())

    def force_velocity_multiplier(self, v, a):
        """`f_V(v / (v_max l_opt))` (see `degroote_force_velocity`)."""
        del a
        return degroote_force_velocity(v / self._velocity_scale())

    def force_velocity_multiplier_slope(self, v, a):
        """`d f_V / d v` (s/m)."""
        del a
        return degroote_force_velocity_slope(v / self._velocity_scale()) / self._velocity_scale()

    def undamped_fiber_velocity(self, f, a):
        """`f_V^{-1}(f) v_max l_opt` (m/s), closed form (`degroote_force_velocity_inverse`)."""
        del a
        return degroote_force_velocity_inverse(f) * self._velocity_scale()

    def initial_activation_state(self):
        """`(a_0,)`."""
        return jnp.reshape(jnp.asarray(self.a_0, dtype=float), (1,))

    def activation_state_rate(self, u, z):
        """`(da/dt,)` (1/s), see `degroote_activation_rate`."""
        return jnp.reshape(self.activation_rate(u, z[0]), (1,))

    def activation(self, z):
        """`max(a, a_min)` of the state's activation `a`, as the curves see it (OpenSim's
        state and reported value for the default `a_min = 0`)."""
        return self.clamp_activation(z[..., -1])
