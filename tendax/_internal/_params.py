"""Parameter Modules whose fields declare their unit, domain and typical range once.

Every tendax parameter class (`StringParams`, `TendonParams`, `MuscleParams`, ...)
declares each physical field with `param(default, unit=..., domain=..., typical=...)`.
From that single declaration follow:

- `check()`: a non-finite or out-of-domain value raises `ValueError` naming the
  field, its unit and what to pass (concrete values), or is guarded by
  `eqx.error_if` (traced values, under `jax.jit`/`vmap`/`grad`), so a bad value
  never runs silently into the solver;
- the unit-mistake warning: a concrete value far outside the field's typical range
  (`E = 20` for 20 MPa, `r_f = 4.0` for 4 µm) warns with the SI unit and the range;
- the calibration transforms (`tendax.calibrate` optimises a `"positive"` field in
  log space, a `"fraction"` through a logit, ...);
- `repr(params)` and `params.summary()`, which show every value with its unit.
"""

from __future__ import annotations

import dataclasses
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._validate import is_concrete

#: Domains a field may declare, with the rule in words (for messages).
DOMAINS = {
    "positive": "finite and > 0",
    "nonnegative": "finite and >= 0",
    "negative": "finite and < 0",
    "fraction": "in [0, 1]",
    "open_fraction": "in (0, 1)",
    "real": "finite",
}

#: How far outside its typical range a value must lie to warn of a unit mistake.
UNIT_WARNING_FACTOR = 1.0


class UnitWarning(UserWarning):
    """A parameter value far outside its typical range: probably the wrong unit."""


def param(default=dataclasses.MISSING, *, unit: str, domain: str, typical=None, **kwargs):
    """Declare a physical parameter field of an `equinox.Module`.

    **Arguments:**

    - `default`: the default value (SI units).
    - `unit`: its SI unit, e.g. `"Pa"`, `"m"`, `"N s/m"`, `"-"` for dimensionless.
    - `domain`: one of `DOMAINS` (`"positive"`, `"nonnegative"`, `"negative"`,
      `"fraction"`, `"open_fraction"`, `"real"`).
    - `typical`: `(lo, hi)` of physiologically typical magnitudes in SI units; a
      concrete value outside it warns (`UnitWarning`). None: no warning.
    - `kwargs`: passed to `eqx.field` (e.g. `default_factory`).

    **Returns:** an `eqx.field` carrying `{"unit", "domain", "typical"}` metadata.
    """
    if domain not in DOMAINS:
        raise ValueError(f"domain must be one of {sorted(DOMAINS)}, got {domain!r}.")
    metadata = {"unit": unit, "domain": domain, "typical": typical}
    if default is not dataclasses.MISSING:
        kwargs["default"] = default
    return eqx.field(metadata=metadata, **kwargs)


def get_field(params, path: str):
    """`params.a.b` for the dotted field path `"a.b"` (nested Modules).

    The one dotted access of tendax (grid axes, calibration's free fields, the CLI's
    `--start`). **Raises:** `ValueError` naming the fields there are, for a name that
    is not a field.
    """
    node = params
    for i, name in enumerate(path.split(".")):
        names = [f.name for f in dataclasses.fields(node)] if dataclasses.is_dataclass(
            node) else []
        if name not in names:
            where = ".".join(path.split(".")[:i]) or type(params).__name__
            raise ValueError(f"{path!r}: {where} has no field {name!r}; its fields: "
                             f"{', '.join(names) or 'none'}.")
        node = getattr(node, name)
    return node


def set_fields(params, values: dict):
    """`params` with each dotted field path of `values` replaced by its value.

    **Raises:** `ValueError` for a name that is not a field (as `get_field`)."""
    for path, v in values.items():
        get_field(params, path)
        params = eqx.tree_at(lambda p, path=path: get_field(p, path), params, v)
    return params


def param_fields(module_or_cls) -> list[dataclasses.Field]:
    """The fields of a Module declared with `param` (those carrying a domain)."""
    return [f for f in dataclasses.fields(module_or_cls) if "domain" in f.metadata]


def field_spec(module_or_cls, name: str) -> dict:
    """`{"unit", "domain", "typical"}` of field `name`, or `{}` if undeclared."""
    for f in dataclasses.fields(module_or_cls):
        if f.name == name:
            return dict(f.metadata)
    return {}


def _is_traced(x) -> bool:
    return not is_concrete(x)  # the one test of tracedness (`_validate.is_concrete`)


def _violations(domain: str, v):
    """Boolean mask of entries of `v` (numpy or jax) outside `domain`."""
    xp = jnp if _is_traced(v) else np
    bad = ~xp.isfinite(v)
    if domain == "positive":
        bad = bad | (v <= 0)
    elif domain == "nonnegative":
        bad = bad | (v < 0)
    elif domain == "negative":
        bad = bad | (v >= 0)
    elif domain == "fraction":
        bad = bad | (v < 0) | (v > 1)
    elif domain == "open_fraction":
        bad = bad | (v <= 0) | (v >= 1)
    return bad


