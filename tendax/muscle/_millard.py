"""The Millard 2012 equilibrium muscle as OpenSim 4.6 implements it
(`Millard2012EquilibriumMuscle`) [Millard 2013].

Millard, Uchida, Seth & Delp (2013), "Flexing computational muscle: modeling and
simulation of musculotendon dynamics", *J. Biomech. Eng.* 135(2):021005. The forms
below are those of OpenSim 4.6's `Millard2012EquilibriumMuscle`,
`MuscleFixedWidthPennationModel` and `MuscleFirstOrderActivationDynamicModel`
(read from its source), in normalised quantities: fiber length `l/l_opt`, fiber
velocity `v/(v_max l_opt)` (negative when shortening), forces over `F_max`. The
curves are quintic Bézier splines (`tendax.muscle.BezierCurve`, built by the
`millard_*_curve` factories from the properties below).

    F_M = F_max (a f_L(l) f_V(v) + f_PE(l) + beta v)     along the fiber [Millard 2013]

What OpenSim does beyond the paper (`docs/muscle.md#millard-2012`), and tendax with it:

- with `fiber_damping >= 0.001` (the *damped* model, OpenSim's default 0.1) OpenSim
  replaces the active force-length curve's `minimum_value` by 0 and the force-velocity
  curve's slopes at `±v_max` by 0; with `fiber_damping < 0.001` (the *classic*
  undamped model) it sets the damping to 0, raises `minimum_value` to at least 0.1
  and the slopes at `±v_max` to at least half the slopes near `v_max`, and solves the
  fiber velocity from the inverse force-velocity curve (`ForceVelocityInverseCurve`,
  built with those halved slopes);
- activation and fiber length are clamped (`a_min`; the larger of
  `min_norm_active_fiber_length l_opt` and the pennation model's minimum
  `l_opt sin(alpha_opt) / sin(alpha_max)`), and a fiber at its minimum length cannot
  shorten.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._internal._params import param
from .._internal._validate import is_concrete
from ._bezier import (
    millard_active_force_length_curve,
    millard_fiber_force_length_curve,
    millard_force_velocity_curve,
    millard_force_velocity_inverse_curve,
)
from ._interface import AbstractFixedWidthMuscle

#: OpenSim's damping below which the classic (undamped) model is used.
MIN_DAMPING = 0.001
#: SimTK::SignificantReal (eps^(7/8)), OpenSim's floor on the minimum fiber length.
_SIGNIFICANT_REAL = 2.220446049250313e-16**0.875
_SQRT_EPS = math.sqrt(2.220446049250313e-16)


def _curve_eval(build, x, *args):
    """`(y, dy/dx)` of the curve `build(*args)` at `x`, broadcast over `x` and `args`."""
    x = jnp.asarray(x, dtype=float)
    args = [jnp.asarray(a, dtype=float) for a in args]
    if x.ndim == 0 and all(a.ndim == 0 for a in args):
        return build(*args).value_and_derivative(x)
    return jnp.vectorize(lambda x, *p: build(*p).value_and_derivative(x))(x, *args)


def millard_activation_rate(params: MillardParams, u, a):
    """`da/dt` (1/s) of OpenSim's `MuscleFirstOrderActivationDynamicModel` [Millard 2013].

        a_c = clip(a, a_min, 1)
        da/dt = (u - a_c) / (tau_a (0.5 + 1.5 a_c))    u > a_c
              = (u - a_c) (0.5 + 1.5 a_c) / tau_d      otherwise

    **Arguments:** `params`: a `MillardParams`; `u`: excitation (-); `a`: activation (-).

    **Returns:** `da/dt` (1/s).
    """
    a_c = params.clamp_activation(a)
    z = 0.5 + 1.5 * a_c
    tau = jnp.where(u > a_c, params.tau_a * z, params.tau_d / z)
    return (u - a_c) / tau


class MillardParams(AbstractFixedWidthMuscle):
    """Parameters of the Millard 2012 equilibrium muscle (OpenSim
    `Millard2012EquilibriumMuscle`) [Millard 2013].

    Defaults are OpenSim 4.6's, the curve fields those of its `ActiveForceLengthCurve`,
    `ForceVelocityCurve` and `FiberForceLengthCurve` (`fal_*`, `fv_*`, `fpe_*`). The
    tendon (slack length, `TendonForceLengthCurve`) is a separate law
    (`tendax.mtu.MillardTendon`), so any tendon can be put in series. Fields may be
    arrays with a leading batch axis.
    """

    F_max: ArrayLike = param(1000.0, unit="N", domain="positive", typical=(1e-3, 1e5))
    """Maximum isometric force (N), OpenSim `max_isometric_force`."""
    l_opt: ArrayLike = param(0.1, unit="m", domain="positive", typical=(1e-3, 0.6))
    """Optimal fiber length (m), `optimal_fiber_length`."""
    alpha_opt: ArrayLike = param(0.0, unit="rad", domain="nonnegative", typical=(1e-3, 1.5))
    """Pennation angle at the optimal fiber length (rad), `pennation_angle_at_optimal`,
    < pi/2."""
    v_max: ArrayLike = param(10.0, unit="1/s", domain="positive", typical=(0.1, 100.0))
    """Maximum contraction velocity in optimal fiber lengths per second (1/s),
    `max_contraction_velocity`."""
    beta: ArrayLike = param(0.1, unit="-", domain="nonnegative", typical=(1e-3, 10.0))
    """Fiber damping (-), `fiber_damping`: force `F_max beta v_norm`; below 0.001 the
    classic undamped model (see the module docstring)."""
    alpha_max: ArrayLike = param(
        math.acos(0.1), unit="rad", domain="nonnegative", typical=(1e-3, 1.5708)
    )
    """Maximum pennation angle (rad), `maximum_pennation_angle`, <= pi/2."""
    tau_a: ArrayLike = param(0.010, unit="s", domain="positive", typical=(1e-4, 1.0))
    """Activation time constant (s), `activation_time_constant`."""
    tau_d: ArrayLike = param(0.040, unit="s", domain="positive", typical=(1e-4, 1.0))
    """Deactivation time constant (s), `deactivation_time_constant`."""
    a_min: ArrayLike = param(0.01, unit="-", domain="fraction", typical=(1e-3, 0.5))
    """Minimum activation (-), `minimum_activation`, < 1 (>= 0.01 for the undamped model)."""
    a_0: ArrayLike = param(0.05, unit="-", domain="fraction", typical=(0.01, 1.0))
    """Initial activation (-), `default_activation` (clamped to `[a_min, 1]`, as OpenSim)."""
    fal_min_length: ArrayLike = param(0.4441, unit="-", domain="nonnegative", typical=(0.1, 0.9))
    """Shortest normalised fiber length with active force (-),
    `ActiveForceLengthCurve/min_norm_active_fiber_length`."""
    fal_transition_length: ArrayLike = param(0.73, unit="-", domain="positive", typical=(0.1, 0.99))
    """End of the shallow ascending limb (-), `transition_norm_fiber_length`."""
    fal_max_length: ArrayLike = param(1.8123, unit="-", domain="positive", typical=(1.01, 3.0))
    """Longest normalised fiber length with active force (-),
    `max_norm_active_fiber_length`."""
    fal_shallow_slope: ArrayLike = param(
        0.8616, unit="-", domain="nonnegative", typical=(1e-2, 5.0)
    )
    """Slope of the shallow ascending limb (-), `shallow_ascending_slope`."""
    fal_min_value: ArrayLike = param(0.1, unit="-", domain="nonnegative", typical=(1e-3, 0.5))
    """Active force-length floor (-), `minimum_value` (0 in the damped model, >= 0.1 in
    the undamped one, as OpenSim)."""
    fv_con_slope_at_vmax: ArrayLike = param(
        0.0, unit="-", domain="nonnegative", typical=(1e-3, 1.0)
    )
    """`d f_V / d v_norm` at `v = -v_max` (-), `ForceVelocityCurve/concentric_slope_at_vmax`."""
    fv_con_slope_near_vmax: ArrayLike = param(
        0.25, unit="-", domain="positive", typical=(1e-2, 1.0)
    )
    """Slope near `-v_max` (-), `concentric_slope_near_vmax`, < 1."""
    fv_iso_slope: ArrayLike = param(5.0, unit="-", domain="positive", typical=(1.0, 50.0))
    """Slope at `v = 0` (-), `isometric_slope`, > 1."""
    fv_ecc_slope_at_vmax: ArrayLike = param(
        0.0, unit="-", domain="nonnegative", typical=(1e-3, 1.0)
    )
    """Slope at `v = v_max` (-), `eccentric_slope_at_vmax`."""
    fv_ecc_slope_near_vmax: ArrayLike = param(
        0.15, unit="-", domain="positive", typical=(1e-2, 1.0)
    )
    """Slope near `v_max` (-), `eccentric_slope_near_vmax`, < `fv_ecc_force_max - 1`."""
    fv_ecc_force_max: ArrayLike = param(1.4, unit="-", domain="positive", typical=(1.01, 3.0))
    """`f_V(v_max)` (-), `max_eccentric_velocity_force_multiplier`, > 1."""
    fv_con_curviness: ArrayLike = param(0.6, unit="-", domain="fraction")
    """Curviness of the shortening branch (-), `concentric_curviness`."""
    fv_ecc_curviness: ArrayLike = param(0.9, unit="-", domain="fraction")
    """Curviness of the lengthening branch (-), `eccentric_curviness`."""
    fpe_strain_at_zero: ArrayLike = param(0.0, unit="-", domain="real", typical=(1e-3, 1.0))
    """Fiber strain where the passive force starts (-),
    `FiberForceLengthCurve/strain_at_zero_force`."""
    fpe_strain_at_one: ArrayLike = param(0.7, unit="-", domain="positive", typical=(1e-2, 3.0))
    """Fiber strain at `f_PE = 1` (-), `strain_at_one_norm_force`."""
    fpe_stiffness_low: ArrayLike | None = param(None, unit="-", domain="positive")
    """Foot stiffness (-), `stiffness_at_low_force`; None (with the other two): 0.2."""
    fpe_stiffness_one: ArrayLike | None = param(None, unit="-", domain="positive")
    """Stiffness at `f_PE = 1` (-), `stiffness_at_one_norm_force`; None:
    `2 / (strain_at_one - strain_at_zero)`."""
    fpe_curviness: ArrayLike | None = param(None, unit="-", domain="fraction")
    """Curviness (-), `curviness`; None: 0.75."""

    @classmethod
    def classic(cls, **kwargs) -> MillardParams:
        """The classic, undamped Millard muscle (`fiber_damping = 0`): OpenSim's
        elastic-tendon model with the fiber velocity from the inverse force-velocity
        curve. Other fields as given (OpenSim's defaults otherwise)."""
        return cls(beta=0.0, **kwargs)

    # -- checks

    def check(self) -> MillardParams:
        """`Params.check`, plus OpenSim's rules on the curves, the pennation and the
        activation (each message names the field and OpenSim's property)."""
        out = super().check()
        if not all(
            is_concrete(v)
            for v in (out.beta, out.a_min, out.alpha_opt, out.alpha_max, out.fal_min_length)
        ):
            return out
        n = {
            k: np.asarray(v, dtype=float)
            for k, v in out._fields().items()
            if v is not None and is_concrete(v)
        }
        damped = n["beta"] >= MIN_DAMPING

        def require(ok, message):
            if not np.all(ok):
                raise ValueError("MillardParams." + message)

        require(
            n["alpha_opt"] < math.pi / 2,
            f"alpha_opt (pennation_angle_at_optimal) must be < pi/2 rad; got {n['alpha_opt']}.",
        )
        require(
            n["alpha_max"] <= math.pi / 2,
            f"alpha_max (maximum_pennation_angle) must be <= pi/2 rad; got {n['alpha_max']}.",
        )
        require(n["a_min"] < 1.0, f"a_min (minimum_activation) must be < 1; got {n['a_min']}.")
        require(
            damped | (n["a_min"] >= 0.01),
            "a_min (minimum_activation) must be >= 0.01 "
            "for the undamped model (beta < 0.001: OpenSim's activation singularity); got "
            f"{n['a_min']}. Raise it, or damp the fiber (beta = 0.1).",
        )
        l0, l1, l3 = n["fal_min_length"], n["fal_transition_length"], n["fal_max_length"]
        require(
            (l1 > l0 + _SQRT_EPS) & (1.0 > l1 + _SQRT_EPS) & (l3 > 1.0 + _SQRT_EPS),
            "fal_min_length < fal_transition_length < 1 < fal_max_length must hold "
            "(OpenSim's min_norm_active_fiber_length < transition_norm_fiber_length < 1 < "
            f"max_norm_active_fiber_length); got {l0}, {l1}, {l3}.",
        )
        y_low = self._fal_min_value_in_use(n["fal_min_value"], damped)
        bound = (1.0 - y_low) / (1.0 - l1)
        require(
            n["fal_shallow_slope"] < bound,
            "fal_shallow_slope (shallow_ascending_slope) "
            f"must be < (1 - minimum_value)/(1 - transition_norm_fiber_length) = {bound}; "
            f"got {n['fal_shallow_slope']}.",
        )
        fmax, c_near, e_near = (
            n["fv_ecc_force_max"],
            n["fv_con_slope_near_vmax"],
            n["fv_ecc_slope_near_vmax"],
        )
        c_at, e_at = self._fv_slopes_at_vmax_in_use(
            n["fv_con_slope_at_vmax"], n["fv_ecc_slope_at_vmax"], c_near, e_near, damped
        )
        require(
            fmax > 1.0,
            f"fv_ecc_force_max (max_eccentric_velocity_force_multiplier) must be > 1; got {fmax}.",
        )
        require(
            n["fv_iso_slope"] > 1.0,
            f"fv_iso_slope (isometric_slope) must be > 1; got {n['fv_iso_slope']}.",
        )
        require(
            (c_near > c_at) & (c_near < 1.0) & (c_near >= _SQRT_EPS),
            "fv_con_slope_near_vmax (concentric_slope_near_vmax) must be in "
            f"(concentric_slope_at_vmax, 1) = ({c_at}, 1); got {c_near}.",
        )
        require(
            c_at < 1.0, f"fv_con_slope_at_vmax (concentric_slope_at_vmax) must be < 1; got {c_at}."
        )
        require(
            (e_near >= e_at) & (e_near < fmax - 1.0) & (e_near >= _SQRT_EPS),
            "fv_ecc_slope_near_vmax (eccentric_slope_near_vmax) must be in "
            f"[eccentric_slope_at_vmax, max_eccentric_velocity_force_multiplier - 1) = "
            f"[{e_at}, {fmax - 1.0}); got {e_near}.",
        )
        e0, e1 = n["fpe_strain_at_zero"], n["fpe_strain_at_one"]
        require(
            e1 > e0,
            "fpe_strain_at_one (strain_at_one_norm_force) must be > "
            f"fpe_strain_at_zero (strain_at_zero_force); got {e1} <= {e0}.",
        )
        optional = [self.fpe_stiffness_low, self.fpe_stiffness_one, self.fpe_curviness]
        require(
            all(v is None for v in optional) or all(v is not None for v in optional),
            "fpe_stiffness_low, fpe_stiffness_one and fpe_curviness (OpenSim's optional "
            "stiffness_at_low_force, stiffness_at_one_norm_force, curviness) must be all "
            "set or all None.",
        )
        if optional[0] is not None and all(
            k in n for k in ("fpe_stiffness_low", "fpe_stiffness_one")
        ):
            k_low, k_one = n["fpe_stiffness_low"], n["fpe_stiffness_one"]
            require(
                k_one > 1.0 / (e1 - e0),
                "fpe_stiffness_one (stiffness_at_one_norm_force) "
                f"must be > 1/(strain_at_one - strain_at_zero) = {1.0 / (e1 - e0)}; got "
                f"{k_one}.",
            )
            require(
                k_low < 1.0 / (e1 - e0),
                "fpe_stiffness_low (stiffness_at_low_force) must "
                f"be < 1/(strain_at_one - strain_at_zero) = {1.0 / (e1 - e0)}; got "
                f"{k_low}.",
            )
        return out

    def _fields(self):
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    # -- the curves OpenSim uses (after its damped / undamped property updates)

    def is_damped(self):
        """`beta >= 0.001` (-): OpenSim's damped model (else the classic, undamped one)."""
        return jnp.asarray(self.beta) >= MIN_DAMPING

    @staticmethod
    def _fal_min_value_in_use(value, damped):
        xp = np if isinstance(damped, np.ndarray | bool) else jnp
        return xp.where(damped, 0.0, xp.maximum(value, 0.1))

    @staticmethod
    def _fv_slopes_at_vmax_in_use(con_at, ecc_at, con_near, ecc_near, damped):
        xp = np if isinstance(damped, np.ndarray | bool) else jnp
        return (
            xp.where(damped, 0.0, xp.maximum(con_at, 0.5 * con_near)),
            xp.where(damped, 0.0, xp.maximum(ecc_at, 0.5 * ecc_near)),
        )

    def _fal_args(self):
        return (
            self.fal_min_length,
            self.fal_transition_length,
            self.fal_max_length,
            self.fal_shallow_slope,
            self._fal_min_value_in_use(self.fal_min_value, self.is_damped()),
        )

    def _fv_args(self):
        c_at, e_at = self._fv_slopes_at_vmax_in_use(
            self.fv_con_slope_at_vmax,
            self.fv_ecc_slope_at_vmax,
            self.fv_con_slope_near_vmax,
            self.fv_ecc_slope_near_vmax,
            self.is_damped(),
        )
        return (
            c_at,
            self.fv_con_slope_near_vmax,
            self.fv_iso_slope,
            e_at,
            self.fv_ecc_slope_near_vmax,
            self.fv_ecc_force_max,
            self.fv_con_curviness,
            self.fv_ecc_curviness,
        )

    def _fv_inverse_args(self):
        return (
            0.5 * self.fv_con_slope_near_vmax,
            self.fv_con_slope_near_vmax,
            self.fv_iso_slope,
            0.5 * self.fv_ecc_slope_near_vmax,
            self.fv_ecc_slope_near_vmax,
            self.fv_ecc_force_max,
            self.fv_con_curviness,
            self.fv_ecc_curviness,
        )

    def _fpe_args(self):
        e0, e1 = self.fpe_strain_at_zero, self.fpe_strain_at_one
        fitted = self.fpe_stiffness_one is None
        return (
            e0,
            e1,
            0.2 if fitted else self.fpe_stiffness_low,
            2.0 / (jnp.asarray(e1) - e0) if fitted else self.fpe_stiffness_one,
            0.75 if fitted else self.fpe_curviness,
        )

    def active_force_length_curve(self):
        """The `BezierCurve` of `f_L` OpenSim uses (unbatched fields)."""
        return millard_active_force_length_curve(*self._fal_args())

    def force_velocity_curve(self):
        """The `BezierCurve` of `f_V` OpenSim uses (unbatched fields)."""
        return millard_force_velocity_curve(*self._fv_args())

    def force_velocity_inverse_curve(self):
        """OpenSim's `ForceVelocityInverseCurve` of this muscle (slopes at `±v_max` half
        the slopes near them; unbatched fields)."""
        return millard_force_velocity_inverse_curve(*self._fv_inverse_args())

    def fiber_force_length_curve(self):
        """The `BezierCurve` of `f_PE` (unbatched fields)."""
        return millard_fiber_force_length_curve(*self._fpe_args())

    def active_force_length(self, l_norm):
        """`f_L(l/l_opt)` (-), the curve OpenSim uses."""
        return _curve_eval(millard_active_force_length_curve, l_norm, *self._fal_args())[0]

    def active_force_length_slope(self, l_norm):
        """`d f_L / d(l/l_opt)` (-)."""
        return _curve_eval(millard_active_force_length_curve, l_norm, *self._fal_args())[1]

    def passive_force_length(self, l_norm):
        """`f_PE(l/l_opt)` (-)."""
        return _curve_eval(millard_fiber_force_length_curve, l_norm, *self._fpe_args())[0]

    def passive_force_length_slope(self, l_norm):
        """`d f_PE / d(l/l_opt)` (-)."""
        return _curve_eval(millard_fiber_force_length_curve, l_norm, *self._fpe_args())[1]

    def force_velocity(self, v_norm):
        """`f_V(v/(v_max l_opt))` (-), the curve OpenSim uses."""
        return _curve_eval(millard_force_velocity_curve, v_norm, *self._fv_args())[0]

    def force_velocity_slope(self, v_norm):
        """`d f_V / d v_norm` (-)."""
        return _curve_eval(millard_force_velocity_curve, v_norm, *self._fv_args())[1]

    def force_velocity_inverse(self, f_v):
        """`v_norm` (-) at `f_V = f_v`: OpenSim's `ForceVelocityInverseCurve` (the exact
        inverse of `force_velocity` with the default slopes at `±v_max` of the undamped
        model, half those near `v_max`)."""
        return _curve_eval(millard_force_velocity_inverse_curve, f_v, *self._fv_inverse_args())[0]

    def clamp_activation(self, a):
        """`clip(a, a_min, 1)` (-), the activation the curves see."""
        return jnp.clip(a, self.a_min, 1.0)

    def activation_rate(self, u, a):
        """`da/dt` (1/s), see `millard_activation_rate`."""
        return millard_activation_rate(self, u, a)

    def minimum_fiber_length(self):
        """`max(l_min_active l_opt, l_opt sin(alpha_opt) / sin(alpha_max))` (m), OpenSim's
        minimum fiber length (the pennation bound is `0.01 l_opt` for `alpha_max = 0`)."""
        h = self.l_opt * jnp.sin(self.alpha_opt)
        s = jnp.sin(self.alpha_max)
        pennated = jnp.where(
            jnp.asarray(self.alpha_max) > _SIGNIFICANT_REAL,
            h / jnp.where(s > 0, s, 1.0),
            0.01 * self.l_opt,
        )
        return jnp.maximum(
            _SIGNIFICANT_REAL, jnp.maximum(self.fal_min_length * self.l_opt, pennated)
        )

    # -- the muscle-tendon unit's interface (`AbstractMuscle`)

    def optimal_fiber_length(self):
        """`l_opt` (m)."""
        return self.l_opt

    def pennation_at_optimal(self):
        """`alpha_opt` (rad)."""
        return self.alpha_opt

    def _velocity_scale(self):
        return self.v_max * self.l_opt

    def fiber_force_parts(self, a, l):
        """`(F_max a_c f_L, F_max f_PE, F_max beta / (v_max l_opt))` [Millard 2013] at the
        clamped activation `a_c`: the fiber force is `F_max (a_c f_L f_V + f_PE + beta
        v_norm)`; the damping is 0 for `beta < 0.001` (OpenSim's classic model)."""
        ln = l / self.l_opt
        beta = jnp.where(self.is_damped(), self.beta, 0.0)
        return (
            self.F_max * self.clamp_activation(a) * self.active_force_length(ln),
            self.F_max * self.passive_force_length(ln),
            self.F_max * beta / self._velocity_scale(),
        )

    def force_velocity_multiplier(self, v, a):
        """`f_V(v / (v_max l_opt))` (-), independent of `a`."""
        del a
        return self.force_velocity(v / self._velocity_scale())

    def force_velocity_multiplier_slope(self, v, a):
        """`d f_V / d v` (s/m)."""
        del a
        scale = self._velocity_scale()
        return self.force_velocity_slope(v / scale) / scale

    def undamped_fiber_velocity(self, f, a):
        """`v` (m/s) with `f_V(v) = f`.

        Undamped model: OpenSim's `ForceVelocityInverseCurve` (`force_velocity_inverse`)
        times `v_max l_opt`, defined for every `f`. Damped model (whose `f_V` is flat
        beyond `±v_max`): the exact inverse of `force_velocity` for `0 < f < f_V(v_max)`,
        NaN outside (the damped velocity solve brackets its root without it).
        """
        del a
        f = jnp.asarray(f, dtype=float)
        damped = self.is_damped()
        # Both are inverses of a force-velocity curve; only the slopes at +-v_max differ
        # (0 for the damped curve, half the slopes near v_max for OpenSim's inverse).
        c_at, c_near, iso, e_at, e_near, fmax, cc, ce = self._fv_inverse_args()
        args = (
            jnp.where(damped, 0.0, c_at),
            c_near,
            iso,
            jnp.where(damped, 0.0, e_at),
            e_near,
            fmax,
            cc,
            ce,
        )
        inside = (f > 0) & (f < fmax)
        v = _curve_eval(
            millard_force_velocity_inverse_curve,
            jnp.where(damped, jnp.clip(f, 0.0, fmax), f),
            *args,
        )[0]
        return jnp.where(damped & ~inside, jnp.nan, v) * self._velocity_scale()

    def initial_activation_state(self):
        """`(clip(a_0, a_min, 1),)` (OpenSim clamps the default activation)."""
        return jnp.reshape(self.clamp_activation(jnp.asarray(self.a_0, dtype=float)), (1,))

    def activation_state_rate(self, u, z):
        """`(da/dt,)` (1/s), see `millard_activation_rate`."""
        return jnp.reshape(self.activation_rate(u, z[0]), (1,))

    def activation(self, z):
        """The state's activation clipped to `[a_min, 1]`, as OpenSim reports it."""
        return self.clamp_activation(z[..., -1])
