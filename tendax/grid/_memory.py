"""Ahead-of-time compilation of one grid chunk, to size `chunk_size` by memory."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .._internal._validate import check_count
from ._run import chunk_solve
from ._spec import GridModel, param_axes, string_model


def compile_chunk(chunk_size: int, model: GridModel | None = None, *, devices=None,
                  **string_settings) -> jax.stages.Compiled:
    """Compile the chunk solve that `run_grid` (and `sweep_grid`) runs, without running it.

    The program is the one a grid of the same model and settings runs, whatever its
    axes (the same cached function): `chunk_size` members. Its `.memory_analysis()` gives the
    memory of one chunk (e.g. `temp_size_in_bytes`), which bounds `chunk_size`; its
    `.cost_analysis()` the FLOP estimate.

    **Arguments:**

    - `chunk_size`: members per chunk.
    - `model`: a `GridModel`; None: `string_model(**string_settings)` (the settings
      of `sweep_grid`: `n_periods`, `n_transient`, `samples_per_period`, `forcing`,
      `solver`, `rtol`, `atol`, `max_steps`).
    - `devices`: None or one device (kept for compatibility: no multi-device chunks).

    **Returns:** the `jax.stages.Compiled` chunk solve; it takes the base params and
    a dict `{name: (chunk,) array}` of every float field (dotted names) and model
    argument, and returns `{output: (chunk, ...)}`.

    **Raises:** `ValueError` for bad counts or settings, or several devices.
    """
    if devices is not None and len(list(devices)) != 1:
        raise ValueError("compile_chunk compiles for one device; spread chunks over "
                         "dask workers instead (docs/grid.md).")
    cs = check_count("chunk_size", chunk_size, 1)
    model = string_model(**string_settings) if model is None else model
    names = tuple(model.args) + param_axes(model.params)
    values = {a: jax.ShapeDtypeStruct((cs,), jnp.float64) for a in names}
    return chunk_solve(model).lower(model.params, values).compile()
