"""Segmented quintic Bézier curves, as OpenSim 4.6 builds the Millard 2012 muscle's curves.

[Millard 2013] (Millard, Uchida, Seth & Delp, *J. Biomech. Eng.* 135(2):021005, 2013)
writes each curve of its muscle as a chain of quintic Bézier segments `(x(u), y(u))`,
`u in [0, 1]`, with straight lines beyond the ends. OpenSim 4.6 builds them in
`SmoothSegmentedFunctionFactory` (control points from the curve properties: each
segment a "corner" between two points with given slopes, `calcQuinticBezierCornerControlPoints`)
and evaluates them in `SmoothSegmentedFunction` / `SegmentedQuinticBezierToolkit`
(find the segment, solve `x(u) = x` for `u` by Newton, then `y(u)` and
`dy/dx = y'(u) / x'(u)`). This module is written from that source, in JAX:

- `BezierCurve`: the control points and the lines beyond them; `curve(x)` and
  `curve.derivative(x)`, elementwise, jittable and vmappable;
- `u` is found by a fixed count of Newton steps kept inside a sign bracket
  (bisection where a step would leave it; machine precision on these curves); it is
  differentiated by the
  implicit-function theorem (one Newton step from the gradient-stopped root), so
  derivatives with respect to `x` and to the curve's parameters are exact;
- the factories `millard_*_curve` build the curves from OpenSim's properties
  (`ActiveForceLengthCurve`, `ForceVelocityCurve`, `ForceVelocityInverseCurve`,
  `FiberForceLengthCurve`, `TendonForceLengthCurve`), with OpenSim's constants.

`tests/test_muscle_millard.py` checks every curve against OpenSim's own curve
objects (value and slope, in and beyond the Bézier domain).
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

#: OpenSim's threshold below which two corner slopes count as parallel (sqrt(eps)).
_ROOT_EPS = math.sqrt(2.220446049250313e-16)
#: Bernstein-to-power-basis matrix of the quintic: `X(u) = sum_j (M P)_j u^j` with
#: `M[j, k] = C(5, k) C(5 - k, j - k) (-1)^(j - k)` (OpenSim evaluates this expanded form).
_TO_POWER = np.array(
    [
        [
            math.comb(5, k) * math.comb(5 - k, j - k) * (-1) ** (j - k) if j >= k else 0
            for k in range(6)
        ]
        for j in range(6)
    ],
    dtype=float,
)
#: Safeguarded Newton steps of the `X(u) = x` solve: a fixed count (one compiled loop
#: body), measured to reach |X(u) - x| <= 2e-15 on every segment of the curves of
#: `tests/test_muscle_millard.py`, the flat-ended inverse curves included (12 suffice).
_NEWTON_STEPS = 16
#: Derivative in the power basis, padded to 6 coefficients: `(D a)_j = (j + 1) a_{j+1}`.
_DERIVATIVE = np.diag(np.arange(1.0, 6.0), 1)


def _powers(u):
    """`(1, u, u^2, u^3, u^4, u^5)` (products, so exact derivatives at `u = 0`)."""
    u2 = u * u
    u4 = u2 * u2
    return jnp.stack([jnp.ones_like(u), u, u2, u2 * u, u4, u4 * u])


def _solve_parameter(ax, dax, x):
    """`u` in `[0, 1]` with `X(u) = ax . powers(u) = x`, `X` increasing, `dax` the
    coefficients of `X'`: Newton from the secant guess, kept inside the sign bracket
    (bisection where a step would leave it), a fixed number of steps."""
    x0 = ax[0]
    span = jnp.sum(ax) - x0
    u = jnp.clip((x - x0) / jnp.where(span > 0, span, 1.0), 0.0, 1.0)

    def step(_, state):
        u, lo, hi = state
        p = _powers(u)
        f = ax @ p - x
        d = dax @ p
        lo, hi = jnp.where(f < 0, u, lo), jnp.where(f > 0, u, hi)
        new = u - f / jnp.where(d > 0, d, 1.0)
        bad = (d <= 0) | (new < lo) | (new > hi)
        return jnp.where(f == 0, u, jnp.where(bad, 0.5 * (lo + hi), new)), lo, hi

    zero = jnp.zeros_like(u)
    return jax.lax.fori_loop(0, _NEWTON_STEPS, step, (u, zero, zero + 1.0))[0]


def scale_curviness(curviness):
    """OpenSim's `scaleCurviness`: a curviness in `[0, 1]` to `0.1 + 0.8 curviness`."""
    return 0.1 + 0.8 * curviness


