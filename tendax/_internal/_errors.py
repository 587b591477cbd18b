"""Errors raised by tendax."""

from __future__ import annotations

import contextlib
import functools
import inspect
import threading
import warnings

import diffrax
import equinox as eqx
import equinox._errors as _eqx_errors  # eqx.error_if's implementation: runtime_checks
import jax
import jax.numpy as jnp
import numpy as np

from ._validate import is_concrete

#: Integer result codes of `result_code` (e.g. stored by `tendax.sweep_grid`).
CODE_SUCCESS = 0
CODE_MAX_STEPS = 1
CODE_FAILED = 2


class SolverError(RuntimeError):
    """An ODE solve failed (e.g. it ran out of steps); the message says what to change."""


def result_code(result):
    """A diffrax result as an integer array: 0 success, 1 out of steps, 2 other failure.

    Built from public comparisons (`result == diffrax.RESULTS.successful`), so the
    codes stay fixed whatever numbering diffrax uses internally. Jittable and
    vmappable.

    **Arguments:** `result`: a `diffrax.RESULTS` item, possibly batched.

    **Returns:** an integer array of the batch shape (`CODE_SUCCESS`,
    `CODE_MAX_STEPS`, `CODE_FAILED`).
    """
    return jnp.where(
        result == diffrax.RESULTS.successful, CODE_SUCCESS,
        jnp.where(result == diffrax.RESULTS.max_steps_reached, CODE_MAX_STEPS, CODE_FAILED),
    )


def raise_if_failed(result, *, what: str, max_steps: int, names=None) -> None:
    """Raise `SolverError` if a (possibly batched) diffrax result is not success.

    A traced result (inside the caller's `jax.jit`/`vmap`/`grad`) cannot be read now
    and is let through: there the solve either ran with `throw=True` (diffrax's
    runtime error) or hands its `result` back to the caller.

    **Arguments:**

    - `result`: a `diffrax.RESULTS` item, possibly batched.
    - `what`: a description of the solve for the message.
    - `max_steps`: the step budget the solve ran with.
    - `names`: one name per member of a 1-D batch (e.g. muscles), or None.

    **Raises:** `SolverError` naming the first failing batch member (by its name when
    `names` are given) and what to change.
    """
    if not all(is_concrete(x) for x in jax.tree_util.tree_leaves(result)):
        return
    ok = np.asarray(result == diffrax.RESULTS.successful)
    if np.all(ok):
        return
    bad = int(np.argmax(~ok.reshape(-1)))
    member = (f"batch member {bad}" if names is None or len(names) != ok.size
              else f"{names[bad]!r} (batch member {bad})")
    # The failing member's item: index the (batched) enumeration as a pytree.
    item = jax.tree_util.tree_map(lambda v: jnp.reshape(v, -1)[bad], result)
    if bool(item == diffrax.RESULTS.max_steps_reached):
        raise SolverError(
            f"{what}: the solver ran out of steps (max_steps={max_steps}) for {member}. "
            "Raise max_steps, shorten t1, or loosen rtol/atol."
        )
    message = str(diffrax.RESULTS[item]).rstrip(".")
    raise SolverError(f"{what}: the solve failed for {member}: {message}.")


#: A solve warns (`ToleranceWarning`) when its whole solution stays below this many
#: `atol`: the absolute tolerance then controls the error, not `rtol` (measured on the
#: string model: eta = 1e12, E = 1e4, a 4e-10 m response with the default atol 1e-10 m
#: was 40 % off a tight reference).
ATOL_MARGIN = 1e3


class ToleranceWarning(UserWarning):
    """The solution stays so small that `atol`, not `rtol`, sets its accuracy."""


def warn_if_below_atol(ys, atol, what: str, *, components=None, stacklevel: int = 3) -> None:
    """Warn (`ToleranceWarning`) when a trajectory stays below `ATOL_MARGIN * atol`.

    For each trajectory (the last two axes of `ys` are time and state) the largest
    |y| over its save times and `components` is compared with `ATOL_MARGIN * atol`.
    Traced `ys` (inside a caller's jit), non-finite and identically zero trajectories
    are let through.

    **Arguments:**

    - `ys`: states, shape `(..., T, n)` (a pytree: its array leaves are checked).
    - `atol`: the absolute tolerance of the solve (a scalar or per-component array).
    - `what`: the solve, for the message.
    - `components`: the state components to look at (None: all).
    """
    for leaf in jax.tree_util.tree_leaves(ys):
        if not is_concrete(leaf) or np.ndim(leaf) < 2 or not is_concrete(atol):
            continue
        y = np.abs(np.asarray(leaf, dtype=float))
        if components is not None:
            y = y[..., list(components)]
        tol = float(np.max(np.asarray(atol, dtype=float)))
        with np.errstate(invalid="ignore"):
            amp = np.max(y, axis=(-2, -1)) if y.size else np.asarray(np.inf)
        # An identically zero trajectory (e.g. an invariant equilibrium) is exact at any
        # atol: nothing to warn about.
        small = np.isfinite(amp) & (amp > 0) & (amp < ATOL_MARGIN * tol)
        if np.any(small):
            low = float(np.min(amp[small]))
            warnings.warn(
                f"{what}: the solution stays below {low:.3g} in magnitude, less than "
                f"{ATOL_MARGIN:g} x atol = {ATOL_MARGIN * tol:.3g}, so atol rather than "
                f"rtol sets its accuracy (it may be far off); pass atol <= "
                f"{max(low, 1e-300) * 1e-6:.1g} (1e-6 of the solution).",
                ToleranceWarning, stacklevel=stacklevel,
            )
            return