def _message(cls: str, name: str, spec: dict, got) -> str:
    unit = spec["unit"]
    u = "" if unit in ("-", "") else f" {unit}"
    msg = f"{cls}.{name} must be {DOMAINS[spec['domain']]}{u}"
    if got is not None:
        msg += f", got {got!r}"
    typical = spec.get("typical")
    if typical is not None:
        msg += f". Typical values lie in [{typical[0]:g}, {typical[1]:g}]{u}"
    return msg + "."


def unit_findings(cls: str, name: str, spec: dict, v: np.ndarray) -> list[str]:
    """Messages for the entries of a concrete `v` far outside the field's typical range.

    A scalar gives one message; a batch one naming the offending members (their flat
    indices and values, the first five), so a grid built from presets says which
    member carries the mistake.
    """
    typical = spec.get("typical")
    if typical is None or v.size == 0:
        return []
    lo, hi = typical
    mag = np.abs(v)
    # Zero is a legitimate value of a real or nonnegative field (no damping, no offset).
    skip = (v == 0) if spec["domain"] in ("real", "nonnegative") else np.zeros(v.shape, bool)
    with np.errstate(invalid="ignore"):
        out = ~skip & np.isfinite(v) & ((mag < lo / UNIT_WARNING_FACTOR)
                                        | (mag > hi * UNIT_WARNING_FACTOR))
    if not np.any(out):
        return []
    unit = spec["unit"]
    if v.ndim == 0:
        what, verb = f"{cls}.{name} = {float(v)!r}", "lies"
    else:
        idx = np.flatnonzero(out.reshape(-1))
        shown = ", ".join(f"[{i}] = {float(v.reshape(-1)[i])!r}" for i in idx[:5])
        more = f" and {idx.size - 5} more" if idx.size > 5 else ""
        what = f"{cls}.{name}: {idx.size} of {v.size} batch members ({shown}{more})"
        verb = "lies" if idx.size == 1 else "lie"
    return [
        f"{what} {verb} outside its typical range [{lo:g}, {hi:g}] {unit}: the value is "
        f"read in SI units ({unit}); check that it was not given in another unit (MPa "
        "for Pa, mm or µm for m, ms for s, % for a fraction)."
    ]


def _warn_unit(cls: str, name: str, spec: dict, v: np.ndarray, stacklevel: int) -> None:
    for message in unit_findings(cls, name, spec, v):
        warnings.warn(message, UnitWarning, stacklevel=stacklevel)


def _warn_unit_traced(cls: str, name: str, spec: dict, v) -> None:
    """The unit-mistake warning of a traced value, given on the host once it is known.

    Inside the caller's `jit`/`vmap`/`grad` the value is not known at trace time; a
    `jax.debug.callback` warns when the program runs. Only where the checks of traced
    values raise (`runtime_checks(True)`, the default): such a program holds host
    callbacks already, while a callback-free one (`throw=False`, result codes) stays
    free of them; `tendax.check_units` checks a batch before a transform.
    """
    # Imported here: _errors loads diffrax, which `tendax.UnitWarning` alone should not.
    from ._errors import checks_raise

    if spec.get("typical") is None or not checks_raise():
        return

    def warn(value):
        v = np.asarray(value, dtype=np.float64)
        # A value outside the domain raises (its `eqx.error_if`); no unit advice for it.
        v = np.where(_violations(spec["domain"], v), np.nan, v)
        _warn_unit(cls, name, spec, v, stacklevel=2)

    jax.debug.callback(warn, v)


def check_value(cls: str, name: str, spec: dict, value, *, warn: bool = True,
                stacklevel: int = 4):
    """Check one field value against its declared domain.

    **Arguments:**

    - `cls`, `name`: class and field names for the message.
    - `spec`: the field's `{"unit", "domain", "typical"}`.
    - `value`: a Python number, numpy or jax array, or a tracer.
    - `warn`: warn (`UnitWarning`) for a concrete value outside `typical`.

    **Returns:** `value`, with an `eqx.error_if` guard attached when it is traced.

    **Raises:** `ValueError` for a concrete value outside the domain.
    """
    if value is None:
        return value
    if _is_traced(value):
        v = jnp.asarray(value)
        if warn:
            _warn_unit_traced(cls, name, spec, v)
        return eqx.error_if(v, _violations(spec["domain"], v),
                            _message(cls, name, spec, None))
    try:
        v = np.asarray(jax.device_get(value), dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"{cls}.{name} must be a number or an array of numbers ({spec['unit']}), "
            f"got {type(value).__name__} {value!r}."
        ) from None
    if np.any(_violations(spec["domain"], v)):
        raise ValueError(_message(cls, name, spec, v.tolist() if v.ndim else float(v)))
    if warn:
        _warn_unit(cls, name, spec, v, stacklevel)
    return value