def corner_control_points(x0, y0, dydx0, x1, y1, dydx1, c):
    """The 6 control points of a quintic Bézier "corner" from `(x0, y0)` with slope
    `dydx0` to `(x1, y1)` with slope `dydx1` (OpenSim's
    `calcQuinticBezierCornerControlPoints`).

    The two lines meet at `(x_C, y_C)` (the midpoint in `x` when they are parallel);
    the inner control points sit at the fraction `c` of the way from each end to it:
    `(x0, m0, m0, m1, m1, x1)` with `m_i = p_i + c (C - p_i)`.

    **Arguments:** the two end points and slopes; `c`: the scaled curviness (-), in
    `[0, 1]` (`scale_curviness` of the property).

    **Returns:** `(xs, ys)`, each of shape `(6,)`.
    """
    parallel = jnp.abs(dydx0 - dydx1) <= _ROOT_EPS
    denom = jnp.where(parallel, 1.0, dydx0 - dydx1)
    xC = jnp.where(parallel, 0.5 * (x1 + x0), (y1 - y0 - x1 * dydx1 + x0 * dydx0) / denom)
    yC = (xC - x1) * dydx1 + y1
    x0m, y0m = x0 + c * (xC - x0), y0 + c * (yC - y0)
    x1m, y1m = x1 + c * (xC - x1), y1 + c * (yC - y1)
    xs = jnp.stack(jnp.broadcast_arrays(x0, x0m, x0m, x1m, x1m, x1))
    ys = jnp.stack(jnp.broadcast_arrays(y0, y0m, y0m, y1m, y1m, y1))
    return xs, ys


class BezierCurve(eqx.Module):
    """A smooth segmented curve: quintic Bézier segments in `[x0, x1]`, lines beyond.

    OpenSim's `SmoothSegmentedFunction`:

        y(x) = y0 + dydx0 (x - x0)                     x < x0
             = Y_i(u),  X_i(u) = x,  X_i(0) <= x < X_i(1)   x0 <= x <= x1
             = y1 + dydx1 (x - x1)                     x > x1

    with `X_i`, `Y_i` the quintic Bézier polynomials of segment `i`. Build one with a
    `millard_*_curve` factory; evaluate elementwise with `curve(x)`,
    `curve.derivative(x)` or `curve.value_and_derivative(x)`. Unbatched (one curve):
    `jax.vmap` over curves for a batch.
    """

    ctrl_x: Array
    """`x` control points (-), shape `(segments, 6)`."""
    ctrl_y: Array
    """`y` control points (-), shape `(segments, 6)`."""
    x0: Array
    """Left end of the Bézier domain (-)."""
    x1: Array
    """Right end of the Bézier domain (-)."""
    y0: Array
    """`y(x0)` (-)."""
    y1: Array
    """`y(x1)` (-)."""
    dydx0: Array
    """Slope of the line left of `x0` (-)."""
    dydx1: Array
    """Slope of the line right of `x1` (-)."""

    @classmethod
    def from_corners(cls, corners, x0, x1, y0, y1, dydx0, dydx1) -> BezierCurve:
        """A curve from its corners, each the arguments `(x0, y0, dydx0, x1, y1, dydx1, c)`
        of `corner_control_points` (built in one vectorised call), and its end data."""
        cols = [
            jnp.stack(jnp.broadcast_arrays(*(jnp.asarray(c[i], dtype=float) for c in corners)))
            for i in range(7)
        ]
        xs, ys = corner_control_points(*cols)
        return cls(
            xs.T, ys.T, *(jnp.asarray(v, dtype=float) for v in (x0, x1, y0, y1, dydx0, dydx1))
        )

    def inverse(self) -> BezierCurve:
        """The inverse curve `x(y)` (OpenSim builds `ForceVelocityInverseCurve` so):
        the same segments with `x` and `y` swapped, lines of slopes `1/dydx` beyond."""
        return BezierCurve(
            self.ctrl_y,
            self.ctrl_x,
            self.y0,
            self.y1,
            self.x0,
            self.x1,
            1.0 / self.dydx0,
            1.0 / self.dydx1,
        )

    def _value_and_derivative(self, x):
        """`(y, dy/dx)` at a scalar `x`."""
        xin = jnp.clip(x, self.x0, self.x1)
        # OpenSim's calcIndex: the first segment with X_i(0) <= x < X_i(1), the last at
        # the right end.
        idx = jnp.sum(xin >= self.ctrl_x[1:, 0])
        px = jax.lax.dynamic_index_in_dim(self.ctrl_x, idx, keepdims=False)
        py = jax.lax.dynamic_index_in_dim(self.ctrl_y, idx, keepdims=False)
        # Power-basis coefficients of X, Y and (padded with a zero) of X', Y'.
        ax, ay = _TO_POWER @ px, _TO_POWER @ py
        dax, day = _DERIVATIVE @ ax, _DERIVATIVE @ ay
        stop = jax.lax.stop_gradient
        u0 = stop(_solve_parameter(stop(ax), stop(dax), stop(xin)))
        # One Newton step from the converged root: the value unchanged (the residual is
        # at rounding level) and the implicit-function derivative in `x` and the curve.
        p0 = _powers(u0)
        d0 = dax @ p0
        u = u0 - (ax @ p0 - xin) / jnp.where(d0 != 0, d0, 1.0)
        p = _powers(u)
        y_in = ay @ p
        dydx_in = (day @ p) / (dax @ p)
        left, right = x < self.x0, x > self.x1
        y = jnp.where(
            left,
            self.y0 + self.dydx0 * (x - self.x0),
            jnp.where(right, self.y1 + self.dydx1 * (x - self.x1), y_in),
        )
        dydx = jnp.where(left, self.dydx0, jnp.where(right, self.dydx1, dydx_in))
        return y, dydx

    def value_and_derivative(self, x):
        """`(y(x), dy/dx(x))` (-), elementwise over `x`."""
        x = jnp.asarray(x, dtype=float)
        if x.ndim == 0:
            return self._value_and_derivative(x)
        return jnp.vectorize(self._value_and_derivative)(x)

    def __call__(self, x):
        """`y(x)` (-), elementwise."""
        return self.value_and_derivative(x)[0]

    def derivative(self, x):
        """`dy/dx` (-), elementwise (the end slopes beyond the Bézier domain)."""
        return self.value_and_derivative(x)[1]


