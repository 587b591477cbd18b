"""Time integration of the string model: one trajectory and batched sweeps [P14].

`simulate` integrates [P14, eq. 17] for one forcing frequency; `sweep` runs a whole
frequency sweep (optionally times a batch of parameter sets) as **one** jitted,
vmapped diffrax solve and extracts the stroboscopic Poincaré sections
(`t_k = (n_transient + k) / f`, see `docs/string.md#poincare-sections`).
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._internal import _xarray
from .._internal._batching import as_arrays, batch_shape, map_over_batch, require
from .._internal._devices import deal, resolve_devices, shard_members, to_first_device
from .._internal._errors import (  # noqa: F401  (re-exported names)
    ATOL_MARGIN,
    ToleranceWarning,
    checked_jit,
    host_checked,
    raise_if_failed,
    runtime_checks,
    warn_if_below_atol,
)
from .._internal._progress import bar_options, shows_bar
from .._internal._validate import (
    check_choice,
    check_count,
    check_finite,
    check_positive,
    check_ts,
    is_concrete,
    tolerance_arrays,
)
from ..solvers import integrate, make_solver
from ._model import FORCINGS, StringParams, vector_field

#: The method of the string model's solves when `solver=None`: Rodas5P (Steinebach
#: 2023), linearly implicit, one Jacobian and one LU per step: on the 12-frequency
#: sweep it takes less time, fewer lock-step steps and reaches a smaller error than
#: Kvaerno5 (the measurements: `docs/performance.md`, `benchmarks/levers.py`).
STRING_SOLVER = "rodas5p"

def _warn_if_below_atol(ys, atol: float, what: str) -> None:
    """Warn when a trajectory's largest |X1|, |X2| is below `ATOL_MARGIN * atol`."""
    warn_if_below_atol(ys, atol, what, components=(0, 1), stacklevel=4)


class StringSolution(eqx.Module):
    """One trajectory of the string model."""

    ts: Array
    """Save times (s), shape `(N,)`."""
    ys: Array
    """State `(X1, X2, X1', X2')` (m, m, m/s, m/s) at `ts`, shape `(N, 4)`."""
    num_steps: Array
    """Accepted + rejected solver steps."""
    result: diffrax.RESULTS
    """diffrax result code (success unless `throw=False` and the solve failed)."""


class SweepResult(eqx.Module):
    """A frequency sweep: time series and Poincaré sections for every frequency.

    With batched `params` (batch shape `S`) every array gains `S` in front.
    """

    freqs: Array
    """Forcing frequencies (Hz), shape `(F,)`."""
    ts: Array
    """Save times (s), shape `(F, T)`, `T = (n_transient + n_periods) spp + 1`."""
    ys: Array
    """States `(X1, X2, X1', X2')` at `ts`, shape `(F, T, 4)`."""
    poincare: Array
    """State at `t_k = (n_transient + k)/f`, `k < n_periods`: `(F, n_periods, 4)`."""
    num_steps: Array
    """Solver steps per trajectory, shape `(F,)`."""
    result: diffrax.RESULTS
    """diffrax result of each trajectory, shape `(F,)` (success unless `throw=False`
    and that solve failed; its states are then NaN from the failure on)."""
    def to_xarray(self, params=None):  # an xarray.Dataset: tendax/_internal/_xarray.py
        return _xarray.sweep_to_xarray(self, params)

    n_transient: int = eqx.field(static=True)
    n_periods: int = eqx.field(static=True)
    samples_per_period: int = eqx.field(static=True)


def default_y0(forcing: str = "additive"):
    """The default initial state `(X1, X2, X1', X2')` of `forcing` (m, m/s).

    Zeros for additive forcing; `X1 = 1 mm` for parametric forcing, whose origin is
    invariant (`docs/string.md#forcing-additive-or-parametric`).
    """
    check_choice("forcing", forcing, FORCINGS)
    if forcing == "parametric":
        # X = 0 is invariant under parametric forcing: start from a small transverse
        # offset so the solution leaves the origin.
        return jnp.array([1e-3, 0.0, 0.0, 0.0])
    return jnp.zeros(4)


