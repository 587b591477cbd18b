"""Input checks shared by every model.

Checks run eagerly on concrete values at the API boundary and raise `ValueError`
with a message that says what to change. A traced value (inside `jax.jit`,
`vmap`, `grad`) cannot be inspected now, so the check returns it guarded by
`eqx.error_if`: the same condition raises when the compiled program runs. Callers
must therefore use the returned value (`x = check_positive("x", x)`), as they use
the Module returned by `params.check()`.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._batching import float_array


def is_concrete(x) -> bool:
    """True when `x` holds a value now (not a tracer inside jit/vmap/grad)."""
    return not isinstance(x, jax.core.Tracer)


def _as_numpy(x):
    return np.asarray(jax.device_get(x), dtype=np.float64)


def _check(name: str, value, ok, rule: str, hint: str = ""):
    """Raise `ValueError` unless `ok(v)` holds everywhere on a concrete `value`; guard
    a traced one with `eqx.error_if`. `ok(v, xp)` maps an array to a
    boolean mask with `xp` = numpy (concrete: no JAX op, so nothing is traced inside
    the caller's jit) or jax.numpy (traced)."""
    if not is_concrete(value):
        v = jnp.asarray(value)
        return eqx.error_if(v, ~ok(v, jnp), f"{name} must be {rule}.{hint}")
    v = _as_numpy(value)
    if not np.all(ok(v, np)):
        raise ValueError(f"{name} must be {rule}, got {v!r}.{hint}")
    return value


def check_finite(name: str, value):
    """Raise `ValueError` if a concrete `value` has a NaN or infinite entry.

    **Returns:** `value` (guarded by `eqx.error_if` when traced).
    """
    return _check(name, value, lambda v, xp: xp.isfinite(v), "finite")


def check_positive(name: str, value, *, unit: str = ""):
    """Raise `ValueError` if a concrete `value` is not finite and > 0.

    **Returns:** `value` (guarded by `eqx.error_if` when traced).
    """
    u = f" {unit}" if unit else ""
    return _check(name, value, lambda v, xp: xp.isfinite(v) & (v > 0), f"finite and > 0{u}",
                  " Pass a positive value.")


def check_nonnegative(name: str, value, *, unit: str = ""):
    """Raise `ValueError` if a concrete `value` is not finite and >= 0.

    **Returns:** `value` (guarded by `eqx.error_if` when traced).
    """
    u = f" {unit}" if unit else ""
    return _check(name, value, lambda v, xp: xp.isfinite(v) & (v >= 0), f"finite and >= 0{u}")


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    """Raise `ValueError` if `value` is not one of `choices`."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}.")


def reject_renamed(where: str, given: dict, **renames: str) -> None:
    """Raise `TypeError` for keywords in `given` (a `**kwargs` dict), naming the new
    keyword where `renames` maps an old one to it.

    The one place a renamed keyword is reported, so that old code fails with the
    replacement named instead of Python's bare "unexpected keyword argument".
    """
    for key in given:
        if key in renames:
            raise TypeError(f"{where}: the keyword {key!r} is now {renames[key]!r}; "
                            f"pass {renames[key]}={given[key]!r}.")
        raise TypeError(f"{where} got an unexpected keyword argument {key!r}.")


def check_tolerances(rtol, atol) -> None:
    """Raise `ValueError` unless the solver tolerances are finite and > 0.

    Meant for trace time: tolerances are Python numbers (static settings of the
    solve), so they are checked even inside `jax.jit`; a traced tolerance is skipped.
    A zero or negative tolerance would otherwise be accepted by diffrax and give a
    wrong answer without any error.

    **Arguments:** `rtol`, `atol`: the relative and absolute tolerances.

    **Raises:** `ValueError` naming the bad tolerance and what to pass instead.
    """
    for name, value, example in (("rtol", rtol, "1e-8"), ("atol", atol, "1e-10")):
        if not is_concrete(value):
            continue
        try:
            v = _as_numpy(value)
        except (TypeError, ValueError):
            v = np.array(np.nan)
        if isinstance(value, bool) or v.size == 0 or not np.all(np.isfinite(v)) or np.any(
            v <= 0
        ):
            raise ValueError(
                f"{name} must be a finite number > 0, got {value!r}. Pass a positive "
                f"tolerance, e.g. {name}={example}."
            )


def check_count(name: str, value, low: int = 0) -> int:
    """Return a count as an `int`; raise `ValueError` unless it is an integer >= `low`.

    Integral floats (`10.0`) are accepted; `10.5`, NaN, infinities, booleans and
    traced values are not (counts fix array shapes and loop bounds, so they must be
    known at trace time).

    **Arguments:** `name` for the message; `value` the count; `low` its minimum.

    **Returns:** `int(value)`.

    **Raises:** `ValueError` saying which count and what it must be.
    """
    try:
        ok = not isinstance(value, bool) and int(value) == value and value >= low
    except (TypeError, ValueError, OverflowError, jax.errors.ConcretizationTypeError):
        ok = False
    if not ok:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}.")
    return int(value)


def check_ts(ts, t1=None, *, name: str = "ts", strict: bool = False) -> None:
    """Raise `ValueError` unless concrete save times are usable.

    `ts` must be a non-empty, finite, non-decreasing (`strict`: increasing) 1-D array
    inside `[0, t1]` (`t1` defaults to the last save time, which must then be > 0).
    Traced `ts` or `t1` (the caller's jit) are left to the solver. The one check of
    save times in tendax.

    **Raises:** `ValueError` saying which condition failed and the values found.
    """
    if not (is_concrete(ts) and (t1 is None or is_concrete(t1))):
        return
    t = np.asarray(ts, dtype=np.float64)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {t.shape}.")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{name} must be finite.")
    if np.any(np.diff(t) < 0) or (strict and np.any(np.diff(t) == 0)):
        raise ValueError(f"{name} must be {'strictly increasing' if strict else 'non-decreasing'}"
                         " (times in s).")
    end = float(t[-1]) if t1 is None else float(np.asarray(t1, dtype=np.float64))
    if end <= 0:
        raise ValueError(f"the final time must be > 0 s, got {end}.")
    if np.any(t < 0) or np.any(t > end * (1 + 1e-12)):
        raise ValueError(
            f"{name} must lie in [0, t1] = [0, {end}] s; got values in "
            f"[{t.min()}, {t.max()}]."
        )


def tolerance_arrays(rtol, atol):
    """Check the solver tolerances (`check_tolerances`) and return them as float arrays.

    The entry points pass tolerances to their jitted solves as arrays, so that they are
    traced arguments: a new tolerance reuses the compiled program.

    **Returns:** `(rtol, atol)` as float64 arrays (an `atol` array keeps its shape).

    **Raises:** `ValueError` as `check_tolerances`.
    """
    check_tolerances(rtol, atol)
    return float_array(rtol), float_array(atol)
