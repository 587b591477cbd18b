"""Input checks shared by every model.

Checks run eagerly on concrete values at the API boundary and raise `ValueError`
with a message that says what to change. Under `jax.jit` (traced values) the
eager checks are skipped and the models rely on `eqx.error_if` instead, so a bad
value never turns into a silent NaN.
"""

from __future__ import annotations

import equinox as eqx
import jax
import numpy as np


def is_concrete(x) -> bool:
    """True when `x` holds a value now (not a tracer inside jit/vmap/grad)."""
    return not isinstance(x, jax.core.Tracer)


def _as_numpy(x):
    return np.asarray(jax.device_get(x), dtype=np.float64)


def check_finite(name: str, value) -> None:
    """Raise `ValueError` if a concrete `value` has a NaN or infinite entry."""
    if is_concrete(value):
        v = _as_numpy(value)
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name} must be finite, got {v!r}.")


def check_positive(name: str, value, *, unit: str = "") -> None:
    """Raise `ValueError` if a concrete `value` is not finite and > 0."""
    if is_concrete(value):
        v = _as_numpy(value)
        if not np.all(np.isfinite(v)) or np.any(v <= 0):
            u = f" {unit}" if unit else ""
            raise ValueError(
                f"{name} must be finite and > 0{u}, got {v!r}. Pass a positive value."
            )


def check_nonnegative(name: str, value, *, unit: str = "") -> None:
    """Raise `ValueError` if a concrete `value` is not finite and >= 0."""
    if is_concrete(value):
        v = _as_numpy(value)
        if not np.all(np.isfinite(v)) or np.any(v < 0):
            u = f" {unit}" if unit else ""
            raise ValueError(f"{name} must be finite and >= 0{u}, got {v!r}.")


def check_in_range(name: str, value, lo: float, hi: float) -> None:
    """Raise `ValueError` if a concrete `value` lies outside [lo, hi] or is NaN."""
    if is_concrete(value):
        v = _as_numpy(value)
        if not np.all(np.isfinite(v)) or np.any(v < lo) or np.any(v > hi):
            raise ValueError(f"{name} must lie in [{lo}, {hi}], got {v!r}.")


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    """Raise `ValueError` if `value` is not one of `choices`."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}.")


def check_module_fields(module: eqx.Module, rules: dict[str, str]) -> None:
    """Check the fields of a parameter Module by rule name.

    **Arguments:**

    - `module`: an `equinox.Module` of parameters.
    - `rules`: field name -> one of `"positive"`, `"nonnegative"`, `"fraction"`,
      `"finite"`.

    **Raises:** `ValueError` naming the class and the field.
    """
    cls = type(module).__name__
    for field, rule in rules.items():
        value = getattr(module, field)
        label = f"{cls}.{field}"
        if rule == "positive":
            check_positive(label, value)
        elif rule == "nonnegative":
            check_nonnegative(label, value)
        elif rule == "fraction":
            check_in_range(label, value, 0.0, 1.0)
        elif rule == "finite":
            check_finite(label, value)
        else:  # pragma: no cover - programming error
            raise AssertionError(rule)