def solve(
    params: StringParams,
    freq,
    t1,
    ts,
    y0=None,
    *,
    forcing: str = "additive",
    solver=None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 1_000_000,
    throw: bool = False,
    adjoint=None,
    progress: bool = False,
    stepsize_controller=None,
    t0=0.0,
) -> StringSolution:
    """The core solve of the string model [P14, eq. 17]: one trajectory, `t0` to `t1`.

    The one solve of the model that `simulate`, `sweep`, `tendax.sweep_grid`, the
    calibration residuals (`tendax.calibrate.StringResiduals`), the CLI and the
    benchmarks call; it integrates through `tendax.solvers.integrate` (first step
    `1e-4 / freq`). Pure and jittable; no input checks (those are `simulate`'s) and
    no batching (`jax.vmap` it, or use `simulate`/`sweep`).

    **Arguments:**

    - `params`: an unbatched `StringParams`; `freq`: forcing frequency (Hz);
      `t1`: final time (s); `ts`: save times (s) in `[0, t1]`.
    - `y0`: initial state; None: `default_y0(forcing)`.
    - `forcing`, `solver`, `rtol`, `atol`, `max_steps`, `adjoint`,
      `stepsize_controller`: as `simulate`.
    - `throw`: raise inside jit (diffrax's runtime error) when the solve fails.
    - `progress`: a tqdm progress bar of the solve.
    - `t0`: start time (s) of `y0` (default 0; a segment of a multiple-shooting fit
      starts mid-record). The forcing is that of [P14, eq. 17] at the absolute time.

    **Returns:** a `StringSolution` (`ys` NaN at save times a failed solve did not
    reach).
    """
    if y0 is None:
        y0 = default_y0(forcing)
    # throw=False: the checks of traced values (diffrax's of the save times) are NaN
    # outputs, not host callbacks, so the persistent cache keeps the program.
    with runtime_checks(throw):
        ys, num_steps, result = integrate(
            vector_field, y0, t1, ts, (params, freq, forcing), solver=_string_solver(solver),
            rtol=rtol, atol=atol, max_steps=max_steps, dt0=1e-4 / freq, throw=throw,
            progress=progress, adjoint=adjoint, stepsize_controller=stepsize_controller,
            t0=t0,
        )
    return StringSolution(ts=ts, ys=ys, num_steps=num_steps, result=result)


def _save_times(ts, saveat, t1):
    """The save times of `simulate`: `ts`, or those of a `diffrax.SaveAt`."""
    if (ts is None) == (saveat is None):
        raise ValueError("simulate needs the save times: pass ts=... (s) or "
                         "saveat=diffrax.SaveAt(ts=...), not both.")
    if saveat is None:
        return ts
    sub = getattr(saveat, "subs", None)
    if (not isinstance(saveat, diffrax.SaveAt) or not isinstance(sub, diffrax.SubSaveAt)
            or saveat.dense or sub.steps or sub.fn is not _DEFAULT_SAVE_FN):
        raise ValueError(
            "saveat must be a diffrax.SaveAt of save times (ts=..., t0=True, t1=True); "
            "dense output, steps=True, a custom fn or nested SubSaveAts are not "
            f"supported by tendax.string.simulate, got {saveat!r}.")
    # jnp, not np: ts and t1 may be traced (the caller's jit).
    parts = ([jnp.zeros(1)] if sub.t0 else []) + (
        [jnp.ravel(jnp.asarray(sub.ts, dtype=float))] if sub.ts is not None else []) + (
        [jnp.reshape(jnp.asarray(t1, dtype=float), (1,))] if sub.t1 else [])
    if not parts:
        raise ValueError("saveat saves nothing: give it ts=..., t0=True or t1=True.")
    return jnp.concatenate(parts)


_DEFAULT_SAVE_FN = diffrax.SaveAt(t1=True).subs.fn


def _string_solver(solver):
    return make_solver(STRING_SOLVER if solver is None else solver)


def _simulate_batch(params, freq, t1, ts, y0, **settings):
    return map_over_batch(lambda q: solve(q, freq, t1, ts, y0, **settings), params)


# filter_jit: the solver and the adjoint are pytrees passed as arguments; their arrays
# are traced and everything else (the forcing name, tolerances, max_steps, throw) is
# static, so the arrays of params, freq, t1, ts, y0 must come in as arrays.
_simulate_jit = checked_jit(_simulate_batch)


