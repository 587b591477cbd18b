"""The one batching convention of every tendax entry point.

A parameter Module is *batched* when its float fields carry leading axes: the
fields broadcast together to a batch shape `S` (`()` for one parameter set; a
scalar field is shared by every member). Every public entry point maps its solve
over `S` with `jax.vmap` and prepends `S` to every array of its result.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def require(params, cls, argument: str):
    """Raise `TypeError` unless `params` is an instance of `cls`.

    **Arguments:** `params`, the expected class `cls`, the argument's name.

    **Raises:** `TypeError` saying what was passed and what is expected (a dict or
    a Module of another model, e.g. muscle and tendon swapped).
    """
    if not isinstance(params, cls):
        got = type(params).__name__
        hint = ""
        if isinstance(params, dict):
            hint = f" Build it with {cls.__name__}(**values)."
        raise TypeError(
            f"{argument} must be a {cls.__name__}, got {got}.{hint} Check the order of "
            "the arguments."
        )
    return params


def _field_shapes(params) -> dict[str, tuple]:
    out = {}
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if isinstance(value, eqx.Module):
            out.update({f"{f.name}.{k}": s for k, s in _field_shapes(value).items()})
        elif eqx.is_array_like(value) or isinstance(value, list | tuple):
            out[f.name] = tuple(np.shape(value))
    return out


def as_arrays(params):
    """`params` with every numeric leaf (and list/tuple field) as a float64 array.

    Lists become arrays here so that `StringParams(E=[1e7, 2e7])` is a batch of two,
    like `StringParams(E=jnp.array([1e7, 2e7]))`.
    """
    def convert(x):
        if isinstance(x, list | tuple):
            return jnp.asarray(x, dtype=float)
        return x

    params = jax.tree.map(convert, params, is_leaf=lambda x: isinstance(x, list | tuple))
    return jax.tree.map(float_array, params)


def float_array(x):
    """`x` as a float64 array: a NumPy array for a Python or NumPy number (no device
    transfer per field and call: the jitted solve takes NumPy arguments as they are),
    a JAX array for a JAX array or tracer."""
    if isinstance(x, jax.Array):
        return jnp.asarray(x, dtype=float)
    return np.asarray(x, dtype=np.float64)


def floats_as_arrays(tree):
    """`tree` with every Python float leaf as a float64 array (other leaves kept).

    Under `eqx.filter_jit` a Python float is static (one compile per value) and an
    array is traced, so a sweep over values reuses one compiled solve.
    """
    return jax.tree.map(lambda x: float_array(x) if type(x) is float else x, tree)


def batch_shape(params) -> tuple[int, ...]:
    """The common broadcast shape of the fields of `params` (`()`: one set).

    **Raises:** `ValueError` naming the fields whose shapes do not broadcast.
    """
    shapes = _field_shapes(params)
    try:
        return tuple(np.broadcast_shapes(*shapes.values())) if shapes else ()
    except ValueError:
        listed = ", ".join(f"{k}: {s}" for k, s in shapes.items() if s != ())
        raise ValueError(
            f"the fields of {type(params).__name__} must be scalars or arrays of one "
            f"common (broadcastable) batch shape; got {listed}. Give every batched "
            "field the same length (or use jnp.meshgrid for a grid)."
        ) from None


def map_over_batch(fn, params, *args):
    """Apply `fn(params, *args)` to every parameter set of a batched `params`.

    **Arguments:**

    - `fn`: a jittable function of one (unbatched) parameter set.
    - `params`: a parameter Module, possibly batched (see the module docstring).
    - `args`: shared by every member.

    **Returns:** `fn`'s output with the batch shape prepended to every array.
    """
    shape = batch_shape(params)
    if shape == ():
        return fn(params, *args)
    size = int(np.prod(shape))
    flat = jax.tree.map(lambda v: jnp.broadcast_to(v, shape).reshape(size), params)
    out = jax.vmap(lambda q: fn(q, *args))(flat)
    return jax.tree.map(lambda v: v.reshape(shape + v.shape[1:]), out)
