"""Large parameter grids of the string model [P14]: chunked, resumable, sharded.

`sweep_grid` flattens the outer product of named 1-D axes (forcing frequency and any
`StringParams` field) into trajectories, runs them chunk by chunk as one jitted,
vmapped solve of [P14, eq. 17] per chunk, spreads every chunk's batch axis over all
JAX devices and saves the results to an `.npz` file after every chunk, so a run that
stops can be resumed. See `docs/string.md` for the model and the
stroboscopic Poincaré section, and `docs/performance.md` for why chunks
group trajectories of similar cost.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from .._internal._errors import CODE_SUCCESS, result_code
from .._internal._validate import check_choice, check_count, check_positive
from ..solvers import make_solver
from ..string._model import FORCINGS, StringParams
from ..string._solve import default_y0, solve

PARAM_FIELDS = tuple(f.name for f in dataclasses.fields(StringParams))
AXIS_NAMES = ("freq",) + PARAM_FIELDS
STAT_NAMES = ("x1_max", "x1_min", "x1_mean", "x2_max", "x2_min", "x2_mean")
_FORMAT = 1
# The stored `result` codes are those of `result_code` (0 success, 1 out of steps,
# 2 another failure), -1 for not run: fixed by tendax, whatever diffrax numbers its
# results (format 1 files stored diffrax's own code, equal for 0 and 1).
_SUCCESS = CODE_SUCCESS


class GridResult(eqx.Module):
    """Results of `sweep_grid`, one entry per trajectory in flat grid order.

    Trajectory `i` sits at grid index `np.unravel_index(i, shape)` (C order over the
    axes in the order given); `reshape(x)` turns a per-trajectory array into the grid.
    Entries not run yet (`done` False) are NaN, with `result = -1`.
    """

    axes: dict
    """Axis name -> its 1-D values, in grid order (`"freq"` in Hz, fields in SI)."""
    params: StringParams
    """The base parameters; the fields named in `axes` are replaced by the grid."""
    poincare: np.ndarray
    """State `(X1, X2, X1', X2')` at `t_k = (n_transient + k)/f`: `(n, n_periods, 4)`."""
    x1_max: np.ndarray
    """Max of `X1` (m) over the samples of the last `n_periods` periods, `(n,)`."""
    x1_min: np.ndarray
    """Min of `X1` (m) over the same samples, `(n,)`."""
    x1_mean: np.ndarray
    """Mean of `X1` (m) over the same samples (a period average), `(n,)`."""
    x2_max: np.ndarray
    """Max of `X2` (m), `(n,)`."""
    x2_min: np.ndarray
    """Min of `X2` (m), `(n,)`."""
    x2_mean: np.ndarray
    """Mean of `X2` (m), `(n,)`."""
    num_steps: np.ndarray
    """Solver steps of each trajectory, `(n,)` (0 if not run)."""
    result: np.ndarray
    """Result code, `(n,)`: 0 success, 1 out of steps (raise `max_steps`), 2 (or more,
    in older files) another solver failure, -1 not run."""
    chunk: np.ndarray
    """Index of the chunk that ran each trajectory, `(n,)` (-1 if not run)."""
    done: np.ndarray
    """Whether each trajectory has been run, `(n,)` bool."""
    meta: dict
    """The grid definition and solver settings (checked on resume)."""

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape, one entry per axis."""
        return tuple(len(v) for v in self.axes.values())

    def reshape(self, x):
        """Reshape a per-trajectory array `(n, ...)` to the grid `(*shape, ...)`."""
        x = np.asarray(x)
        return x.reshape(self.shape + x.shape[1:])

    def point(self, name: str) -> np.ndarray:
        """The value of axis `name` for every trajectory, `(n,)`."""
        return _flat_axes(self.axes)[name]

    @classmethod
    def load(cls, path) -> GridResult:
        """Read a `sweep_grid` output file (see `sweep_grid` for the array names)."""
        with np.load(path, allow_pickle=False) as f:
            meta = json.loads(str(f["meta"]))
            axes = {name: np.asarray(f[f"axis_{name}"]) for name in meta["axes"]}
            data = {k: np.asarray(f[k]) for k in _RESULT_NAMES}
        return cls(axes=axes, params=StringParams(**meta["params"]), meta=meta, **data)