@host_checked
def simulate(
    params: StringParams,
    freq,
    t1,
    *,
    ts=None,
    y0=None,
    forcing: str = "additive",
    solver=None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 1_000_000,
    throw: bool = True,
    adjoint=None,
    saveat=None,
    stepsize_controller=None,
) -> StringSolution:
    """Integrate the string model [P14, eq. 17] for one forcing frequency.

    The muscle command is `z0 = Z cos(2 pi f t)` [P14, eq. 16]; the system is
    integrated from `X(0) = y0` (default 0) with an implicit diffrax solver and a
    PID step-size controller. Jittable, and differentiable with respect to `params`,
    `freq` and `y0`.

    **Arguments:**

    - `params`: a `StringParams`; fields with a common batch shape `S` (scalars
      shared) are mapped over and every array of the result gains `S` in front.
    - `freq`: forcing frequency `f` (Hz), > 0.
    - `t1`: final time (s), > 0.
    - `ts`: save times (s), 1-D, non-decreasing, inside `[0, t1]`.
    - `y0`: initial state `(X1, X2, X1', X2')`; default zeros (additive forcing) or
      `X1 = 1 mm` (parametric forcing, whose origin is invariant).
    - `forcing`: `"additive"` (eqs. 15/17, default) or `"parametric"` (eq. 14).
    - `solver`: None (`STRING_SOLVER`, Rodas5P), a name (`"rodas5p"`, `"rodas4"`,
      `"kvaerno5"`, `"trbdf2"`, ...) or a diffrax implicit solver instance.
    - `rtol`, `atol`: tolerances of the PID controller; `atol` is absolute (m, m/s):
      a response that stays below `ATOL_MARGIN * atol` warns (`ToleranceWarning`).
    - `max_steps`: step budget.
    - `throw`: raise `SolverError` when the solve fails (out of steps); otherwise the
      failure is reported in `.result` and the states it did not reach are NaN. Under
      a `jax.jit` of the caller (any traced input) the error is diffrax's runtime
      error instead.
    - `adjoint`: a diffrax adjoint; None: the value from diffrax's plain forward loop
      and, under `jax.grad`, the gradient of `RecursiveCheckpointAdjoint` (see
      `tendax.solvers.integrate`); for `jax.jvp`/`jacfwd` pass
      `tendax.solvers.ForwardSensitivity()` (sensitivity equations, the cheapest) or
      `diffrax.ForwardMode()` (through the solver).
    - `saveat`: instead of `ts`, a `diffrax.SaveAt` of save times
      (`SaveAt(ts=...)`, optionally with `t0=True`/`t1=True`, or `SaveAt(t1=True)`);
      dense output, `steps=True` and a custom `fn` are not supported (a `ValueError`).
    - `stepsize_controller`: a diffrax step-size controller instead of tendax's PI
      controller (then `rtol`, `atol` set only the Newton tolerances and the atol
      warning; the step size follows the controller's own tolerances).

    **Returns:** a `StringSolution` with `.ts` `(N,)` and `.ys` `(N, 4)` (`S + (N, 4)`
    for batched `params`).

    **Raises:** `TypeError` when `params` is not a `StringParams`; `ValueError` for
    fields of incompatible batch shapes, `freq <= 0`, `t1 <= 0`, `ts` outside `[0, t1]`, a
    negative or NaN parameter, a NaN `y0`, an unknown forcing or solver, `rtol`/`atol`
    not finite and > 0, `max_steps` not a positive integer; `SolverError` when the
    solver runs out of steps.
    """
    check_choice("forcing", forcing, FORCINGS)
    require(params, StringParams, "params")
    params = params.check()
    batch_shape(params)  # a clear error for fields of incompatible batch shapes
    # The returned values: traced ones carry the check (`eqx.error_if`) into the solve.
    freq = check_positive("freq", freq, unit="Hz")
    t1 = check_positive("t1", t1, unit="s")
    ts = _save_times(ts, saveat, t1)
    check_ts(ts, t1)
    solver = _string_solver(solver)
    ts = jnp.asarray(ts, dtype=float)
    if y0 is None:
        y0 = default_y0(forcing)
    y0 = jnp.asarray(y0, dtype=float)
    if y0.shape != (4,):
        raise ValueError(f"y0 must have shape (4,), got {y0.shape}.")
    y0 = check_finite("y0", y0)
    # Arrays, so traced: a new tolerance is not a new program.
    rtol_, atol_ = tolerance_arrays(rtol, atol)
    # Every input: a traced ts or y0 alone (the caller's jit) makes the result traced.
    inputs = (params, freq, t1, ts, y0, solver, adjoint, stepsize_controller)
    eager = all(is_concrete(x) for x in jax.tree_util.tree_leaves(inputs))
    sol = _simulate_jit(
        as_arrays(params), jnp.asarray(freq, dtype=float), jnp.asarray(t1, dtype=float),
        ts, y0, forcing=forcing, solver=solver, rtol=rtol_, atol=atol_, max_steps=max_steps,
        # Eagerly we check the result code ourselves to raise a readable error; under
        # a user's jit diffrax's own runtime error (eqx.error_if) does the job.
        throw=throw and not eager, adjoint=adjoint, stepsize_controller=stepsize_controller,
    )
    if throw and eager:
        raise_if_failed(sol.result, what="tendax.string.simulate", max_steps=max_steps)
    if eager:
        _warn_if_below_atol(sol.ys, atol, "tendax.string.simulate")
    return sol