def millard_active_force_length_curve(
    min_length=0.4441,
    transition_length=0.73,
    max_length=1.8123,
    shallow_slope=0.8616,
    min_value=0.1,
) -> BezierCurve:
    """Active force-length curve `f_L(l/l_opt)` (-) [Millard 2013], OpenSim's
    `ActiveForceLengthCurve` (`createFiberActiveForceLengthCurve`, curviness 1).

    Five corners through `(l_min, f_min)`, the shallow ascending limb of slope
    `shallow_slope` up to `0.95`, the plateau `f_L(1) = 1` and the descending limb
    to `(l_max, f_min)`; `f_L = f_min` (flat) beyond `[l_min, l_max]`.

    **Arguments** (defaults OpenSim's): `min_length`: `min_norm_active_fiber_length`;
    `transition_length`: `transition_norm_fiber_length`; `max_length`:
    `max_norm_active_fiber_length` (all over `l_opt`, `0 <= l_min < l_trans < 1 < l_max`);
    `shallow_slope`: `shallow_ascending_slope`, in `[0, (1 - f_min)/(1 - l_trans))`;
    `min_value`: `minimum_value`, >= 0.

    **Returns:** a `BezierCurve`.
    """
    x0, x1, x2, x3 = min_length, transition_length, 1.0, max_length
    ylow, dydx = min_value, shallow_slope
    c = scale_curviness(1.0)
    x_delta = 0.05 * x2
    xs = x2 - x_delta
    y0, y1 = 0.0, 1.0 - dydx * (xs - x1)
    dydx01 = 1.25 * (y1 - y0) / (x1 - x0)
    x01, y01 = x0 + 0.5 * (x1 - x0), y0 + 0.5 * (y1 - y0)
    x1s, y1s = x1 + 0.5 * (xs - x1), y1 + 0.5 * (1.0 - y1)
    x23 = (x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta))
    y23 = 0.5
    dydx23 = -1.0 / ((x3 - x_delta) - (x2 + x_delta))
    corners = [
        (x0, ylow, 0.0, x01, y01, dydx01, c),
        (x01, y01, dydx01, x1s, y1s, dydx, c),
        (x1s, y1s, dydx, x2, 1.0, 0.0, c),
        (x2, 1.0, 0.0, x23, y23, dydx23, c),
        (x23, y23, dydx23, x3, ylow, 0.0, c),
    ]
    return BezierCurve.from_corners(corners, x0, x3, ylow, ylow, 0.0, 0.0)