def check_fields(module, *, warn: bool = True, stacklevel: int = 5):
    """Check every `param` field of `module` (see `check_value`); nested Modules too.

    **Returns:** `module`, with traced fields guarded by `eqx.error_if` (use the
    returned Module so the guards run).

    **Raises:** `ValueError` naming the first bad field.
    """
    cls = type(module).__name__
    names, values = [], []
    for f in dataclasses.fields(module):
        value = getattr(module, f.name)
        if "domain" in f.metadata:
            new = check_value(cls, f.name, f.metadata, value, warn=warn,
                              stacklevel=stacklevel)
        elif isinstance(value, Params):
            new = value.check()
        else:
            continue
        if new is not value:
            names.append(f.name)
            values.append(new)
    if not names:
        return module
    return eqx.tree_at(lambda m: [getattr(m, n) for n in names], module, values,
                       is_leaf=lambda x: x is None)


def check_units(params, *, warn: bool = True) -> list[str]:
    """Check every declared field of `params` against its typical range, on the host.

    The unit-mistake check (`E = 20` meant as MPa, `r_f = 4` as µm, `tau_a = 15` as ms)
    runs on concrete values when an entry point is called. Call this before handing
    parameters to your own `jax.jit`/`vmap`/`grad` (a fit's loss, a batch built with
    `jnp.stack`): there a solve called with `throw=False` does not look at them, and
    with `throw=True` it warns only when the program runs.

    **Arguments:**

    - `params`: a tendax parameter Module (`StringParams`, `TendonParams`,
      `MuscleParams`, `MTUParams`, a `MuscleTendonUnit`, ...), possibly batched;
      nested Modules are checked too.
    - `warn`: also issue each finding as a `UnitWarning`.

    **Returns:** the findings as messages (empty when every value is typical); a
    batch names its offending members.

    **Raises:** `TypeError` for traced fields (call it outside the transform);
    `ValueError` for a value outside its domain (as `params.check()`).
    """
    findings = []

    def visit(module):
        cls = type(module).__name__
        for f in dataclasses.fields(module):
            value = getattr(module, f.name)
            if isinstance(value, eqx.Module):
                visit(value)
            elif "domain" in f.metadata and value is not None:
                if _is_traced(value):
                    raise TypeError(
                        f"check_units: {cls}.{f.name} is traced; call check_units on the "
                        "concrete parameters, before jax.jit/vmap/grad."
                    )
                check_value(cls, f.name, f.metadata, value, warn=False)
                v = np.asarray(jax.device_get(value), dtype=np.float64)
                findings.extend(unit_findings(cls, f.name, f.metadata, v))

    if not isinstance(params, eqx.Module):
        raise TypeError(f"check_units needs a tendax parameter Module, got "
                        f"{type(params).__name__}.")
    visit(params)
    if warn:
        for message in findings:
            warnings.warn(message, UnitWarning, stacklevel=2)
    return findings


def _format_value(v) -> str:
    if _is_traced(v):
        return f"<traced {jnp.shape(v)}>"
    try:
        a = np.asarray(jax.device_get(v))
    except (TypeError, ValueError):
        return repr(v)
    if a.ndim == 0:
        return f"{float(a):.6g}" if np.issubdtype(a.dtype, np.number) else repr(v)
    if a.size <= 4:
        return "[" + ", ".join(f"{float(x):.6g}" for x in a.ravel()) + "]"
    return f"array{a.shape}[{float(a.min()):.4g} .. {float(a.max()):.4g}]"


class Params(eqx.Module):
    """Base of the tendax parameter Modules: checks, repr and summary from the fields.

    Subclasses declare their fields with `param(...)`; nothing else is inherited.
    """

    def check(self):
        """Check every field against its declared domain; return the (guarded) Module.

        Concrete values are checked now; traced values (inside `jax.jit`, `vmap`,
        `grad`) get an `eqx.error_if` guard, so use the returned Module.

        **Raises:** `ValueError` naming the field, its unit and its allowed range.
        """
        return check_fields(self)

    def __repr__(self) -> str:
        parts = []
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            unit = f.metadata.get("unit")
            text = repr(v) if isinstance(v, eqx.Module) else _format_value(v)
            parts.append(f"{f.name}={text}" + (f" {unit}" if unit not in (None, "-") else ""))
        return f"{type(self).__name__}(" + ", ".join(parts) + ")"

    def summary(self) -> str:
        """A table of every field: name, value, SI unit, domain, typical range."""
        rows = [f"{type(self).__name__}"]
        width = max([len(f.name) for f in dataclasses.fields(self)] + [4])
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, eqx.Module):
                sub = v.summary() if isinstance(v, Params) else repr(v)
                rows.append(f"  {f.name:<{width}} " + sub.replace("\n", "\n  "))
                continue
            md = f.metadata
            typical = md.get("typical")
            rng = "" if typical is None else f"typical [{typical[0]:g}, {typical[1]:g}]"
            rows.append(f"  {f.name:<{width}} {_format_value(v):>14}  {md.get('unit', ''):<8} "
                        f"{md.get('domain', ''):<12} {rng}")
        return "\n".join(rows)
