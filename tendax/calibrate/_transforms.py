"""Parameter transforms of `tendax.calibrate`: each free field is optimised in an
unconstrained coordinate `z` chosen from its *kind*, so no trial step can leave the
physical range:

| kind | natural value | `x(z)` |
|---|---|---|
| `"positive"` | `x > 0` | `exp(z)` |
| `"negative"` | `x < 0` | `-exp(z)` |
| `"fraction"` | `0 < x < 1` | `sigmoid(z)` |
| `(lo, hi)` | `lo < x < hi` | `lo + (hi - lo) sigmoid(z)` |
| `"real"` | any | `x0_scale * z` (`x0_scale = |x0|`, 1 if `x0 = 0`) |

In log space a unit step is a factor `e` for every positive parameter whatever its
unit, which also makes the fit well scaled.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._internal._params import field_spec, get_field

_NAMED_KINDS = ("positive", "negative", "fraction", "real")


def _check_kind(name, kind):
    if isinstance(kind, str):
        if kind not in _NAMED_KINDS:
            raise ValueError(
                f"kind of {name!r} must be one of {_NAMED_KINDS} or a (lo, hi) pair, "
                f"got {kind!r}."
            )
        return kind
    try:
        lo, hi = (float(v) for v in kind)
    except (TypeError, ValueError):
        raise ValueError(
            f"kind of {name!r} must be a name or (lo, hi), got {kind!r}."
        ) from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"bounds of {name!r} need finite lo < hi, got {kind!r}.")
    return (lo, hi)


def to_natural(kind, z, scale=1.0):
    """Natural value of a field from its unconstrained coordinate `z` (see table)."""
    if kind == "positive":
        return jnp.exp(z)
    if kind == "negative":
        return -jnp.exp(z)
    if kind == "fraction":
        return jax.nn.sigmoid(z)
    if kind == "real":
        return scale * z
    lo, hi = kind
    return lo + (hi - lo) * jax.nn.sigmoid(z)


def to_unconstrained(kind, x, scale=1.0):
    """Inverse of `to_natural`."""
    if kind == "positive":
        return jnp.log(x)
    if kind == "negative":
        return jnp.log(-x)
    if kind == "fraction":
        return jnp.log(x) - jnp.log1p(-x)
    if kind == "real":
        return x / scale
    lo, hi = kind
    u = (x - lo) / (hi - lo)
    return jnp.log(u) - jnp.log1p(-u)


def _in_domain(kind, x) -> bool:
    x = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(x)):
        return False
    if kind == "positive":
        return bool(np.all(x > 0))
    if kind == "negative":
        return bool(np.all(x < 0))
    if kind == "fraction":
        return bool(np.all((x > 0) & (x < 1)))
    if kind == "real":
        return True
    return bool(np.all((x > kind[0]) & (x < kind[1])))


#: The calibration kind of each declared field domain (`tendax._internal._params`).
KIND_OF_DOMAIN = {
    "positive": "positive",
    "nonnegative": "positive",  # a fit that needs an exact 0 should fix the field
    "negative": "negative",
    "fraction": "fraction",
    "open_fraction": "fraction",
    "real": "real",
}


def field_kind(params, name: str):
    """The default kind of field `name` (dotted for nested Modules) of `params`.

    It follows from the domain the field declares (`domain="positive"` ->
    `"positive"`, `"fraction"` -> `"fraction"`, ...: see `KIND_OF_DOMAIN`), so the
    calibration can never step out of the range the model's `check()` accepts. A
    field without a declared domain is `"positive"`.
    """
    *path, leaf = name.split(".")
    owner = get_field(params, ".".join(path)) if path else params
    domain = field_spec(owner, leaf).get("domain") if dataclasses.is_dataclass(owner) else None
    return KIND_OF_DOMAIN.get(domain, "positive")


@dataclasses.dataclass(frozen=True)
class Spec:
    """The free fields of a fit: names, kinds and shapes (hashable, static)."""

    names: tuple
    kinds: tuple
    shapes: tuple

    @property
    def sizes(self):
        return tuple(int(np.prod(s, dtype=int)) for s in self.shapes)

    def labels(self) -> list[str]:
        """One label per scalar: `E`, or `x[0]`, `x[1]` for an array field."""
        out = []
        for name, shape in zip(self.names, self.shapes, strict=True):
            size = int(np.prod(shape, dtype=int))
            out += [name] if shape == () else [f"{name}[{i}]" for i in range(size)]
        return out


def make_spec(params, free, kinds=None) -> Spec:
    """Check the free names against `params` and resolve their kinds.

    **Raises:** `ValueError` for an unknown or repeated field, a bad kind, or a start
    value outside the domain of its kind.
    """
    if isinstance(free, str):
        free = tuple(f.strip() for f in free.split(",") if f.strip())
    free = tuple(free)
    if not free:
        raise ValueError("free must name at least one field of params.")
    if len(set(free)) != len(free):
        raise ValueError(f"free lists a field twice: {free}.")
    kinds = dict(kinds or {})
    unknown = set(kinds) - set(free)
    if unknown:
        raise ValueError(f"kinds names fields that are not free: {sorted(unknown)}.")
    out_kinds, shapes = [], []
    for name in free:
        try:
            value = get_field(params, name)
        except AttributeError:
            raise ValueError(
                f"{type(params).__name__} has no field {name!r}; free fields must be "
                "field names (dotted for nested Modules, e.g. 'muscle.F_max')."
            ) from None
        kind = _check_kind(name, kinds.get(name, field_kind(params, name)))
        if not _in_domain(kind, value):
            raise ValueError(
                f"start value {name} = {np.asarray(value)!r} is outside the domain of kind "
                f"{kind!r}; pass a value inside it or kinds={{{name!r}: ...}}."
            )
        out_kinds.append(kind)
        shapes.append(tuple(np.shape(value)))
    return Spec(free, tuple(out_kinds), tuple(shapes))


def real_scales(params, spec: Spec):
    """Per-field scale of the `"real"` kind: `|x0|` (1 where `x0 = 0`)."""
    out = []
    for name, kind in zip(spec.names, spec.kinds, strict=True):
        x = jnp.asarray(get_field(params, name), dtype=float)
        s = jnp.where(jnp.abs(x) > 0, jnp.abs(x), 1.0) if kind == "real" else jnp.ones_like(x)
        out.append(s)
    return tuple(out)


def pack(params, spec: Spec, scales):
    """Flat unconstrained vector `z` of the free fields of `params`."""
    parts = [
        to_unconstrained(kind, jnp.asarray(get_field(params, n), dtype=float), s).reshape(-1)
        for n, kind, s in zip(spec.names, spec.kinds, scales, strict=True)
    ]
    return jnp.concatenate(parts)


def unpack(z, params, spec: Spec, scales):
    """`params` with its free fields set from the unconstrained vector `z`."""
    values, start = [], 0
    for kind, shape, size, s in zip(spec.kinds, spec.shapes, spec.sizes, scales, strict=True):
        values.append(to_natural(kind, z[start : start + size].reshape(shape), s))
        start += size
    return eqx.tree_at(
        lambda p: tuple(get_field(p, n) for n in spec.names), params, tuple(values),
        is_leaf=lambda x: x is None,
    )


def natural_values(z, spec: Spec, scales):
    """Flat natural values of the free fields from `z`."""
    out, start = [], 0
    for kind, size, s in zip(spec.kinds, spec.sizes, scales, strict=True):
        out.append(to_natural(kind, z[start : start + size], jnp.reshape(s, -1)))
        start += size
    return jnp.concatenate(out)


