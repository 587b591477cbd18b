"""`run_grid`: a model's grid, chunk by chunk, in this process or on a dask cluster.

Every chunk is one jitted, vmapped core solve of `chunk_size` members (compiled once
per process: the last chunk is padded with copies of its last member), followed by
a write of its own region of the zarr store (`_store.py`): its outputs, then its
`done` entries. The in-process executor runs the chunks in a loop; a
`dask.distributed.Client` runs each chunk as a task on a worker, which compiles the
same solve once and writes its region itself, so the chunks are independent (no
lock-step across devices) and a chunk whose worker dies is rerun elsewhere by dask.
"""

from __future__ import annotations

import functools
import math
import os
import pathlib
import shutil
import signal
import sys
import threading
import time
import warnings

import numpy as np

from .._internal._progress import progress_bar
from .._internal._validate import check_count
from . import _store
from ._result import GridResult
from ._spec import GridModel, check_axes, get_field, param_axes, params_record, split_static

_COST_BLOCK = 1 << 20


class GridInterrupted(KeyboardInterrupt):
    """A grid stopped by SIGINT/SIGTERM; the message says how to resume."""


def definition(model: GridModel, axes: dict, chunk_size: int, sort: bool) -> dict:
    """The grid definition stored in (and checked against) the store's attributes."""
    return _store.canonical({
        "format": _store.FORMAT,
        "model": model.name,
        "member": f"{model.member.__module__}.{model.member.__qualname__}",
        "settings": model.settings,
        "axes": {k: [float(x) for x in v] for k, v in axes.items()},
        "units": {k: model.unit(k) for k in axes},
        "params": params_record(model.params),
        "chunk_size": chunk_size,
        "sort": bool(sort),
        "outputs": {o.name: list(o.shape) for o in model.outputs},
        "output_info": {o.name: {"units": o.unit, "description": o.description,
                                 "dims": list(o.dims), "coords": dict(o.coords),
                                 "coord_units": dict(o.coord_units)}
                        for o in model.outputs},
    })


def axis_values(axes: dict, flat_index: np.ndarray) -> dict:
    """The axis values `{name: (m,)}` of the members at flat (C-order) grid indices."""
    shape = tuple(len(v) for v in axes.values())
    sub = np.unravel_index(flat_index, shape)
    return {k: np.asarray(v)[i] for (k, v), i in zip(axes.items(), sub, strict=True)}


def member_values(model: GridModel, axes: dict, flat_index: np.ndarray) -> dict:
    """Every parameter field and model argument of the members at `flat_index`: the
    axis values, the base value (or argument default) elsewhere. All fields are
    always batched so that one compiled solve serves any choice of axes."""
    m = flat_index.size
    values = {k: np.full(m, float(get_field(model.params, k))) for k in
              param_axes(model.params)}
    values.update({k: np.full(m, float(d)) for k, (_, d) in model.args.items()})
    values.update(axis_values(axes, flat_index))
    return values


def run_order(model: GridModel, axes: dict, sort: bool) -> np.ndarray:
    """Flat grid indices in run order: sorted by the model's expected cost."""
    n = math.prod(len(v) for v in axes.values())
    if not sort or model.cost is None:
        return np.arange(n, dtype=np.int64)
    cost = np.empty(n)
    for a in range(0, n, _COST_BLOCK):  # blockwise: no (n,) array per axis
        idx = np.arange(a, min(a + _COST_BLOCK, n))
        cost[a : a + idx.size] = model.cost(model.params, axis_values(axes, idx), idx.size,
                                            model.settings)
    return np.argsort(cost, kind="stable").astype(np.int64)


@functools.lru_cache(maxsize=16)
def _compiled(member, settings: tuple, arg_defaults: tuple):
    import jax

    kw = dict(settings)

    def one(base, values):
        fields, args = split_static(values, arg_defaults)
        from ._spec import set_fields

        return member(set_fields(base, fields), args, **kw)

    return jax.jit(jax.vmap(one, in_axes=(None, 0)))


def chunk_solve(model: GridModel):
    """The compiled (on first call) chunk solve of `model`: `(base_params, values)`
    with `values` `{axis: (chunk,)}` -> `{output: (chunk, ...)}`."""
    settings = tuple(sorted(model.settings.items()))
    defaults = tuple((k, d) for k, (_, d) in model.args.items())
    return _compiled(model.member, settings, defaults)


