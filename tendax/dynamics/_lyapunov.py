"""Lyapunov spectra of any (forced or autonomous) vector field.

The tangent (variational) equations `Phi' = J(t, y) Phi`, `J = df/dy` from forward-mode
derivatives of the vector field (`jax.jacfwd`), are integrated together with the state
by the same implicit solvers as the models (`tendax.solvers.integrate`). Every
`(t1 - t_transient) / n_qr` the tangent frame is re-orthonormalised by a QR
decomposition and the logarithms of `|R_ii|` are accumulated (Benettin et al.,
Meccanica 15 (1980) 9; Shimada & Nagashima, Prog. Theor. Phys. 61 (1979) 1605):

    lambda_i = (1 / (t1 - t_transient)) sum_k log |R_ii^(k)|

**Stiff directions.** The string model of [P14] has a transverse damping rate
`beta ~ 1.3e7 1/s` (`docs/string.md#stiffness-and-solvers`), so a tangent vector along the
stiff direction shrinks by `exp(-beta dt)` between re-orthonormalisations: with any
practical `dt` its length underflows, or is swamped by the solver's `rtol`-sized error
of the other columns, long before the QR sees it. By default the last exponent is
therefore not taken from the QR but from Liouville's formula,
`d/dt log|det Phi| = tr J`, integrated along the trajectory:

    lambda_n = <tr J> - sum_{i<n} lambda_i

which in exact arithmetic is the same finite-time estimate a full QR would give, but
stays accurate however stiff the system (`last_exponent="trace"`). Only `n - 1`
tangent vectors are then integrated. `last_exponent="qr"` integrates all `n` and takes
every exponent from the QR (use it for non-stiff systems, or to check the identity).

For a forced (non-autonomous) system the spectrum returned is that of the `n`-D flow;
the zero exponent of the time (forcing-phase) direction is not part of it.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import jax.tree_util as jtu
import numpy as np
from jaxtyping import Array

from .._internal import _xarray
from .._internal._batching import floats_as_arrays
from .._internal._errors import checked_jit, host_checked, raise_if_failed
from .._internal._validate import check_choice, check_count, check_finite, is_concrete
from ..solvers import integrate, make_solver

LAST_EXPONENT = ("trace", "qr")


class LyapunovSpectrum(eqx.Module):
    """A Lyapunov spectrum with its convergence history and the trajectory it came from.

    With a `jax.vmap` over the inputs every array gains the batch axes in front.
    """

    exponents: Array
    """Exponents (1/time unit), shape `(m,)`, in QR order: descending once the frame
    has converged. With `last_exponent="trace"` the last one is `<tr J> - sum(others)`."""
    running: Array
    """Finite-time estimates after each re-orthonormalisation, shape `(n_qr, m)`."""
    ts_qr: Array
    """Re-orthonormalisation times, shape `(n_qr,)`."""
    mean_trace: Array
    """Time average of `tr J` over `[t_transient, t1]`: the sum of the full spectrum."""
    ts: Array
    """Save times of the trajectory, shape `(n_qr * saves_per_interval,)`."""
    ys: Array
    """State at `ts`, shape `(n_qr * saves_per_interval, n)`."""
    num_steps: Array
    """Solver steps over the transient and all intervals."""
    result: diffrax.RESULTS
    """First failing diffrax result code, or success."""

    def to_xarray(self):
        """The spectrum as an `xarray.Dataset`: `exponents` (1/s), the `running`
        estimates over the QR times `t_qr` (s), the trajectory `ys` over `time` (s)."""
        return _xarray.lyapunov_to_xarray(self)


SOLVER_PRESET = "lyapunov"
"""The solver preset of the tangent integrations (`tendax.solvers.PRESETS`)."""


def default_solver() -> diffrax.AbstractSolver:
    """Kvaerno5 with full Newton iterations (Jacobian refreshed every iteration).

    `make_solver(None, preset="lyapunov")`: on the tangent systems here (and the
    [P14] string model itself) the chord default of `tendax.solvers.make_solver(None)`
    rejects about half of its steps because its frozen Jacobian fails to converge;
    Newton stops on the size of its update only (see
    `tendax.solvers.lyapunov_root_finder` for the measurements).
    """
    return make_solver(None, preset=SOLVER_PRESET)


def _generic_frame(n: int, k: int) -> np.ndarray:
    # A fixed "generic" orthonormal start: the identity's columns can lie in invariant
    # subspaces (e.g. eigenvectors of a linear system) and then never mix into order.
    rng = np.random.default_rng(20140817)
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return q[:, :k]


def _augmented(vector_field):
    """`(y, Q, s)' = (f, J Q, tr J)` with `J = jax.jacfwd(f)` (forward mode)."""

    def field(t, z, args):
        y, frame, _ = z
        f = lambda x: vector_field(t, x, args)
        jac = jax.jacfwd(f)(y)
        return f(y), jac @ frame, jnp.trace(jac)

    return field


def _core(vector_field, y0, args, t0, t_transient, t1, dt0, *, n_qr, saves, k, solver,
          rtol, atol, max_steps, throw=False):
    n = y0.shape[0]
    y_start, steps0, result0 = integrate(
        vector_field, y0, t_transient, t_transient[None], args, solver=solver,
        rtol=rtol, atol=atol, max_steps=max_steps, dt0=dt0, t0=t0, throw=throw,
    )
    y_start = y_start[0]
    interval = (t1 - t_transient) / n_qr
    field = _augmented(vector_field)
    frac = jnp.arange(1, saves + 1, dtype=float) / saves

    def step(carry, i):
        y, frame = carry
        t_a = t_transient + i * interval
        t_b = t_transient + (i + 1) * interval
        # The last save time is t_b itself (diffrax wants saves inside [t_a, t_b]).
        t_save = (t_a + frac * (t_b - t_a)).at[-1].set(t_b)
        zs, steps, result = integrate(
            field, (y, frame, jnp.zeros(())), t_b, t_save, args,
            solver=solver, rtol=rtol, atol=atol, max_steps=max_steps,
            dt0=dt0, t0=t_a, throw=throw,
        )
        y_traj, frames, traces = zs
        q, r = jnp.linalg.qr(frames[-1])
        diag = jnp.diagonal(r)
        # Flip signs so the frame evolves continuously (R_ii > 0); only |R_ii| counts.
        q = q * jnp.where(diag < 0, -1.0, 1.0)[None, :]
        out = (jnp.log(jnp.abs(diag)), traces[-1], t_save, y_traj, steps,
               result)
        return (y_traj[-1], q), out

    frame0 = jnp.asarray(_generic_frame(n, k), dtype=y0.dtype)
    _, (logr, trace_int, ts, ys, steps, results) = jax.lax.scan(
        step, (y_start, frame0), jnp.arange(n_qr, dtype=float)
    )
    return logr, trace_int, ts.reshape(-1), ys.reshape(-1, n), steps, results, steps0, \
        result0, interval


_core_jit = checked_jit(_core)


def _first_failure(results):
    bad = results != diffrax.RESULTS.successful
    index = jnp.argmax(bad)
    return jtu.tree_map(lambda v: v[index], results)


@host_checked
def lyapunov_spectrum(
    vector_field,
    y0,
    args,
    *,
    t_transient,
    t1,
    n_qr: int = 1000,
    t0=0.0,
    n_exponents: int | None = None,
    last_exponent: str = "trace",
    saves_per_interval: int = 1,
    solver=None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 100_000,
    dt0=None,
    throw: bool = True,
) -> LyapunovSpectrum:
    """Lyapunov spectrum of `y' = f(t, y, args)` by tangent integration and QR.

    The state is integrated from `t0` to `t_transient` (transient, discarded), then the
    state and a tangent frame `Q` (`Q' = J Q`, `J = jax.jacfwd(f)`) over `n_qr` equal
    intervals up to `t1`; after each interval `Q = QR`, and
    `lambda_i = sum_k log|R_ii^(k)| / (t1 - t_transient)` (Benettin et al. 1980). With
    `last_exponent="trace"` the `n`-th exponent comes from Liouville's formula,
    `lambda_n = <tr J> - sum_{i<n} lambda_i`, so a stiff direction (the string model's
    `-beta`, `docs/string.md#derived-coefficients`) is resolved exactly instead of being lost
    to underflow between re-orthonormalisations (see the module docstring).

    Jittable and vmappable: `y0`, `args`, `t0`, `t_transient`, `t1`, `dt0` may be traced
    or batched (e.g. `jax.vmap` over forcing frequencies or parameters); the integer
    options are static.

    **Arguments:**

    - `vector_field`: `f(t, y, args)` with `y` of shape `(n,)`.
    - `y0`: state at `t0`, shape `(n,)`; `args`: passed to `f` (Python floats inside
      are turned into arrays so that one compiled solve serves every value).
    - `t_transient`: start of the averaging window (`>= t0`); `t1`: its end (`>`).
    - `n_qr`: number of re-orthonormalisation intervals. Pick the interval short
      enough that the frame stays well conditioned: `|lambda_1 - lambda_k| dt` well
      below ~30 for the exponents taken from the QR.
    - `t0`: initial time.
    - `n_exponents`: number of leading exponents wanted; default all `n`.
    - `last_exponent`: `"trace"` (default; the `n`-th from `<tr J>`, only `n - 1`
      tangent vectors integrated) or `"qr"` (all from the QR). Used only when the full
      spectrum is asked for.
    - `saves_per_interval`: trajectory samples saved per interval (equally spaced, the
      last at the interval's end), e.g. for Poincaré sections or spectra.
    - `solver`: None (`default_solver()`: Kvaerno5 with full Newton iterations), a
      method name (with the same Newton iterations: the `"lyapunov"` preset) or an
      implicit solver instance, as for `tendax.solvers.make_solver`.
    - `rtol`, `atol`: PID tolerances, for the state and the tangent frame alike.
    - `max_steps`: step budget per interval (and for the transient).
    - `dt0`: initial step of each solve; default None: diffrax's automatic choice
      (Hairer's estimate from two evaluations of `f`), made afresh every interval.
    - `throw`: raise `SolverError` when a solve fails (under the caller's `jax.jit`,
      diffrax's runtime error).

    **Returns:** a `LyapunovSpectrum`.

    **Raises:** `ValueError` for a bad `y0`, times out of order, or bad counts;
    `SolverError` when a solve runs out of steps (with `throw=True`).
    """
    check_choice("last_exponent", last_exponent, LAST_EXPONENT)
    y0 = jnp.asarray(y0, dtype=float)
    if y0.ndim != 1 or y0.size == 0:
        raise ValueError(f"y0 must be a non-empty 1-D state, got shape {y0.shape}.")
    y0 = check_finite("y0", y0)
    n = y0.shape[0]
    m = n if n_exponents is None else n_exponents
    if int(m) != m or not 1 <= m <= n:
        raise ValueError(f"n_exponents must be an integer in [1, {n}], got {n_exponents!r}.")
    n_qr = check_count("n_qr", n_qr, 1)
    saves_per_interval = check_count("saves_per_interval", saves_per_interval, 1)
    max_steps = check_count("max_steps", max_steps, 1)
    t0, t_transient, t1 = (jnp.asarray(x, dtype=float) for x in (t0, t_transient, t1))
    if all(is_concrete(x) for x in (t0, t_transient, t1)):
        check_finite("t0, t_transient, t1", jnp.stack([t0, t_transient, t1]))
        if not float(t0) <= float(t_transient) < float(t1):
            raise ValueError(
                f"need t0 <= t_transient < t1, got t0={float(t0)}, "
                f"t_transient={float(t_transient)}, t1={float(t1)}."
            )
    from_trace = m == n and last_exponent == "trace" and n > 1
    k = n - 1 if from_trace else int(m)
    dt0 = None if dt0 is None else jnp.asarray(dt0, dtype=float)
    args = floats_as_arrays(args)
    solver = make_solver(solver, preset=SOLVER_PRESET)
    # Eagerly our readable error after the solve; under the caller's jit diffrax's.
    inputs = (y0, args, t0, t_transient, t1, dt0, solver)
    eager = all(is_concrete(x) for x in jtu.tree_leaves(inputs))
    logr, trace_int, ts, ys, steps, results, steps0, result0, interval = _core_jit(
        vector_field, y0, args, t0, t_transient, t1, dt0, n_qr=int(n_qr),
        saves=int(saves_per_interval), k=k, solver=solver, rtol=rtol, atol=atol,
        max_steps=int(max_steps), throw=throw and not eager,
    )
    elapsed = interval * jnp.arange(1, int(n_qr) + 1, dtype=float)
    running = jnp.cumsum(logr, axis=0) / elapsed[:, None]
    mean_trace_running = jnp.cumsum(trace_int) / elapsed
    if from_trace:
        last = mean_trace_running - jnp.sum(running, axis=1)
        running = jnp.concatenate([running, last[:, None]], axis=1)
    result = diffrax.RESULTS.where(
        result0 == diffrax.RESULTS.successful, _first_failure(results), result0
    )
    if throw and eager:
        raise_if_failed(result, what="tendax.dynamics.lyapunov_spectrum",
                        max_steps=int(max_steps))
    return LyapunovSpectrum(
        exponents=running[-1], running=running, ts_qr=t_transient + elapsed,
        mean_trace=mean_trace_running[-1], ts=ts, ys=ys,
        num_steps=steps0 + jnp.sum(steps), result=result,
    )