#: Peak force, in units of the muscle's `F_max`, above which a contraction is implausible:
#: eccentric force plateaus near 1.4-1.8 `F_max` (Thelen 2003's `F_len` 1.4 to 1.8).
PLAUSIBLE_FORCE_RATIO = 2.0
#: Tendon strain above which a result is past the physiological range: tendons work
#: below ~4-10 % strain and rupture near 10-20 % [M12 §2; Marino's lessons].
PLAUSIBLE_TENDON_STRAIN = 0.15


class PlausibilityWarning(UserWarning):
    """A result that is physically implausible (a force many times `F_max`, a tendon far
    past its strain range): the inputs are probably inconsistent."""


def warn_if_implausible(what: str, *, force=None, F_max=None, tendon_length=None,
                        tendon_elongation=None, rest_length=None, fiber_length=None,
                        fiber_floor=None, hint: str = "", stacklevel: int = 3) -> None:
    """Warn (`PlausibilityWarning`) when concrete results leave the physiological range.

    **Arguments:**

    - `what`: the solve, for the message.
    - `force`, `F_max`: forces (N) with the batch in front and time last, and the
      muscle's maximum isometric force (N, scalar or of the batch shape): warns when
      the peak exceeds `PLAUSIBLE_FORCE_RATIO` times `F_max`.
    - `tendon_length` or `tendon_elongation` (m, batch in front, time last) and the
      tendon's `rest_length` (m, scalar or of the batch shape): warns when the strain
      exceeds `PLAUSIBLE_TENDON_STRAIN`.
    - `fiber_length` (m, batch in front, time last) and the muscle's `fiber_floor` (m,
      its minimum fiber length, scalar or of the batch shape): warns when the fiber
      reaches the floor, where the model clamps it (OpenSim's minimum fiber length).
    - `hint`: what to check, appended to the message.

    Traced values (inside the caller's transform) and NaN (a failed solve, reported
    by its result code) are let through.
    """
    checks = []
    if force is not None and F_max is not None and is_concrete(force) and is_concrete(F_max):
        f = np.asarray(force, dtype=float)
        fm = np.broadcast_to(np.asarray(F_max, dtype=float), f.shape[:-1] or ())
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.nanmax(np.abs(f), axis=-1, initial=0.0) / fm
        if np.any(ratio > PLAUSIBLE_FORCE_RATIO):
            i = np.unravel_index(int(np.nanargmax(ratio)), np.shape(ratio))
            member = f" (batch member {tuple(int(j) for j in i)})" if np.ndim(ratio) else ""
            checks.append(
                f"the peak force {float(np.nanmax(np.abs(f[i]))):.6g} N is "
                f"{float(ratio[i]):.3g} x F_max = {float(fm[i]):.6g} N{member}, above the "
                f"{PLAUSIBLE_FORCE_RATIO:g} x F_max a muscle can bear")
    length = tendon_length if tendon_length is not None else tendon_elongation
    if length is not None and is_concrete(length) and is_concrete(rest_length):
        rest = np.asarray(rest_length, dtype=float)[..., None]
        e = np.asarray(length, dtype=float) / rest
        if tendon_length is not None:
            e = e - 1.0  # a length, not an elongation
        with np.errstate(invalid="ignore"):
            peak = float(np.nanmax(e, initial=-np.inf))
        if peak > PLAUSIBLE_TENDON_STRAIN:
            checks.append(f"the tendon reaches a strain of {peak:.3g} "
                          f"({100 * peak:.3g} %), past the physiological range (tendons "
                          f"rupture near 10-20 %; warned above {PLAUSIBLE_TENDON_STRAIN:g})")
    if (fiber_length is not None and fiber_floor is not None and is_concrete(fiber_length)
            and is_concrete(fiber_floor)):
        fl = np.asarray(fiber_length, dtype=float)
        floor = np.broadcast_to(np.asarray(fiber_floor, dtype=float), fl.shape[:-1] or ())
        at = fl <= floor[..., None]  # the clamp returns the floor itself
        if np.any(at):
            i = np.unravel_index(int(np.argmax(at.reshape(-1))), at.shape)
            member = f" (batch member {tuple(int(j) for j in i[:-1])})" if at.ndim > 1 else ""
            checks.append(
                f"the fiber reaches its minimum length {float(floor[i[:-1]]):.4g} m{member} "
                f"at {int(np.sum(at[i[:-1]]))} of {at.shape[-1]} save times, where the "
                "model clamps it (it may not shorten further: the force there is the "
                "clamp's, not the muscle's)")
    if checks:
        warnings.warn(f"{what}: " + "; ".join(checks) + (f". Check {hint}." if hint else "."),
                      PlausibilityWarning, stacklevel=stacklevel)