def _force_velocity_corners(
    f_ecc_max,
    slope_con_vmax,
    slope_con_near,
    slope_iso,
    slope_ecc_vmax,
    slope_ecc_near,
    con_curviness,
    ecc_curviness,
):
    cC, cE = scale_curviness(con_curviness), scale_curviness(ecc_curviness)
    y_near_c = 0.5 * slope_con_near * 0.1 + 0.5 * slope_con_vmax * 0.1
    y_near_e = f_ecc_max - 0.5 * slope_ecc_near * 0.1 - 0.5 * slope_ecc_vmax * 0.1
    return [
        (-1.0, 0.0, slope_con_vmax, -0.9, y_near_c, slope_con_near, cC),
        (-0.9, y_near_c, slope_con_near, 0.0, 1.0, slope_iso, cC),
        (0.0, 1.0, slope_iso, 0.9, y_near_e, slope_ecc_near, cE),
        (0.9, y_near_e, slope_ecc_near, 1.0, f_ecc_max, slope_ecc_vmax, cE),
    ]


def millard_force_velocity_curve(
    con_slope_at_vmax=0.0,
    con_slope_near_vmax=0.25,
    iso_slope=5.0,
    ecc_slope_at_vmax=0.0,
    ecc_slope_near_vmax=0.15,
    ecc_force_max=1.4,
    con_curviness=0.6,
    ecc_curviness=0.9,
) -> BezierCurve:
    """Force-velocity curve `f_V(v / (v_max l_opt))` (-) [Millard 2013], OpenSim's
    `ForceVelocityCurve` (`createFiberForceVelocityCurve`).

    Four corners through `(-1, 0)`, `(-0.9, .)`, `(0, 1)` (slope `iso_slope`),
    `(0.9, .)` and `(1, ecc_force_max)`; lines of the slopes at `v_max` beyond `±1`.

    **Arguments** (OpenSim's property names and defaults): `con_slope_at_vmax`
    (`concentric_slope_at_vmax`, in `[0, 1)`), `con_slope_near_vmax`
    (`concentric_slope_near_vmax`, in `(con_slope_at_vmax, 1]`), `iso_slope`
    (`isometric_slope`, > 1), `ecc_slope_at_vmax` (`eccentric_slope_at_vmax`,
    in `[0, ecc_force_max - 1)`), `ecc_slope_near_vmax` (`eccentric_slope_near_vmax`,
    in `[ecc_slope_at_vmax, ecc_force_max - 1)`), `ecc_force_max`
    (`max_eccentric_velocity_force_multiplier`, > 1), `con_curviness`,
    `ecc_curviness` (`concentric_curviness`, `eccentric_curviness`, in `[0, 1]`).

    **Returns:** a `BezierCurve`.
    """
    corners = _force_velocity_corners(
        ecc_force_max,
        con_slope_at_vmax,
        con_slope_near_vmax,
        iso_slope,
        ecc_slope_at_vmax,
        ecc_slope_near_vmax,
        con_curviness,
        ecc_curviness,
    )
    return BezierCurve.from_corners(
        corners, -1.0, 1.0, 0.0, ecc_force_max, con_slope_at_vmax, ecc_slope_at_vmax
    )


def millard_force_velocity_inverse_curve(
    con_slope_at_vmax=0.1,
    con_slope_near_vmax=0.25,
    iso_slope=5.0,
    ecc_slope_at_vmax=0.1,
    ecc_slope_near_vmax=0.15,
    ecc_force_max=1.4,
    con_curviness=0.6,
    ecc_curviness=0.9,
) -> BezierCurve:
    """The inverse `v(f_V)` (-) of `millard_force_velocity_curve` with the same
    arguments, OpenSim's `ForceVelocityInverseCurve` (defaults OpenSim's: its slopes at
    `v_max` are 0.1, they must be > 0 for the lines beyond to exist).

    **Returns:** a `BezierCurve` in `f_V` (the segments with `x` and `y` swapped).
    """
    return millard_force_velocity_curve(
        con_slope_at_vmax,
        con_slope_near_vmax,
        iso_slope,
        ecc_slope_at_vmax,
        ecc_slope_near_vmax,
        ecc_force_max,
        con_curviness,
        ecc_curviness,
    ).inverse()