def run_chunk(target, model: GridModel, axes: dict, chunk_size: int, k: int) -> dict:
    """Run chunk `k` and write its region of the store `target` (a path or zarr group).

    The unit of work of both executors (a dask task on a worker). Rerunning a chunk
    rewrites the same values, so a chunk interrupted anywhere is simply rerun. A chunk
    already marked done (by another driver writing the same store) is skipped.

    **Returns:** `{"chunk", "members", "max_steps", "failed", "seconds", "skipped"}`.
    """
    import jax

    t0 = time.perf_counter()
    g = _open_for_write(target)
    n = g["order"].shape[0]
    a, b = k * chunk_size, min((k + 1) * chunk_size, n)
    if np.all(g["done"][a:b]):  # one small read: two drivers of one store share the work
        return {"chunk": k, "members": b - a, "max_steps": 0, "failed": 0,
                "seconds": time.perf_counter() - t0, "skipped": True}
    idx = np.asarray(g["order"][a:b])
    m = idx.size
    padded = np.concatenate([idx, np.full(chunk_size - m, idx[-1])])
    values = member_values(model, axes, padded)
    got = jax.device_get(chunk_solve(model)(model.params, values))
    path = target if isinstance(target, str | os.PathLike) else "<memory>"
    try:
        for o in model.outputs:
            g[o.name][a:b] = np.asarray(got[o.name], dtype=o.dtype)[:m]
        g["done"][a:b] = True  # after the outputs: a kill in between reruns the chunk
    except OSError as err:
        raise _store.disk_error(err, path, f"writing chunk {k}") from err
    res = np.asarray(got["result"])[:m]
    return {"chunk": k, "members": m, "max_steps": int(np.max(got["num_steps"])),
            "failed": int(np.sum(res != 0)), "seconds": time.perf_counter() - t0,
            "skipped": False}


def _open_for_write(target):
    if isinstance(target, str | os.PathLike):
        import zarr

        return zarr.open_group(store=os.fspath(target), mode="r+")
    return target