def _sweep_solve(params, freqs, y0, *, n_transient, n_periods, spp, **settings):
    """Jittable sweep core: `solve` vmapped over frequencies (and the params batch)."""
    n_total = n_transient + n_periods
    k = jnp.arange(n_total * spp + 1, dtype=float)

    def one(p, f):
        ts = k / (spp * f)
        # t1 is the last save time itself, so rounding cannot put a save time past t1.
        sol = solve(p, f, ts[-1], ts, y0, **settings)
        return ts, sol.ys, sol.num_steps, sol.result

    over_f = jax.vmap(one, in_axes=(None, 0))
    return map_over_batch(lambda p: over_f(p, freqs), params)


def _sweep_sharded(params, freqs, y0, layout, inverse, *, devices, n_transient, n_periods,
                   spp, **settings):
    """`_sweep_solve` with its members (frequencies x parameter sets) split over devices.

    The members are flattened (parameter set major, as `map_over_batch`), dealt over
    `devices` by `layout` (`tendax._internal._devices.deal`), solved one vmapped,
    lock-step block per device, and put back in order; each member runs the same
    per-member program as in `_sweep_solve`.
    """
    shape = batch_shape(params)
    size, n_freqs = int(np.prod(shape)), freqs.shape[0]
    if shape:
        flat = jax.tree.map(lambda v: jnp.broadcast_to(v, shape).reshape(size), params)
        members = (jax.tree.map(lambda v: jnp.repeat(v, n_freqs), flat),
                   jnp.tile(freqs, size))
    else:
        members = (None, freqs)
    shared = (params if not shape else None, y0, settings)

    def one(member, common):
        p, f = member
        p_common, y0_, kw = common
        sweep_one = _sweep_solve(p_common if p is None else p, f[None], y0_,
                                 n_transient=n_transient, n_periods=n_periods, spp=spp, **kw)
        return jax.tree.map(lambda v: v[0], sweep_one)

    out = shard_members(one, members, shared, devices, layout, inverse)
    return jax.tree.map(lambda v: v.reshape(shape + (n_freqs,) + v.shape[1:]), out)


#: Most chunks a sweep with a progress bar is split into (`_solve_in_chunks`).
PROGRESS_CHUNKS = 10


