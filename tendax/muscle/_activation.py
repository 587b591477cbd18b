"""Neural commands `u(t)` and the activation dynamics [M12, eqs. 13-14].

A command is a small `equinox.Module`: calling it gives `u(t)`, and `jump_ts()` lists
the times where `u` (or its slope) is discontinuous, which the step-size controller
must land on instead of stepping blindly across (`docs/muscle.md#activation-dynamics`).
The paper's tetanus is `u(t) = h(t) - h(t - 0.5)` [M12 §3.3].
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

from .._internal._errors import raise_if_failed
from .._internal._validate import (
    check_finite,
    check_nonnegative,
    check_positive,
    check_ts,
    is_concrete,
)
from ..solvers import integrate, make_solver


class Command(eqx.Module):
    """Base class of the neural commands `u(t)` (dimensionless, usually in [0, 1])."""

    def __call__(self, t):  # pragma: no cover - abstract
        raise NotImplementedError

    def jump_ts(self) -> Array:  # pragma: no cover - abstract
        """Sorted times (s) where `u` or its slope jumps."""
        raise NotImplementedError


class Pulse(Command):
    """Rectangular pulse `u = amplitude (h(t - t_on) - h(t - t_on - duration))`.

    `h` is the Heaviside step with `h(0) = 1`. The tetanus of [M12 §3.3] is
    `Pulse(t_on=0, duration=0.5)`; a twitch is a short pulse.
    """

    t_on: ArrayLike = 0.0
    """Onset time (s)."""
    duration: ArrayLike = 0.5
    """Pulse length (s)."""
    amplitude: ArrayLike = 1.0
    """Command level during the pulse (-)."""

    def __check_init__(self):
        check_nonnegative("Pulse.t_on", self.t_on, unit="s")
        check_positive("Pulse.duration", self.duration, unit="s")
        check_finite("Pulse.amplitude", self.amplitude)

    def __call__(self, t):
        on = (t >= self.t_on) & (t < self.t_on + self.duration)
        return jnp.where(on, self.amplitude, 0.0)

    def jump_ts(self) -> Array:
        return jnp.stack([jnp.asarray(self.t_on, float),
                          jnp.asarray(self.t_on + self.duration, float)])


class Ramp(Command):
    """Linear ramp from 0 at `t_start` to `amplitude` at `t_end`, then held.

    Continuous, with slope jumps at `t_start` and `t_end`.
    """

    t_start: ArrayLike = 0.0
    """Start of the ramp (s)."""
    t_end: ArrayLike = 0.2
    """End of the ramp (s), > `t_start`."""
    amplitude: ArrayLike = 1.0
    """Level reached at `t_end` (-)."""

    def __check_init__(self):
        check_nonnegative("Ramp.t_start", self.t_start, unit="s")
        if is_concrete(self.t_end) and is_concrete(self.t_start):
            check_positive("Ramp.t_end - Ramp.t_start",
                           np.asarray(self.t_end) - np.asarray(self.t_start), unit="s")
        check_finite("Ramp.amplitude", self.amplitude)

    def __call__(self, t):
        frac = (t - self.t_start) / (self.t_end - self.t_start)
        return self.amplitude * jnp.clip(frac, 0.0, 1.0)

    def jump_ts(self) -> Array:
        return jnp.stack([jnp.asarray(self.t_start, float),
                          jnp.asarray(self.t_end, float)])


class Samples(Command):
    """A command given by samples `(times, values)`: piecewise linear, held, or a spline.

    Outside `[times[0], times[-1]]` the end values are held. With `hold="zero"`
    (zero-order hold) `u(t) = values[k]` on `[times[k], times[k+1])`. With
    `hold="spline"` `u` is the natural cubic spline of the samples (C², zero curvature
    at both ends: OpenSim's degree-3 `GCVSpline` with zero error variance, as a
    `PrescribedController` of a sampled excitation gives it), so only the two ends are
    jump times, not every sample; it needs at least 3 samples and can overshoot the
    samples between them where the record changes abruptly (a step: use `"linear"`).
    `values` of shape `(M, N)` holds one record per member of a batch (each muscle of a
    model its own excitation, at the shared `times`): `tendax.mtu.simulate_contraction`
    pairs record `m` with member `m`.
    """

    times: Array
    """Sample times (s), 1-D, strictly increasing."""
    values: Array
    """Command samples (-), shape `(N,)` as `times`, or `(M, N)` for `M` records."""
    hold: str = eqx.field(static=True, default="linear")
    """`"linear"` (interpolate), `"zero"` (zero-order hold) or `"spline"` (natural cubic
    spline)."""
    coefficients: Array | None = None
    """With `hold="spline"`: per segment `[t_k, t_{k+1}]` the coefficients `(b, c, d)` of
    `u = values[k] + b s + c s^2 + d s^3`, `s = t - t_k`, shape `(3, N - 1)` (or
    `(M, 3, N - 1)`), in 1/s, 1/s^2, 1/s^3; else None."""

    def __init__(self, times, values, hold: str = "linear"):
        if hold not in ("linear", "zero", "spline"):
            raise ValueError(f"Samples.hold must be 'linear', 'zero' or 'spline', got "
                             f"{hold!r}.")
        self.times = jnp.asarray(times, dtype=float)
        self.values = jnp.asarray(values, dtype=float)
        self.hold = hold
        if (self.times.ndim != 1 or self.values.ndim not in (1, 2)
                or self.values.shape[-1:] != self.times.shape):
            raise ValueError(
                "Samples needs 1-D times and values of the same length (or values of shape "
                f"(M, N) for M records), got shapes {self.times.shape} and "
                f"{self.values.shape}."
            )
        if self.times.size < 2:
            raise ValueError("Samples needs at least two samples.")
        if hold == "spline" and self.times.size < 3:
            raise ValueError("Samples(hold='spline') needs at least 3 samples (a cubic "
                             "spline); use hold='linear' for 2.")
        if is_concrete(self.times):
            check_finite("Samples.values", self.values)
            t = np.asarray(self.times)
            if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0) or t[0] < 0:
                raise ValueError(
                    "Samples.times must be finite, >= 0 and strictly increasing."
                )
        if hold == "spline":
            from .._internal._spline import natural_spline  # the same as SplineLength's

            self.coefficients = (
                natural_spline(self.times, self.values) if self.values.ndim == 1 else
                jax.vmap(natural_spline, in_axes=(None, 0))(self.times, self.values))
        else:
            self.coefficients = None

    @property
    def n_records(self) -> int | None:
        """`M` for `(M, N)` values (one record per batch member), else None."""
        return self.values.shape[0] if self.values.ndim == 2 else None

    def __call__(self, t):
        if self.hold == "linear":
            return jnp.interp(t, self.times, self.values)
        if self.hold == "spline":
            tc = jnp.clip(t, self.times[0], self.times[-1])
            k = jnp.clip(jnp.searchsorted(self.times, tc, side="right") - 1, 0,
                         self.times.size - 2)
            s = tc - self.times[k]
            b, c, d = (self.coefficients[..., j, k] for j in range(3))
            return self.values[..., k] + s * (b + s * (c + s * d))
        k = jnp.clip(jnp.searchsorted(self.times, t, side="right") - 1, 0,
                     self.times.size - 1)
        return self.values[k]

    def jump_ts(self) -> Array:
        if self.hold == "spline":  # C² inside: only the held ends break the slope
            return self.times[jnp.array([0, self.times.size - 1])]
        return self.times


def tetanus(duration=0.5, *, t_on=0.0, amplitude=1.0) -> Pulse:
    """The tetanic command `u = h(t - t_on) - h(t - t_on - duration)` [M12 §3.3].

    The default is the paper's `h(t) - h(t - 0.5)`.
    """
    return Pulse(t_on=t_on, duration=duration, amplitude=amplitude)


def twitch(*, t_on=0.0, width=0.005, amplitude=1.0) -> Pulse:
    """A twitch: a single short rectangular pulse of `width` seconds (default 5 ms)."""
    return Pulse(t_on=t_on, duration=width, amplitude=amplitude)


def activation_rate(params, u, n_e, n_a):
    """Right-hand side of the activation dynamics [M12, eqs. 13-14].

        T_ne n_e' = u - n_e        T_a n_a' = n_e - n_a

    **Arguments:**

    - `params`: a `MuscleParams` (uses `T_ne`, `T_a`).
    - `u`: neural command (-); `n_e`: neural excitation (-); `n_a`: activation (-).

    **Returns:** `(n_e', n_a')` (1/s).
    """
    return (u - n_e) / params.T_ne, (n_e - n_a) / params.T_a


def command_jump_ts(u_fn):
    """Jump times (s) of a `Command`, or None for a plain callable."""
    if not isinstance(u_fn, Command):
        return None
    return u_fn.jump_ts()


def _activation_field(t, y, args):
    params, u_fn = args
    dn_e, dn_a = activation_rate(params, u_fn(t), y[0], y[1])
    return jnp.stack([dn_e, dn_a])


def activation(params, u_fn=None, ts=None, *, solver=None, rtol=1e-10, atol=1e-12,
               max_steps=100_000, jump_ts=None, adjoint=None):
    """Integrate the activation dynamics [M12, eqs. 13-14] from `n_e = n_a = 0`.

    **Arguments:**

    - `params`: a `MuscleParams` (uses `T_ne`, `T_a`).
    - `u_fn`: the command, a `Command` (its jumps go to the step-size controller)
      or any callable `t -> u`; default the tetanus `h(t) - h(t - 0.5)`.
    - `ts`: save times (s), 1-D, non-decreasing, in `[0, ts[-1]]`, `ts[-1] > 0`.
    - `solver`, `rtol`, `atol`, `max_steps`: as `tendax.string.simulate`.
    - `jump_ts`: extra discontinuity times (s) for a plain callable `u_fn`.
    - `adjoint`: a diffrax adjoint; None = `RecursiveCheckpointAdjoint` (reverse
      mode, `jax.grad`); pass `diffrax.ForwardMode()` for `jax.jvp`/`jacfwd`.

    **Returns:** `(n_e, n_a)`, each shaped like `ts`.

    **Raises:** `ValueError` for bad `ts` or time constants, `rtol`/`atol` not finite
    and > 0, `max_steps` not a positive integer; `SolverError` when the solve fails.
    """
    params = params.check()
    u_fn = tetanus() if u_fn is None else u_fn
    if ts is None:
        raise ValueError("activation needs ts, the save times (s).")
    ts = jnp.asarray(ts, dtype=float)
    check_ts(ts)
    if jump_ts is None:
        jump_ts = command_jump_ts(u_fn)
    # Under the caller's jit the result cannot be read: diffrax raises instead.
    traced = not all(is_concrete(x) for x in jax.tree_util.tree_leaves((params, u_fn, ts)))
    ys, _, result = integrate(
        _activation_field, jnp.zeros(2), ts[-1], ts, (params, u_fn),
        solver=make_solver(solver), rtol=rtol, atol=atol, max_steps=max_steps,
        dt0=1e-4, jump_ts=jump_ts, adjoint=adjoint, throw=traced,
    )
    raise_if_failed(result, what="tendax.muscle.activation", max_steps=max_steps)
    return ys[:, 0], ys[:, 1]