def run_grid(
    model: GridModel,
    axes: dict,
    *,
    chunk_size: int = 1024,
    out: str | os.PathLike | None = None,
    resume: bool = True,
    executor=None,
    progress: bool = True,
    sort: bool = True,
    max_chunks: int | None = None,
) -> GridResult:
    """Run `model` on the outer product of the named `axes`, chunk by chunk, into zarr.

    The grid is flattened in C order over `axes` (model arguments such as `"freq"`
    and dotted `params` fields); members run `chunk_size` at a time as one jitted,
    vmapped call of the model's `member` function, sorted first by the model's
    expected cost (`sort`), so that members of similar cost share a chunk (under
    `vmap` an adaptive solve runs in lock-step, each chunk paying for its slowest
    member). Each chunk writes its region of the zarr store `out`
    (`docs/grid.md#store-layout`); rerunning the same call resumes from its `done`
    mask. Before the first chunk the store size and the driver memory are estimated
    and a grid that does not fit is refused, and `out` is checked writable.
    SIGINT/SIGTERM stop after the current chunk (twice: abandon it) and raise
    `GridInterrupted` saying how to resume.

    **Arguments:**

    - `model`: a `GridModel` (`string_model`, `tendon_model`, `mtu_model`, ...).
    - `axes`: dict of axis name -> 1-D values.
    - `chunk_size`: members per compiled call (bounds memory; fixed for a store).
    - `out`: the zarr store directory, or None for an in-memory store.
    - `resume`: continue the store at `out` (False: replace a tendax grid store there).
    - `executor`: None (this process) or a `dask.distributed.Client`: each chunk a
      task on a worker, which writes the store itself (`out` must then be a path
      every worker can reach).
    - `progress`: a progress bar on stderr (members, members/s, ETA).
    - `sort`: group members of similar expected cost.
    - `max_chunks`: stop after this many chunks (resume later).

    **Returns:** a `GridResult` reading the store (`.to_xarray()` for a Dataset).

    **Raises:** `ValueError` for bad axes or counts; a grid too large for the memory
    or the disk; an unwritable `out`; a store at `out` that is not a tendax grid
    store, is damaged or holds another grid (nothing there is changed).
    `GridInterrupted` on SIGINT/SIGTERM.
    """
    axes = check_axes(model, axes)
    cs = check_count("chunk_size", chunk_size, 1)
    if max_chunks is not None:
        max_chunks = check_count("max_chunks", max_chunks, 0)
    n = math.prod(len(v) for v in axes.values())
    cs = min(cs, n)
    defn = definition(model, axes, cs, sort)
    est = _store.estimate(model, n, cs, defn)
    _store.check_memory(est, in_process=executor is None)
    if executor is not None and out is None:
        raise ValueError("a dask executor needs out= (a store path the workers can reach).")

    group, path, joined = _prepare_store(model, axes, defn, est, cs, out, resume, sort)
    n_chunks = -(-n // cs)
    done = _store.read_done(group, path or "<memory>")
    chunk_done = np.zeros(n_chunks * cs, dtype=bool)
    chunk_done[:n] = done
    chunk_done[n:] = True
    todo = np.flatnonzero(~chunk_done.reshape(n_chunks, cs).all(axis=1))
    if max_chunks is not None:
        todo = todo[:max_chunks]
    target = os.fspath(path) if path is not None else group
    bar = progress_bar(n, f"{model.name} grid", progress, initial=int(done.sum()),
                       unit="member", smoothing=0.1)
    stop = _Stop()
    failed = 0
    try:
        with stop.installed():
            if executor is None:
                # A driver that lost the creation race runs the chunks from the other
                # end, so that the two meet in the middle (each skips the other's).
                failed = _run_local(target, model, axes, cs, todo[::-1] if joined else todo,
                                    bar, stop, path)
            else:
                failed = _run_dask(executor, target, model, axes, cs, todo, bar, stop, path,
                                   reverse=not joined)
    finally:
        bar.close()
        if path is not None:
            _store.remove_partials(path)
    if failed:
        warnings.warn(
            f"{model.name} grid: {failed} of {n} members failed in this run (see "
            ".result; NaN outputs). Raise max_steps or loosen rtol/atol.",
            RuntimeWarning, stacklevel=2,
        )
    return GridResult(group, path)


def _prepare_store(model, axes, defn, est, cs, out, resume, sort):
    import zarr

    if out is None:
        order = run_order(model, axes, sort)
        return (_store.create(zarr.storage.MemoryStore(), model, axes, defn, order, cs),
                None, False)
    path = pathlib.Path(out)

    def join(tidy=True):
        g = _store.open_checked(path, mode="r", definition=defn)
        _store.check_writable(path)
        if tidy:  # not beside a live writer, whose temporary files these may be
            _store.remove_partials(path)
        done = _store.read_done(g, path)
        _store.check_disk(path, est, fraction=1.0 - done.mean())
        return _store.open_checked(path, mode="r+"), path, not tidy

    if path.exists() and (resume or not _store.is_grid_store(path)):
        return join()
    if path.exists():  # resume=False on a tendax grid store: replace it
        _store.check_writable(path.parent)
        shutil.rmtree(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _store.check_writable(path.parent)
    _store.check_disk(path, est)
    order = run_order(model, axes, sort)
    try:
        return _store.create_on_disk(path, model, axes, defn, order, cs), path, False
    except FileExistsError:
        # Two drivers started at once on a new path: the other created the store first.
        # Chunk writes are independent and atomic, so this one joins it as a resume
        # (the same grid) or is refused by the definition check (another grid): a
        # duplicated job (a retried batch job, two terminals) then shares the work
        # instead of being an error to clean up after.
        return join(tidy=False)


class _Stop:
    """SIGINT/SIGTERM: the first asks to stop after the current chunk, the second
    abandons it (KeyboardInterrupt at the next bytecode)."""

    def __init__(self):
        self.signum = None
        self.count = 0

    def _handle(self, signum, frame):
        self.signum, self.count = signum, self.count + 1
        if self.count >= 2:
            raise KeyboardInterrupt
        print(f"\n{signal.Signals(signum).name}: finishing the current chunk, then "
              "stopping (again to abandon it).", file=sys.stderr, flush=True)

    def installed(self):
        import contextlib

        @contextlib.contextmanager
        def ctx():
            if threading.current_thread() is not threading.main_thread():
                yield
                return
            old = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
            try:
                yield
            finally:
                for s, h in old.items():
                    signal.signal(s, h)

        return ctx()

    def interrupted(self, path, done: int, n: int, abandoned: bool = False):
        name = signal.Signals(self.signum or signal.SIGINT).name
        where = f"saved in {os.fspath(path)!r}" if path is not None else "kept in memory"
        how = ("rerun the same command (same arguments) to resume" if path is not None
               else "pass out= to be able to resume")
        what = "abandoned the current chunk" if abandoned else "stopped after a chunk"
        return GridInterrupted(f"{name}: {what}; {done}/{n} members {where}; {how}.")


def _run_local(target, model, axes, cs, todo, bar, stop, path) -> int:
    failed = 0
    try:
        for k in todo:
            info = run_chunk(target, model, axes, cs, int(k))
            failed += info["failed"]
            bar.update(info["members"])
            bar.set_postfix(chunk_steps=info["max_steps"])
            if stop.count:
                raise stop.interrupted(path, bar.n, bar.total)
    except GridInterrupted:
        raise
    except KeyboardInterrupt:
        raise stop.interrupted(path, bar.n, bar.total, abandoned=True) from None
    return failed


#: Chunks in flight per worker thread on dask: enough that no worker waits for the
#: driver, few enough that the driver holds a handful of futures whatever the grid's size.
IN_FLIGHT_PER_THREAD = 2


def _run_dask(client, target, model, axes, cs, todo, bar, stop, path, reverse=True) -> int:
    """Run the chunks `todo` on a dask client, at most `IN_FLIGHT_PER_THREAD` per worker
    thread at a time, and return the number of failed members.

    Completion is event-driven (`distributed.as_completed`): the driver submits the next
    chunk when one finishes and releases the finished future, so its memory does not
    grow with the number of chunks or the run time (polling `wait` over every pending
    future did: +601 MiB for 1,000 chunks).
    """
    from distributed import as_completed

    threads = sum(client.nthreads().values()) or 1
    window = max(2, IN_FLIGHT_PER_THREAD * threads)
    # Most expensive chunks first (the sorted order's tail) so that a worker does not
    # end the run alone on a costly chunk; the results do not depend on the order. A
    # driver that joined another's new store (`reverse=False`) starts at the other end.
    queue = iter(sorted((int(k) for k in todo), reverse=reverse))
    tag = f"{os.getpid()}-{time.monotonic_ns()}"

    def submit(k):
        return client.submit(run_chunk, target, model, axes, cs, k, pure=False,
                             key=f"tendax-grid-chunk-{k}-{tag}")

    in_flight = {submit(k) for _, k in zip(range(window), queue, strict=False)}
    done_in_order = as_completed(list(in_flight))
    failed = 0
    try:
        for f in done_in_order:
            info = f.result()  # a chunk's exception is raised here
            in_flight.discard(f)
            f.release()
            failed += info["failed"]
            bar.update(info["members"])
            bar.set_postfix(chunk_steps=info["max_steps"])
            if stop.count:
                raise stop.interrupted(path, bar.n, bar.total)
            k = next(queue, None)
            if k is not None:
                nxt = submit(k)
                in_flight.add(nxt)
                done_in_order.add(nxt)
    except GridInterrupted:
        client.cancel(list(in_flight))
        raise
    except KeyboardInterrupt:
        client.cancel(list(in_flight))
        raise stop.interrupted(path, bar.n, bar.total, abandoned=True) from None
    except BaseException:
        client.cancel(list(in_flight))
        raise
    return failed


def local_client(n_workers: int):
    """A `dask.distributed.Client` on a `LocalCluster` of `n_workers` single-threaded
    worker processes (one compiled solve each), which exit with this process, also when
    it is SIGKILLed while they start (`_reaper.py`).

    **Arguments:**

    - `n_workers`: worker processes.

    **Returns:** the `Client`; close it and its `.cluster` when done.

    **Raises:** `ValueError` for a bad count.
    """
    import weakref

    from distributed import Client, LocalCluster

    from ._reaper import disarm, start_reaper

    n_workers = check_count("workers", n_workers, 1)
    # Started first, so that it watches the workers from their first instant: killed
    # with the driver during their start-up, they exit within ~0.1 s instead of after
    # their import of distributed (3-8 s), when distributed's own watch would see it.
    reaper = start_reaper()
    try:
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
    except BaseException:
        disarm(reaper)
        raise
    weakref.finalize(cluster, disarm, reaper)
    return Client(cluster)


__all__ = ["GridInterrupted", "run_grid", "run_chunk", "chunk_solve", "definition",
           "param_axes", "local_client"]
