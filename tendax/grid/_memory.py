"""Ahead-of-time compilation of one `sweep_grid` chunk, to size `chunk_size` by memory."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from .._internal._validate import check_choice
from ..solvers import make_solver
from ..string._model import FORCINGS
from ..string._params import StringParams
from ._string_grid import PARAM_FIELDS, _check_count, _chunk_runner


def compile_chunk(chunk_size: int, *, devices=None, n_periods: int = 8,
                  n_transient: int = 10, samples_per_period: int = 8,
                  forcing: str = "additive", solver=None, rtol: float = 1e-6,
                  atol: float = 1e-9, max_steps: int = 200_000) -> jax.stages.Compiled:
    """Compile the chunk solve that `sweep_grid` runs, without running it.

    The program is the one `sweep_grid` runs for the same settings (the same cached
    compiled function): `chunk_size` members (rounded up to a multiple of the device
    count, as `sweep_grid` does) split over a 1-D mesh of `devices`. Its
    `.memory_analysis()` gives the device memory of one chunk (e.g.
    `temp_size_in_bytes`), which bounds `chunk_size`; its `.cost_analysis()` the
    FLOP estimate.

    **Arguments:**

    - `chunk_size`: members per chunk.
    - `devices`: JAX devices to shard over (default `jax.devices()`).
    - `n_periods`, `n_transient`, `samples_per_period`, `forcing`, `solver`, `rtol`,
      `atol`, `max_steps`: as `sweep_grid`.

    **Returns:** the `jax.stages.Compiled` chunk solve; it takes a batched
    `StringParams`, the frequencies `(chunk,)` and the initial state `(4,)`.

    **Raises:** `ValueError` for bad counts, an unknown forcing or solver, or an
    empty device list.
    """
    check_choice("forcing", forcing, FORCINGS)
    chunk_size = _check_count("chunk_size", chunk_size, 1)
    devices = list(jax.devices() if devices is None else devices)
    if not devices:
        raise ValueError("devices must list at least one JAX device (or be None).")
    mesh = Mesh(np.asarray(devices), ("batch",))
    cs = -(-chunk_size // len(devices)) * len(devices)
    run = _chunk_runner(
        mesh, n_transient=_check_count("n_transient", n_transient, 0),
        n_periods=_check_count("n_periods", n_periods, 1),
        spp=_check_count("samples_per_period", samples_per_period, 1), forcing=forcing,
        solver=make_solver(solver), rtol=rtol, atol=atol, max_steps=max_steps,
    )
    batch = NamedSharding(mesh, P("batch"))
    # Abstract arguments: only shapes, dtypes and shardings matter for compilation.
    member = jax.ShapeDtypeStruct((cs,), jnp.float64, sharding=batch)
    params = StringParams(**{k: member for k in PARAM_FIELDS})
    y0 = jax.ShapeDtypeStruct((4,), jnp.float64)
    return run.lower(params, member, y0).compile()
