"""Prescribed muscle-tendon lengths `l_MT(t)` and excitations from files.

A path is a small `equinox.Module`: `path(t)` is the MTU length (m), `path.velocity(t)`
its rate (m/s, > 0 lengthening) and `path.jump_ts()` the times where the velocity
jumps, which the step-size controller must land on (like a `tendax.muscle.Command`).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

from .._internal._spline import natural_spline
from .._internal._validate import check_finite, check_nonnegative, check_positive, is_concrete
from ..muscle import Samples


class LengthPath(eqx.Module):
    """Base class of the prescribed MTU lengths."""

    def __call__(self, t):  # pragma: no cover - abstract
        raise NotImplementedError

    def velocity(self, t):  # pragma: no cover - abstract
        raise NotImplementedError

    def jump_ts(self):
        """Sorted times (s) where the velocity jumps (None: smooth)."""
        return None


class FixedLength(LengthPath):
    """Both ends held: `l_MT(t) = length` (a fixed-end, isometric contraction)."""

    length: ArrayLike
    """MTU length (m)."""

    def __check_init__(self):
        check_positive("FixedLength.length", self.length, unit="m")

    def __call__(self, t):
        return jnp.asarray(self.length, dtype=float) + 0.0 * t

    def velocity(self, t):
        return 0.0 * t


class Isokinetic(LengthPath):
    """A constant-speed ramp: `l_MT = length + speed clip(t - t_start, 0, duration)`.

    `speed > 0` stretches the unit (eccentric), `speed < 0` shortens it (concentric);
    held at `length` before `t_start` and at the end length after the ramp.
    """

    length: ArrayLike
    """MTU length before the ramp (m)."""
    speed: ArrayLike
    """Ramp speed (m/s), > 0 stretch, < 0 shortening."""
    t_start: ArrayLike = 0.0
    """Start of the ramp (s)."""
    duration: ArrayLike = 1.0
    """Length of the ramp (s)."""

    def __check_init__(self):
        check_positive("Isokinetic.length", self.length, unit="m")
        check_finite("Isokinetic.speed", self.speed)
        check_nonnegative("Isokinetic.t_start", self.t_start, unit="s")
        check_positive("Isokinetic.duration", self.duration, unit="s")

    def __call__(self, t):
        return self.length + self.speed * jnp.clip(t - self.t_start, 0.0, self.duration)

    def velocity(self, t):
        on = (t >= self.t_start) & (t < self.t_start + self.duration)
        return jnp.where(on, self.speed, 0.0)

    def jump_ts(self):
        return jnp.stack([jnp.asarray(self.t_start, float),
                          jnp.asarray(self.t_start + self.duration, float)])


class Sinusoid(LengthPath):
    """`l_MT = length + amplitude sin(2 pi frequency t + phase)`."""

    length: ArrayLike
    """Mean MTU length (m)."""
    amplitude: ArrayLike
    """Amplitude (m)."""
    frequency: ArrayLike
    """Frequency (Hz)."""
    phase: ArrayLike = 0.0
    """Phase (rad)."""

    def __check_init__(self):
        check_positive("Sinusoid.length", self.length, unit="m")
        check_finite("Sinusoid.amplitude", self.amplitude)
        check_positive("Sinusoid.frequency", self.frequency, unit="Hz")
        check_finite("Sinusoid.phase", self.phase)

    def __call__(self, t):
        return self.length + self.amplitude * jnp.sin(2 * jnp.pi * self.frequency * t
                                                      + self.phase)

    def velocity(self, t):
        w = 2 * jnp.pi * self.frequency
        return self.amplitude * w * jnp.cos(w * t + self.phase)


class SampledLength(LengthPath):
    """MTU length from samples `(times, lengths)`, linearly interpolated (ends held).

    The velocity is piecewise constant, so every sample time is a jump time.
    """

    times: Array
    """Sample times (s), strictly increasing, >= 0."""
    lengths: Array
    """MTU lengths (m)."""

    def __init__(self, times, lengths):
        self.times = jnp.asarray(times, dtype=float)
        self.lengths = jnp.asarray(lengths, dtype=float)
        if self.times.ndim != 1 or self.times.shape != self.lengths.shape or self.times.size < 2:
            raise ValueError("SampledLength needs 1-D times and lengths of one length >= 2, "
                             f"got shapes {self.times.shape} and {self.lengths.shape}.")
        if is_concrete(self.times):
            t = np.asarray(self.times)
            if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0) or t[0] < 0:
                raise ValueError("SampledLength.times must be finite, >= 0 and strictly "
                                 "increasing.")
            check_positive("SampledLength.lengths", self.lengths, unit="m")

    @classmethod
    def from_csv(cls, path, *, time="t", length="l_MT") -> SampledLength:
        """Read `time` and `length` columns of a `tendax.calibrate.load_curve` CSV
        (units in the header, converted to SI), e.g. `t [s], l_MT [mm]`.

        **Raises:** `ValueError` from `load_curve` (missing file or column, bad unit, a
        time column not in a time unit or a length column not in a length unit, ...).
        """
        from .._internal._csv import load_curve

        curve = load_curve(path, required=(time, length), monotone=(time,),
                           dimensions={time: "time", length: "length"})
        return cls(curve[time], curve[length])

    def __call__(self, t):
        return jnp.interp(t, self.times, self.lengths)

    def velocity(self, t):
        slopes = jnp.diff(self.lengths) / jnp.diff(self.times)
        k = jnp.searchsorted(self.times, t, side="right") - 1
        inside = (k >= 0) & (k < self.times.size - 1)
        return jnp.where(inside, slopes[jnp.clip(k, 0, self.times.size - 2)], 0.0)

    def jump_ts(self):
        return self.times


#: The longest MTU length (m) a path accepts: a larger value is taken for a length in mm
#: (or cm) passed where metres are expected. The longest muscle-tendon units of large
#: animals are ~1 m.
MAX_MTU_LENGTH = 5.0


class SplineLength(LengthPath):
    """MTU length from samples `(times, lengths)`: their natural cubic spline (C²).

    The interpolating cubic with zero second derivative at both ends, as OpenSim's
    degree-3 `GCVSpline` of a prescribed coordinate with zero error variance. The
    velocity is the spline's analytic derivative, continuous across the samples, so no
    sample is a jump time: only the two ends are, where the path is held constant
    outside `[t_0, t_N]` (length `lengths[0]` before, `lengths[-1]` after, velocity 0
    there). Needs at least 3 samples (use `Isokinetic` or `SampledLength` for 2).

    The coefficients are computed at construction in JAX (a tridiagonal solve), so
    `jax.grad` of the path with respect to `lengths` works, as do `jit` and `vmap`.

    `lengths` of shape `(M, N)` holds one record per member of a batch (each muscle of a
    model along its own length, sampled at the shared `times`): `simulate_contraction`
    pairs record `m` with member `m` of the unit's batch of `M`.
    """

    times: Array
    """Sample times (s), strictly increasing, >= 0, shape `(N,)`, `N >= 3`."""
    lengths: Array
    """MTU lengths (m) at `times`, shape `(N,)` (or `(M, N)`: `M` records), each in
    `(0, MAX_MTU_LENGTH]`."""
    coefficients: Array
    """Per segment `[t_k, t_{k+1}]` the coefficients `(b_k, c_k, d_k)` of
    `l = lengths[k] + b_k s + c_k s^2 + d_k s^3`, `s = t - t_k`; shape `(3, N - 1)` (or
    `(M, 3, N - 1)`), in m/s, m/s^2 and m/s^3."""

    def __init__(self, times, lengths):
        t = jnp.asarray(times, dtype=float)
        y = jnp.asarray(lengths, dtype=float)
        if t.ndim != 1 or y.ndim not in (1, 2) or y.shape[-1:] != t.shape or t.size < 3:
            raise ValueError("SplineLength needs 1-D times of length N >= 3 (a cubic spline) "
                             "and lengths of shape (N,), or (M, N) for M records, got "
                             f"shapes {t.shape} and {y.shape}. For two samples use "
                             "SampledLength or Isokinetic.")
        if is_concrete(t):
            tn = np.asarray(t)
            if not np.all(np.isfinite(tn)) or np.any(np.diff(tn) <= 0) or tn[0] < 0:
                raise ValueError("SplineLength.times must be finite, >= 0 and strictly "
                                 "increasing; sort the samples and drop repeated times.")
        if is_concrete(y):
            check_positive("SplineLength.lengths", y, unit="m")
            y_max = float(np.max(np.asarray(y)))
            if y_max > MAX_MTU_LENGTH:
                raise ValueError(
                    f"SplineLength.lengths are MTU lengths in m; the largest is {y_max:g}, "
                    f"longer than {MAX_MTU_LENGTH:g} m. Convert mm (or cm) to m, or read "
                    "the file with SplineLength.from_csv and a unit in the header "
                    "(`l_MT [mm]`).")
        self.times, self.lengths = t, y
        self.coefficients = (natural_spline(t, y) if y.ndim == 1 else
                             jax.vmap(natural_spline, in_axes=(None, 0))(t, y))

    @classmethod
    def from_sto(cls, path, muscles, *, quantity=None) -> SplineLength:
        """The MTU lengths of `muscles` from an OpenSim `.sto`/`.mot` table (e.g. a
        MuscleAnalysis `*_Length.sto`, whose columns are muscle names, in m), one record
        per muscle in the order given (one muscle name: one record, shape `(N,)`).

        **Arguments:** `path`; `muscles`: a name or a sequence of names (e.g.
        `OsimMuscles.names`); `quantity`: the column's quantity for path-style or dotted
        labels (`"length"` for `/forceset/<m>/length`); None: bare muscle-name columns.

        **Raises:** `ValueError` from `tendax.mtu.read_sto`, for a muscle the table does
        not have (naming those it has), or from `SplineLength`.
        """
        from .._internal._sto import read_sto

        table = read_sto(path)
        names = [muscles] if isinstance(muscles, str) else list(muscles)
        rows = [table.muscle_column(m, quantity) for m in names]
        return cls(table.time, rows[0] if isinstance(muscles, str) else np.stack(rows))

    @property
    def n_records(self) -> int | None:
        """`M` for `(M, N)` lengths (one record per batch member), else None."""
        return self.lengths.shape[0] if self.lengths.ndim == 2 else None

    @classmethod
    def from_csv(cls, path, *, time="t", length="l_MT") -> SplineLength:
        """Read `time` and `length` columns of a `tendax.calibrate.load_curve` CSV
        (units in the header, converted to SI), e.g. `t [s], l_MT [mm]`.

        **Raises:** `ValueError` from `load_curve` (missing file or column, bad unit, a
        time column not in a time unit or a length column not in a length unit, ...),
        or from `SplineLength` (fewer than 3 samples, ...).
        """
        from .._internal._csv import load_curve

        curve = load_curve(path, required=(time, length), monotone=(time,),
                           dimensions={time: "time", length: "length"})
        return cls(curve[time], curve[length])

    def _segment(self, t):
        t = jnp.asarray(t, dtype=float)
        n = self.times.size
        k = jnp.searchsorted(self.times, t, side="right") - 1
        inside = (k >= 0) & (k < n - 1)
        k = jnp.clip(k, 0, n - 2)
        s = jnp.clip(t, self.times[0], self.times[-1]) - self.times[k]
        b, c, d = (self.coefficients[i, k] for i in range(3))
        return k, s, inside, b, c, d

    def __call__(self, t):
        k, s, _, b, c, d = self._segment(t)
        return self.lengths[k] + s * (b + s * (c + s * d))

    def velocity(self, t):
        _, s, inside, b, c, d = self._segment(t)
        return jnp.where(inside, b + s * (2 * c + 3 * s * d), 0.0)

    def acceleration(self, t):
        """The spline's second derivative (m/s^2), continuous; 0 outside the samples."""
        _, s, inside, _, c, d = self._segment(t)
        return jnp.where(inside, 2 * c + 6 * s * d, 0.0)

    def jump_ts(self):
        """The two ends `t_0, t_N` (the velocity falls to 0 outside); none between."""
        return jnp.stack([self.times[0], self.times[-1]])


def excitation_from_csv(path, *, time="t", value="u", hold="linear") -> Samples:
    """An excitation `u(t)` (e.g. a processed EMG envelope) from a `load_curve` CSV,
    columns `time` (s) and `value` (-), as a `tendax.muscle.Samples` command.

    **Raises:** `ValueError` from `load_curve`, or for values outside `[0, 1]`.
    """
    from .._internal._csv import load_curve

    curve = load_curve(path, required=(time, value), monotone=(time,),
                       dimensions={time: "time", value: "dimensionless"})
    u = curve[value]
    if np.any(u < 0) or np.any(u > 1):
        raise ValueError(f"{path}: the excitation column {value!r} must lie in [0, 1] "
                         f"(got {u.min():g} .. {u.max():g}); normalise the EMG first.")
    return Samples(curve[time], u, hold=hold)