_RESULT_NAMES = ("poincare",) + STAT_NAMES + ("num_steps", "result", "chunk", "done")


def _flat_axes(axes: dict) -> dict:
    grids = np.meshgrid(*axes.values(), indexing="ij")
    return {name: g.ravel() for name, g in zip(axes, grids, strict=True)}


def _check_axes(axes) -> dict:
    if not isinstance(axes, dict) or not axes:
        raise ValueError(
            f"axes must be a non-empty dict of named 1-D arrays, e.g. "
            f"{{'freq': freqs, 'E': Es}}; got {type(axes).__name__}."
        )
    if "freq" not in axes:
        raise ValueError("axes must contain 'freq' (forcing frequencies, Hz).")
    out = {}
    for name, values in axes.items():
        if name not in AXIS_NAMES:
            raise ValueError(f"unknown grid axis {name!r}; choose from {AXIS_NAMES}.")
        v = np.asarray(values, dtype=np.float64)
        if v.ndim == 0:
            v = v[None]
        if v.ndim != 1 or v.size == 0:
            raise ValueError(f"axis {name!r} must be a non-empty 1-D array, got {v.shape}.")
        out[name] = v
    check_positive("axes['freq']", out["freq"], unit="Hz")
    return out


_check_count = check_count  # the grid's name for it (grid/_memory.py imports it)


def _meta(axes, params, *, n_periods, n_transient, spp, forcing, y0, solver, rtol, atol,
          max_steps) -> dict:
    return {
        "format": _FORMAT,
        "axes": list(axes),
        "params": {k: float(getattr(params, k)) for k in PARAM_FIELDS},
        "n_periods": n_periods,
        "n_transient": n_transient,
        "samples_per_period": spp,
        "forcing": forcing,
        "y0": [float(v) for v in np.asarray(y0)],
        "solver": type(solver).__name__,
        "rtol": float(rtol),
        "atol": float(atol),
        "max_steps": int(max_steps),
    }


def _solve_one(p, f, y0, *, n_transient, n_periods, spp, forcing, solver, rtol, atol,
               max_steps):
    """Integrate one member and reduce it to Poincaré points and summary statistics."""
    # Save only the last n_periods periods (spp samples each): the output of a chunk
    # is O(chunk * n_periods * spp), whatever the transient length.
    ts = (n_transient + jnp.arange(n_periods * spp, dtype=float) / spp) / f
    sol = solve(p, f, ts[-1], ts, y0, forcing=forcing, solver=solver, rtol=rtol,
                 atol=atol, max_steps=max_steps, throw=False)
    code = result_code(sol.result)
    # A failed solve leaves inf in the unsaved samples: report NaN instead.
    ys = jnp.where(code == _SUCCESS, sol.ys, jnp.nan)
    x1, x2 = ys[:, 0], ys[:, 1]
    return {
        "poincare": ys[::spp],
        "x1_max": x1.max(), "x1_min": x1.min(), "x1_mean": x1.mean(),
        "x2_max": x2.max(), "x2_min": x2.min(), "x2_mean": x2.mean(),
        "num_steps": sol.num_steps, "result": code,
    }


@functools.lru_cache(maxsize=16)
def _chunk_runner(mesh, **settings):
    """One compiled chunk solve: vmap over the members, batch axis split over `mesh`."""
    one = functools.partial(_solve_one, **settings)
    batch, replicated = NamedSharding(mesh, P("batch")), NamedSharding(mesh, P())
    # Sharding annotations on the vmapped solve (GSPMD), not shard_map: lineax's
    # linear solves inside diffrax's Newton iterations reject shard_map's manual
    # shardings (patrick-kidger/lineax#185). XLA splits every batched op; the
    # loop-exit test becomes an all-reduce, so the devices step together.
    return jax.jit(jax.vmap(one, in_axes=(0, 0, None)),
                   in_shardings=(batch, batch, replicated), out_shardings=batch)