# The process-wide state below is equinox's (`eqx.error_if` looks its jitted
# implementation up at each call), so two threads must not swap it at once.
_CHECKS_LOCK = threading.RLock()
_NAN_IMPL = None


def _nan_impl():
    """`eqx.error_if`'s jitted implementation with `on_error="nan"`, a jit of its own:
    the trace cache of equinox's (keyed on `on_error="default"`) is not shared, so a
    check traced in one mode is never reused in the other."""
    global _NAN_IMPL
    if _NAN_IMPL is None:
        impl = _eqx_errors.branched_error_if_impl

        def nan_impl(x, pred, index, msgs, *, on_error):
            return impl(x, pred, index, msgs, on_error="nan" if on_error == "default" else on_error)

        _NAN_IMPL = eqx.filter_jit(nan_impl)
    return _NAN_IMPL


@contextlib.contextmanager
def runtime_checks(enabled: bool):
    """Trace with the runtime checks of traced values (`eqx.error_if`) raising, or as NaN.

    `eqx.error_if` raises through a host callback, and JAX's persistent compilation
    cache does not store a program that holds one. A solve whose failure is read
    from its result code (an eager call of an entry point, whose inputs are checked
    on the host, or `throw=False` inside the caller's jit) needs no in-graph raise:
    traced inside `runtime_checks(False)`, every `eqx.error_if` (tendax's checks of
    traced parameters, diffrax's of its save times and first step) returns NaN where
    it would raise, so the program is callback-free and cacheable.
    `runtime_checks(True)` changes nothing: equinox's default (`EQX_ON_ERROR`,
    normally `raise`), or NaN inside an enclosing `runtime_checks(False)`.

    A program must carry the mode in its jit cache key (the static `throw` of the
    jitted solves), since the trace is what differs. Equinox's own implementation is
    swapped for a separately cached one while the block runs (equinox 0.13 looks it
    up at every call); with an equinox that lacks it the checks stay as they are and
    the program is simply not cached.
    """
    if enabled or not hasattr(_eqx_errors, "branched_error_if_impl_jit"):
        yield
        return
    with _CHECKS_LOCK:
        previous = _eqx_errors.branched_error_if_impl_jit
        _eqx_errors.branched_error_if_impl_jit = _nan_impl()
        try:
            yield
        finally:
            _eqx_errors.branched_error_if_impl_jit = previous


def checks_raise() -> bool:
    """Whether the checks of traced values traced now raise (False inside
    `runtime_checks(False)`, where they give NaN)."""
    return _NAN_IMPL is None or _eqx_errors.branched_error_if_impl_jit is not _NAN_IMPL


def _throw_of(fn):
    """`kwargs -> bool`: the keyword `throw` of a call of `fn`, else `fn`'s default
    (False when `fn` has none, e.g. one that takes it through `**settings`)."""
    param = inspect.signature(fn).parameters.get("throw")
    default = False if param is None or param.default is inspect.Parameter.empty else (
        param.default)
    return lambda kwargs: bool(kwargs.get("throw", default))


def host_checked(entry):
    """Decorate an entry point with a `throw` argument for calls inside a transform.

    Called on traced inputs (inside the caller's `jit`/`vmap`/`grad`) with
    `throw=False`, its checks of traced values are traced as NaN
    (`runtime_checks(False)`): the caller asked for result codes, not exceptions, and
    the program stays callback-free. With `throw=True` they raise in the graph. Called
    eagerly it runs as it is: its inputs are concrete (checked on the host) and its
    jitted solve (`checked_jit`) traces its own checks by its static `throw`.
    """
    throw_of = _throw_of(entry)

    @functools.wraps(entry)
    def wrapper(*args, **kwargs):
        if throw_of(kwargs) or not any(
                isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves((args, kwargs))):
            return entry(*args, **kwargs)
        with runtime_checks(False):  # held while the caller traces: no execution here
            return entry(*args, **kwargs)

    return wrapper


def checked_jit(fn):
    """`eqx.filter_jit(fn)` for the jitted solve of an entry point, traced inside
    `runtime_checks(throw)` of its static keyword `throw` (default: `fn`'s, else False).

    Eagerly an entry point passes `throw=False` (it raises from the result code after
    the call), so the program it compiles holds no host callback; under the caller's
    transform `throw=True` keeps the in-graph raise. The mode is part of the jit cache
    key through `throw`, and the lock of `runtime_checks` is held only while tracing.
    """
    throw_of = _throw_of(fn)

    @functools.wraps(fn)
    def traced(*args, **kwargs):
        with runtime_checks(throw_of(kwargs)):
            return fn(*args, **kwargs)

    return eqx.filter_jit(traced)
