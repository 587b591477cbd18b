"""`sweep_grid`: large parameter grids of the string model [P14] (through `run_grid`).

The string model's grid as it was before the model-agnostic `tendax.grid.run_grid`:
the same arguments and outputs, now streamed to a zarr store (`docs/grid.md`) and,
with `executor=`, run on a dask cluster. See `docs/string.md` for the model and the
stroboscopic Poincaré section, and `docs/performance.md` for why chunks group
trajectories of similar cost.
"""

from __future__ import annotations

import dataclasses
import os

from ..string import StringParams
from ._result import GridResult
from ._run import run_grid
from ._spec import STAT_NAMES, string_model

PARAM_FIELDS = tuple(f.name for f in dataclasses.fields(StringParams))
AXIS_NAMES = ("freq",) + PARAM_FIELDS
__all__ = ["STAT_NAMES", "sweep_grid"]


def sweep_grid(
    params: StringParams | None,
    axes: dict,
    *,
    n_periods: int = 8,
    n_transient: int = 10,
    samples_per_period: int = 8,
    chunk_size: int = 1024,
    out: str | os.PathLike | None = "grid.zarr",
    resume: bool = True,
    executor=None,
    devices=None,
    progress: bool = True,
    sort: bool = True,
    max_chunks: int | None = None,
    y0=None,
    forcing: str = "additive",
    solver: str = "rodas5p",
    rtol: float = 1e-6,
    atol: float = 1e-9,
    max_steps: int = 200_000,
) -> GridResult:
    """Run the string model [P14, eq. 17] on a large grid of parameters, in chunks.

    The grid is the outer product of the named 1-D `axes` (`"freq"` plus any
    `StringParams` fields), flattened in C order; the other fields come from
    `params`. Each trajectory starts from `y0` at `t = 0`, runs `n_transient`
    forcing periods and then `n_periods` more, sampled `samples_per_period` times a
    period; it is stored as its stroboscopic Poincaré points `t_k = (n_transient +
    k)/f` (`docs/string.md#poincare-sections`) and the max/min/mean of `X1`, `X2` over
    those samples, so memory and store size do not grow with the simulated time.

    This is `tendax.grid.run_grid(tendax.grid.string_model(params, ...), axes, ...)`:
    trajectories run `chunk_size` at a time as one jitted, vmapped solve, sorted by
    an expected cost (`t1 alpha / beta^0.3`) so that a chunk holds members of similar
    cost (under `vmap` each chunk pays for its slowest member); each chunk writes its
    own region of the zarr store `out`, and rerunning the same call resumes. With
    `executor=dask.distributed.Client(...)` every chunk is a task on a worker
    (`docs/grid.md`). Read a store with `GridResult.load(path)` or
    `tendax.grid.open(path)` (an `xarray.Dataset`).

    **Arguments:**

    - `params`: base `StringParams` with scalar fields (None: [P14, Table 1]).
    - `axes`: dict of axis name -> 1-D values, e.g. `{"freq": f, "E": E, "eta": eta}`;
      must contain `"freq"` (Hz).
    - `n_periods`, `n_transient`, `samples_per_period`: as `tendax.string.sweep`.
    - `chunk_size`: trajectories per solve; bounds memory (fixed for a store).
    - `out`: the zarr store directory, or None for an in-memory store.
    - `resume`: continue the store at `out` (False: replace it).
    - `executor`: None (this process) or a `dask.distributed.Client`.
    - `devices`: None or one JAX device (the multi-device `NamedSharding` path was
      removed: slower than one device on every measured chunked workload; spread
      chunks over workers with `executor`).
    - `progress`: show a progress bar (members, members/s, ETA) on stderr.
    - `sort`: group members of similar expected cost into chunks.
    - `max_chunks`: stop after this many chunks (the store can be resumed later).
    - `y0`, `forcing`, `solver` (by name), `rtol`, `atol`, `max_steps`: as
      `tendax.string.simulate` (looser default tolerances, for throughput).

    **Returns:** a `GridResult` (flat grid order; `.reshape(x)` for the grid,
    `.to_xarray()` for a Dataset); outputs `poincare` `(n, n_periods, 4)`, `x1_max`,
    `x1_min`, `x1_mean`, `x2_max`, `x2_min`, `x2_mean` (m), `num_steps`, `result` (0
    success, 1 out of steps, 2 another failure, -1 not run), `done`, `chunk`.

    **Raises:** `ValueError` for bad axes, counts or parameters, a grid too large
    for the memory or disk, an unwritable `out`, or a store at `out` that is
    foreign, damaged or holds a different grid or settings (pass `resume=False` or
    another `out`). Failed solves do not raise: they warn and are marked in
    `.result` (raise `max_steps`). `GridInterrupted` on SIGINT/SIGTERM.
    """
    if devices is not None and len(list(devices)) > 1:
        raise ValueError(
            "sweep_grid no longer splits a chunk over several devices (slower than one "
            "device in every measured chunked run, docs/grid.md#devices); run chunks on "
            "several workers with executor=dask.distributed.Client(...) instead."
        )
    model = string_model(params, n_periods=n_periods, n_transient=n_transient,
                         samples_per_period=samples_per_period, forcing=forcing, y0=y0,
                         solver=solver, rtol=rtol, atol=atol, max_steps=max_steps)
    return run_grid(model, axes, chunk_size=chunk_size, out=out, resume=resume,
                    executor=executor, progress=progress, sort=sort, max_chunks=max_chunks)