def _solve_in_chunks(solve_block, freqs, axis: int, n_devices: int, progress):
    """`solve_block` over chunks of equal size of `freqs`, with a tqdm bar on the host.

    The progress of an eager sweep: every chunk is the same compiled program (the
    last one padded with its last frequency, trimmed after), so the bar adds no
    program and no host callback, and the persistent cache can store the solve. The
    members of a chunk run in lock step as in one call; results agree with one call
    to the solver's tolerance (the batch width changes XLA's round-off, not the
    method). `axis` is the frequency axis of the outputs (after the parameter batch).
    """
    import tqdm

    # NumPy on the host and `device_put`: eager slices, concatenations and `jnp.asarray`
    # of arrays would each compile a small program of their own.
    f = np.asarray(freqs)
    n = f.shape[0]
    size = max(n_devices, -(-n // PROGRESS_CHUNKS))
    n_chunks = -(-n // size)
    padded = np.concatenate([f, np.full(n_chunks * size - n, f[-1])])
    parts = []
    with tqdm.tqdm(total=n, unit="frequency", desc="sweep", **bar_options(progress)) as bar:
        # The first chunk also compiles the solve (or reads it from the compile cache),
        # which can take longer than all the solving: the bar says so rather than
        # sitting at 0 % with no explanation.
        bar.set_postfix_str("compiling (first chunk)", refresh=True)
        for k in range(n_chunks):
            out = solve_block(jax.device_put(padded[k * size:(k + 1) * size]))
            parts.append(jax.tree.map(np.asarray, out))
            if k == 0:
                bar.set_postfix_str("", refresh=False)
            bar.update(min(size, n - k * size))
    return jax.tree.map(
        lambda *v: jax.device_put(np.concatenate(v, axis=axis).take(np.arange(n), axis=axis)),
        *parts)


# As `_simulate_jit`: the counts, names, tolerances and flags are static.
_sweep_jit = checked_jit(_sweep_solve)
_sweep_sharded_jit = checked_jit(_sweep_sharded)


@host_checked
def sweep(
    params: StringParams,
    freqs,
    *,
    n_periods: int = 40,
    n_transient: int = 10,
    samples_per_period: int = 64,
    y0=None,
    forcing: str = "additive",
    solver=None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 2_000_000,
    progress: bool = False,
    throw: bool = True,
    adjoint=None,
    stepsize_controller=None,
    devices=None,
) -> SweepResult:
    """Sweep the string model [P14, eq. 17] over forcing frequencies in one batched solve.

    Every frequency `f` is integrated from 0 to `(n_transient + n_periods)/f` and saved
    `samples_per_period` times per forcing period; the Poincaré section is the state
    at `t_k = (n_transient + k)/f`, `k = 0 .. n_periods - 1` (stroboscopic map,
    `docs/string.md#poincare-sections`). All frequencies — and, if the fields of `params`
    carry a leading batch axis `B`, all parameter sets — run in one jitted, vmapped
    diffrax solve.

    **Arguments:**

    - `params`: a `StringParams`; fields with a common batch shape `S` (scalars
      shared) are mapped over.
    - `freqs`: forcing frequencies (Hz), 1-D, all > 0.
    - `n_periods`: periods kept after the transient (Poincaré points per frequency).
    - `n_transient`: periods discarded before the Poincaré section starts.
    - `samples_per_period`: save points per forcing period.
    - `y0`, `forcing`, `solver`, `rtol`, `atol`, `max_steps`, `throw`: as `simulate`.
    - `progress`: a progress bar over the frequencies solved (True; None: only on a
      terminal). Called eagerly, the sweep then runs in up to `PROGRESS_CHUNKS` equal
      chunks of frequencies, one compiled program, and the bar advances on the host
      between them (no host callback in the program, so the persistent compilation
      cache still serves it); results agree with one call to the tolerance. Under the
      caller's jit: diffrax's in-graph bar.
    - `adjoint`: as `simulate` (None: forward loop for values, checkpointed reverse
      mode under `jax.grad`).
    - `stepsize_controller`: as `simulate`.
    - `devices`: the JAX devices the members (frequencies x parameter sets) are split
      over: None (every local device of the default backend), an int `n` (the first
      `n`) or a list of devices; with one device (the default on a CPU) one vmapped
      solve. With several, members are sorted by frequency and dealt round-robin, one
      lock-step block per device in parallel; results come back in order and equal
      the one-device results. On a CPU there is one device unless
      `jax.config.update("jax_num_cpu_devices", N)` ran before the first jax
      computation (e.g. N = `os.cpu_count()`; measured on 2 cores: 12 frequencies x
      60 s, 0.72 -> 0.40 s, `docs/performance.md#several-cpu-devices`). Results
      agree with one device to the tolerance, not bit for bit (XLA's CPU round-off
      depends on the batch width). Under the caller's `jax.jit` None means one device;
      pass `devices` explicitly to split there (the outputs then live on that mesh).

    **Returns:** a `SweepResult` with `.freqs` `(F,)`, `.ts` `(F, T)`, `.ys`
    `(F, T, 4)`, `.poincare` `(F, n_periods, 4)`, `.result` `(F,)`, each with `S` in
    front for batched `params`.

    **Raises:** `ValueError` for non-positive or non-finite frequencies, bad counts,
    bad parameters or settings (as `simulate`); `SolverError` when a member runs out
    of steps (with `throw=True`; otherwise see `.result`).
    """
    check_choice("forcing", forcing, FORCINGS)
    require(params, StringParams, "params")
    params = params.check()
    freqs = jnp.asarray(freqs, dtype=float)
    if freqs.ndim != 1 or freqs.size == 0:
        raise ValueError(f"freqs must be a non-empty 1-D array, got shape {freqs.shape}.")
    freqs = check_positive("freqs", freqs, unit="Hz")
    n_periods = check_count("n_periods", n_periods, 1)
    n_transient = check_count("n_transient", n_transient, 0)
    samples_per_period = check_count("samples_per_period", samples_per_period, 1)
    batch = batch_shape(params)
    solver = _string_solver(solver)
    if y0 is None:
        y0 = default_y0(forcing)
    y0 = jnp.asarray(y0, dtype=float)
    if y0.shape != (4,):
        raise ValueError(f"y0 must have shape (4,), got {y0.shape}.")
    y0 = check_finite("y0", y0)
    params = as_arrays(params)
    rtol_, atol_ = tolerance_arrays(rtol, atol)  # traced: a new tolerance, same program
    inputs = (params, freqs, y0, solver, adjoint, stepsize_controller)
    eager = all(is_concrete(x) for x in jax.tree_util.tree_leaves(inputs))
    settings = dict(
        n_transient=int(n_transient), n_periods=int(n_periods),
        spp=int(samples_per_period), forcing=forcing, solver=solver, rtol=rtol_,
        atol=atol_, max_steps=max_steps, adjoint=adjoint,
        stepsize_controller=stepsize_controller,
        # Eagerly the bar is drawn on the host between chunks (`_solve_in_chunks`): an
        # in-graph bar is a host callback, which keeps the program out of the cache.
        progress=False if eager else progress,
        # As `simulate`: our readable error eagerly, diffrax's under the caller's jit.
        throw=throw and not eager,
    )
    # Under the caller's jit the default is one device (the caller's program decides
    # where it runs); an explicit `devices` shards there too.
    devices = resolve_devices(devices) if eager or devices is not None else resolve_devices(1)
    n_members = int(np.prod(batch)) * freqs.shape[0]
    devices = devices[: min(len(devices), n_members)]

    def solve_block(f):
        if len(devices) == 1:
            return _sweep_jit(params, f, y0, **settings)
        # Cost key: the frequency (members of one frequency cost alike); concrete freqs
        # are needed to deal them, a traced sweep keeps the given order.
        n_block = int(np.prod(batch)) * f.shape[0]
        keys = np.tile(np.asarray(f), n_block // f.shape[0]) if is_concrete(f) else np.zeros(
            n_block)
        layout, inverse = deal(keys, len(devices))
        out = _sweep_sharded_jit(params, f, y0, layout, inverse, devices=devices, **settings)
        return to_first_device(out, devices) if eager else out

    if eager and shows_bar(progress) and freqs.shape[0] > 1:
        ts, ys, num_steps, result = _solve_in_chunks(solve_block, freqs, len(batch),
                                                     len(devices), progress)
    else:
        ts, ys, num_steps, result = solve_block(freqs)
    if throw and eager:
        raise_if_failed(result, what="tendax.string.sweep", max_steps=max_steps)
    if eager:
        _warn_if_below_atol(ys, atol, "tendax.string.sweep")
    start, spp = int(n_transient) * int(samples_per_period), int(samples_per_period)
    poincare = ys[..., start : start + int(n_periods) * spp : spp, :]
    out_freqs = jnp.broadcast_to(freqs, batch + freqs.shape)
    return SweepResult(
        freqs=out_freqs, ts=ts, ys=ys, poincare=poincare, num_steps=num_steps,
        result=result, n_transient=int(n_transient), n_periods=int(n_periods),
        samples_per_period=int(samples_per_period),
    )