def millard_fiber_force_length_curve(
    strain_at_zero_force=0.0,
    strain_at_one_norm_force=0.7,
    stiffness_at_low_force=None,
    stiffness_at_one_norm_force=None,
    curviness=None,
) -> BezierCurve:
    """Passive fiber force-length curve `f_PE(l/l_opt)` (-) [Millard 2013], OpenSim's
    `FiberForceLengthCurve` (`createFiberForceLengthCurve`).

    Zero up to `1 + e_0`, two corners (a foot of slope `k_low`, then up to
    `f_PE(1 + e_1) = 1` with slope `k_1`), the line of slope `k_1` beyond.

    **Arguments:** `strain_at_zero_force` (`e_0`) and `strain_at_one_norm_force`
    (`e_1 > e_0`); the optional `stiffness_at_low_force` (`k_low`, in
    `(0, 1/(e_1 - e_0))`), `stiffness_at_one_norm_force` (`k_1 > 1/(e_1 - e_0)`) and
    `curviness` (in `[0, 1]`): all three or none, as OpenSim; none gives OpenSim's fit
    `k_low = 0.2`, `k_1 = 2/(e_1 - e_0)`, curviness 0.75.

    **Returns:** a `BezierCurve`.
    """
    e0, e1 = strain_at_zero_force, strain_at_one_norm_force
    k_low = 0.2 if stiffness_at_low_force is None else stiffness_at_low_force
    k_iso = 2.0 / (e1 - e0) if stiffness_at_one_norm_force is None else stiffness_at_one_norm_force
    c = scale_curviness(0.75 if curviness is None else curviness)
    x_zero, x_iso = 1.0 + e0, 1.0 + e1
    dx = jnp.minimum(0.1 / k_iso, 0.1 * (x_iso - x_zero))
    x_low = x_zero + dx
    y_low = k_low * (x_low - (x_zero + 0.5 * (x_low - x_zero)))
    corners = [
        (x_zero, 0.0, 0.0, x_low, y_low, k_low, c),
        (x_low, y_low, k_low, x_iso, 1.0, k_iso, c),
    ]
    return BezierCurve.from_corners(corners, x_zero, x_iso, 0.0, 1.0, 0.0, k_iso)


def millard_tendon_force_length_curve(
    strain_at_one_norm_force=0.049,
    stiffness_at_one_norm_force=None,
    norm_force_at_toe_end=None,
    curviness=None,
) -> BezierCurve:
    """Tendon force-length curve `f_T(l_T/l_s)` (-) [Millard 2013], OpenSim's
    `TendonForceLengthCurve` (`createTendonForceLengthCurve`).

    Zero up to the slack length `l_T/l_s = 1`, a toe of two corners up to `f_toe`,
    then the line of slope `k_1` through `f_T(1 + e_1) = 1`.

    **Arguments:** `strain_at_one_norm_force` (`e_1 > 0`); the optional
    `stiffness_at_one_norm_force` (`k_1 > 1/e_1`), `norm_force_at_toe_end`
    (`f_toe`, in `(0, 1)`) and `curviness` (in `[0, 1]`): all three or none, as
    OpenSim; none gives OpenSim's fit `k_1 = 1.375/e_1`, `f_toe = 2/3`, curviness 0.5.

    **Returns:** a `BezierCurve`.
    """
    e_iso = strain_at_one_norm_force
    k_iso = 1.375 / e_iso if stiffness_at_one_norm_force is None else stiffness_at_one_norm_force
    y_toe = 2.0 / 3.0 if norm_force_at_toe_end is None else norm_force_at_toe_end
    c = scale_curviness(0.5 if curviness is None else curviness)
    x_iso = 1.0 + e_iso
    x_toe = (y_toe - 1.0) / k_iso + x_iso
    x_foot = 1.0 + (x_toe - 1.0) / 10.0
    y_toe_mid = 0.5 * y_toe
    x_toe_mid = (y_toe_mid - 1.0) / k_iso + x_iso
    dydx_toe_mid = y_toe_mid / (x_toe_mid - x_foot)
    x_toe_ctrl = x_foot + 0.5 * (x_toe_mid - x_foot)
    y_toe_ctrl = dydx_toe_mid * (x_toe_ctrl - x_foot)
    corners = [
        (1.0, 0.0, 0.0, x_toe_ctrl, y_toe_ctrl, dydx_toe_mid, c),
        (x_toe_ctrl, y_toe_ctrl, dydx_toe_mid, x_toe, y_toe, k_iso, c),
    ]
    return BezierCurve.from_corners(corners, 1.0, x_toe, 0.0, y_toe, 0.0, k_iso)