def _expected_cost(flat: dict, params: StringParams, t1) -> np.ndarray:
    """Proxy for the step count of each member, used to group similar members.

    Empirical, from step counts of the string model at rtol 1e-6 (Kvaerno5, PI
    control): steps grow about linearly with the simulated time `t1` and with the
    tension coefficient `alpha ~ E`, and fall weakly with the damping `beta ~ eta`
    (x4 in eta: x0.4-0.9 steps), the coefficients of docs/string.md#derived-coefficients.
    """
    fields = {k: flat.get(k, getattr(params, k)) for k in PARAM_FIELDS}
    p = StringParams(**fields)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(t1 * np.asarray(p.alpha) * np.asarray(p.beta) ** -0.3)


def _write_atomic(path, arrays: dict) -> None:
    tmp = f"{path}.tmp-{os.getpid()}"
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    os.replace(tmp, path)


def _to_host(tree):
    if jax.process_count() == 1:
        return jax.device_get(tree)
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(tree, tiled=True)


def sweep_grid(
    params: StringParams | None,
    axes: dict,
    *,
    n_periods: int = 8,
    n_transient: int = 10,
    samples_per_period: int = 8,
    chunk_size: int = 1024,
    out: str | os.PathLike | None = "grid.npz",
    resume: bool = True,
    devices=None,
    progress: bool = True,
    sort: bool = True,
    max_chunks: int | None = None,
    y0=None,
    forcing: str = "additive",
    solver=None,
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
    those samples, so memory and file size do not grow with the simulated time.

    Trajectories run `chunk_size` at a time as one jitted, vmapped solve (compiled
    once: the last chunk is padded). Under `vmap` adaptive solves run in lock-step,
    each chunk paying for its slowest member, so with `sort=True` members are first
    ordered by an expected cost (`t1 alpha / beta^0.3`: low frequency, stiff and
    weakly damped tendons last). Every chunk's batch axis is split over `devices`
    by a `NamedSharding` on a 1-D `Mesh` (`chunk_size` is rounded up to a multiple
    of the device count); each device integrates its share of the members, all in
    step (the loop exit is a cross-device reduction, so give each device a few
    hundred members to amortise it). After each chunk the whole result is written
    to `out` (temporary file + rename, so an interrupted run never leaves a torn
    file); rerunning the same call resumes from the `done` mask in the file.

    Several hosts: run the same script on every host, calling
    `jax.distributed.initialize()` first (coordinator address, process count and
    id from its arguments or the cluster environment, e.g. SLURM; on CPU hosts also
    `jax.config.update("jax_cpu_collectives_implementation", "gloo")`).
    `jax.devices()` then lists the devices of all hosts, the mesh spans them, each
    process feeds only its own shards, the results are all-gathered after each
    chunk and process 0 alone reads and writes `out` (its `done` mask is broadcast
    to the others; the other processes return only the members run in this call):

        import jax, numpy as np, tendax
        jax.distributed.initialize()  # multi-host only; before any other jax call
        res = tendax.sweep_grid(None, {"freq": np.linspace(0.5, 4, 50),
                                       "E": np.linspace(10e6, 30e6, 20),
                                       "eta": np.linspace(1e8, 4e8, 10)},
                                out="grid.npz", chunk_size=4096)

    Output file arrays: `meta` (JSON of the grid definition and solver settings),
    `axis_<name>` (the values of each axis), `poincare` `(n, n_periods, 4)`,
    `x1_max`, `x1_min`, `x1_mean`, `x2_max`, `x2_min`, `x2_mean` (m), `num_steps`,
    `result` (0 = success, 1 = out of steps, 2 = another solver failure, -1 = not
    run; see `GridResult.result`), `chunk` and `done`, all `(n,)`
    in flat grid order. Read it with `GridResult.load(path)`.

    **Arguments:**

    - `params`: base `StringParams` with scalar fields (None: [P14, Table 1]).
    - `axes`: dict of axis name -> 1-D values, e.g. `{"freq": f, "E": E, "eta": eta}`;
      must contain `"freq"` (Hz).
    - `n_periods`, `n_transient`, `samples_per_period`: as `tendax.string.sweep`.
    - `chunk_size`: trajectories per solve; bounds device memory.
    - `out`: output `.npz` path, or None to keep the results in memory only.
    - `resume`: continue from `out` if it exists (False: start again, overwrite it).
    - `devices`: JAX devices to shard over (default `jax.devices()`).
    - `progress`: show a tqdm progress bar (trajectories) on stderr.
    - `sort`: group members of similar expected cost into chunks.
    - `max_chunks`: stop after this many chunks (the file can be resumed later).
    - `y0`, `forcing`, `solver`, `rtol`, `atol`, `max_steps`: as
      `tendax.string.simulate` (looser default tolerances, for throughput).

    **Returns:** a `GridResult` (flat grid order; `.reshape(x)` for the grid).

    **Raises:** `ValueError` for bad axes, counts or parameters, or when `out` holds a
    different grid or solver settings (pass `resume=False` or another `out`). Failed
    solves do not raise: they warn and are marked in `.result` (raise `max_steps`).
    """
    from tqdm import tqdm

    check_choice("forcing", forcing, FORCINGS)
    params = StringParams() if params is None else params
    if any(np.ndim(getattr(params, k)) != 0 for k in PARAM_FIELDS):
        raise ValueError("params must have scalar fields; put varying fields in axes.")
    axes = _check_axes(axes)
    n_periods = _check_count("n_periods", n_periods, 1)
    n_transient = _check_count("n_transient", n_transient, 0)
    spp = _check_count("samples_per_period", samples_per_period, 1)
    if n_transient == 0 and n_periods * spp == 1:
        raise ValueError("with n_transient = 0 keep n_periods * samples_per_period >= 2.")
    chunk_size = _check_count("chunk_size", chunk_size, 1)
    if max_chunks is not None:
        max_chunks = _check_count("max_chunks", max_chunks, 0)
    flat = _flat_axes(axes)
    full = {k: flat.get(k, np.full(flat["freq"].shape, float(getattr(params, k))))
            for k in PARAM_FIELDS}
    StringParams(**full).check()
    solver = make_solver(solver)
    y0 = np.asarray(default_y0(forcing) if y0 is None else y0, dtype=np.float64)
    if y0.shape != (4,):
        raise ValueError(f"y0 must have shape (4,), got {y0.shape}.")
    meta = _meta(axes, params, n_periods=n_periods, n_transient=n_transient, spp=spp,
                 forcing=forcing, y0=y0, solver=solver, rtol=rtol, atol=atol,
                 max_steps=max_steps)

    n = flat["freq"].size
    main = jax.process_index() == 0
    if out is not None and main:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    res = _empty_results(n, n_periods)
    if out is not None and resume and main and os.path.exists(out):
        res = _load_matching(out, axes, meta)
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        done = multihost_utils.broadcast_one_to_all(res["done"].astype(np.int32))
        res["done"] = np.asarray(done).astype(bool)

    devices = list(jax.devices() if devices is None else devices)
    if not devices:
        raise ValueError("devices must list at least one JAX device (or be None).")
    mesh = Mesh(np.asarray(devices), ("batch",))
    nd = len(devices)
    cs = -(-min(chunk_size, n) // nd) * nd
    run = _chunk_runner(mesh, n_transient=n_transient, n_periods=n_periods, spp=spp,
                        forcing=forcing, solver=solver, rtol=rtol, atol=atol,
                        max_steps=max_steps)
    sharding = NamedSharding(mesh, P("batch"))
    y0_dev = _global(y0, NamedSharding(mesh, P()))

    t1 = (n_transient + n_periods) / flat["freq"]
    order = np.argsort(_expected_cost(flat, params, t1), kind="stable") if sort else \
        np.arange(n)
    todo = order[~res["done"][order]]
    next_chunk = int(res["chunk"].max()) + 1
    n_chunks = -(-todo.size // cs)
    if max_chunks is not None:
        n_chunks = min(n_chunks, max_chunks)
    ran = np.zeros(n, dtype=bool)
    bar = tqdm(total=n, initial=int(res["done"].sum()), unit="traj", disable=not progress,
               desc="sweep_grid")
    try:
        for c in range(n_chunks):
            idx = todo[c * cs : (c + 1) * cs]
            # Pad with copies of the last member: same cost, results dropped.
            padded = np.concatenate([idx, np.full(cs - idx.size, idx[-1])])
            p = StringParams(**{k: _global(full[k][padded], sharding) for k in full})
            got = _to_host(run(p, _global(flat["freq"][padded], sharding), y0_dev))
            m = idx.size
            for k in ("poincare",) + STAT_NAMES + ("num_steps", "result"):
                res[k][idx] = np.asarray(got[k])[:m]
            res["chunk"][idx] = next_chunk + c
            res["done"][idx] = ran[idx] = True
            if out is not None and main:
                _write_atomic(out, _file_arrays(axes, meta, res))
            bar.update(m)
            bar.set_postfix(chunk_steps=int(np.max(got["num_steps"])))
    finally:
        bar.close()
    if not main:  # only process 0 holds the members of earlier calls
        res["done"] = ran
    if out is not None and main and n_chunks == 0 and not os.path.exists(out):
        _write_atomic(out, _file_arrays(axes, meta, res))
    failed = int(np.sum(res["done"] & (res["result"] != _SUCCESS)))
    if failed:
        warnings.warn(
            f"sweep_grid: {failed} of {n} trajectories failed (see .result; NaN "
            f"results). Raise max_steps (now {max_steps}) or loosen rtol/atol.",
            RuntimeWarning, stacklevel=2,
        )
    return GridResult(axes=axes, params=params, meta=meta, **res)


def _global(host: np.ndarray, sharding: NamedSharding):
    # Each process builds only its addressable shards (all processes hold the grid).
    return jax.make_array_from_callback(host.shape, sharding, lambda i: host[i])


def _empty_results(n: int, n_periods: int) -> dict:
    nan = np.full(n, np.nan)
    res = {"poincare": np.full((n, n_periods, 4), np.nan)}
    res.update({k: nan.copy() for k in STAT_NAMES})
    res["num_steps"] = np.zeros(n, dtype=np.int64)
    res["result"] = np.full(n, -1, dtype=np.int64)
    res["chunk"] = np.full(n, -1, dtype=np.int64)
    res["done"] = np.zeros(n, dtype=bool)
    return res


def _file_arrays(axes: dict, meta: dict, res: dict) -> dict:
    arrays = {"meta": np.asarray(json.dumps(meta))}
    arrays.update({f"axis_{k}": v for k, v in axes.items()})
    arrays.update(res)
    return arrays


def _load_matching(path, axes: dict, meta: dict) -> dict:
    """Read the results in `path`, checking it holds the same grid and settings."""
    try:
        old = GridResult.load(path)
    except (KeyError, ValueError, OSError) as err:
        raise ValueError(
            f"{os.fspath(path)!r} is not a readable sweep_grid file ({err}). Pass "
            "resume=False (CLI: --restart) to overwrite it, or choose another out."
        ) from err
    diff = [k for k in meta if old.meta.get(k) != meta[k]]
    if list(old.axes) == list(axes):
        diff += [f"axis {k!r} values" for k in axes if not np.array_equal(old.axes[k],
                                                                         axes[k])]
    if diff:
        raise ValueError(
            f"{os.fspath(path)!r} holds a different grid or solver settings (differs in: "
            f"{', '.join(diff)}). Pass resume=False (CLI: --restart) to overwrite it, or "
            "choose another out."
        )
    return {k: np.array(getattr(old, k)) for k in _RESULT_NAMES}
