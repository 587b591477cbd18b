"""Throughput, scaling and memory of `tendax.grid.run_grid`: in-process vs dask workers.

Workloads (both streamed to a zarr store, as a real run):

- string: the [P14] string model on freq x E x eta (2-4 Hz, 10-30 MPa, 1e8-4e8 N s/m^2),
  1 transient + 1 kept period sampled 4 times (t1 = 0.44-0.88 s per member),
  Kvaerno5, rtol 1e-6, atol 1e-9; 10^4 members, chunk 256;
- mtu: the fixed-end contraction [M12 §3.3] on muscle.F_max x tendon.eta_t x
  tendon.E_hat (10 x 10 x 10 = 10^3 members), t1 = 0.3 s, 301 saves, chunk 50;

each run by the in-process executor and by a `LocalCluster` of 1 and of 2 worker
processes with one thread each. Reported: wall time and members/s (warm: every
process compiled the chunk solve in a warm-up grid first), the scaling efficiency
(2-worker rate / (2 x 1-worker rate)), the driver's peak RSS above its level before
the run (sampled every 5 ms), each worker's peak RSS (`ru_maxrss`, its lifetime) and
the store size on disk. Then the driver's memory at 10^4 and 10^5 string members
(the latter stopped after `--max-chunks` chunks): it holds only the run order. First,
the dask driver's peak RSS, and its growth past the start-up, over a whole
10^5-member string grid in 1,000 chunks of 100 on 2 workers (`--dask-n
100000,1000000`: also 10^6 in 10,000 chunks; `--dask-chunks 100,20`: also 5,000
chunks of 20), for the driver as it is (event-driven,
a bounded window of futures) and for the polling driver before 0.4, up to
`--polling-up-to` members (`--dask-memory-only`: that table alone).

The machine is shared (other jobs run beside this one), so the timings are noisy.
Run from the repository root: `python benchmarks/grid_scaling.py [--quick]`.
"""

from __future__ import annotations

import argparse
import os
import tempfile

# One persistent compilation cache for the driver and the workers (they inherit the
# environment): a worker loads the chunk solve the first process compiled instead of
# compiling it again (warm-up time only; the timed runs are warm in every case).
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR",
                      os.path.join(tempfile.gettempdir(), "tendax-grid-scaling-jax-cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "-1")
import resource  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from _common import current_rss_mb, markdown_table, write_results  # noqa: E402

from tendax import grid  # noqa: E402

STRING = dict(n_transient=1, n_periods=1, samples_per_period=4, rtol=1e-6, atol=1e-9)
SHAPES = {1000: (10, 10, 10), 10_000: (25, 20, 20), 100_000: (50, 50, 40),
          1_000_000: (100, 100, 100)}


def string_axes(n):
    nf, ne, nh = SHAPES[n]
    return {"freq": np.linspace(2.0, 4.0, nf), "E": np.linspace(10e6, 30e6, ne),
            "eta": np.linspace(1e8, 4e8, nh)}


def mtu_axes(n):
    k = round(n ** (1 / 3))
    return {"muscle.F_max": np.linspace(20.0, 30.0, k),
            "tendon.eta_t": np.linspace(2.0, 6.0, k),
            "tendon.E_hat": np.linspace(0.8e9, 1.2e9, k)}


class PeakRSS:
    """Peak resident set size (MiB) above the level at entry, sampled in a thread every
    5 ms, and a trace `(seconds, MiB)` every `trace_s` for the growth during the run."""

    def __init__(self, trace_s=0.5):
        self.trace_s = trace_s

    def __enter__(self):
        self.base = self.peak = current_rss_mb()
        self.trace = [(0.0, self.base)]
        self._t0 = time.perf_counter()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()
        return self

    def _sample(self):
        next_trace = self.trace_s
        while not self._stop.wait(0.005):
            rss = current_rss_mb()
            self.peak = max(self.peak, rss)
            t = time.perf_counter() - self._t0
            if t >= next_trace:
                self.trace.append((t, rss))
                next_trace += self.trace_s

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.trace.append((time.perf_counter() - self._t0, current_rss_mb()))
        self.extra = max(self.peak, current_rss_mb()) - self.base

    def growth(self):
        """`(MiB from a quarter of the run to its end, MiB/min over its second half)`:
        past the start-up (compiles, imports), a driver that holds nothing per chunk
        stays flat."""
        t = np.array([x for x, _ in self.trace])
        m = np.array([y for _, y in self.trace])
        end = t[-1]
        quarter = m[np.searchsorted(t, end / 4)]
        half = t >= end / 2
        slope = np.polyfit(t[half], m[half], 1)[0] * 60 if half.sum() >= 3 else float("nan")
        return float(m[-1] - quarter), float(slope)


def _maxrss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def du_mb(path) -> float:
    out = subprocess.run(["du", "-sk", str(path)], capture_output=True, text=True).stdout
    return int(out.split()[0]) / 1024


def clients(workers):
    from distributed import Client, LocalCluster

    for w in workers:
        if w == 0:
            yield 0, None
            continue
        cluster = LocalCluster(n_workers=w, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
        try:
            yield w, client
        finally:
            client.close()
            cluster.close()


def run_one(name, model, axes, chunk, client, workers, tmp, max_chunks=None):
    # Warm-up: a small grid of the same model and chunk size, enough chunks that every
    # worker compiles the chunk solve (the timed run then measures solves and writes).
    warm_axes = {k: v[:2] for k, v in axes.items()}
    first = next(iter(warm_axes))
    warm_axes[first] = np.linspace(axes[first][0], axes[first][-1],
                                   chunk * max(workers, 1) * 2 // 4 + 1)
    t0 = time.perf_counter()
    grid.run_grid(model, warm_axes, chunk_size=chunk, out=os.path.join(tmp, "warm.zarr"),
                  resume=False, executor=client, progress=False)
    warm_s = time.perf_counter() - t0
    out = os.path.join(tmp, f"{name}-{workers}.zarr")
    with PeakRSS() as rss:
        t0 = time.perf_counter()
        res = grid.run_grid(model, axes, chunk_size=chunk, out=out, resume=False,
                            executor=client, progress=False, max_chunks=max_chunks)
        wall = time.perf_counter() - t0
    members = int(res.done.sum())
    worker_mb = (sorted(v / 1024 for v in client.run(
        lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss).values())
        if client is not None else [])
    row = {
        "workload": name, "executor": "in-process" if client is None else "LocalCluster",
        "workers": workers, "members": members, "grid": res.size, "chunk": chunk,
        "wall_s": wall, "members_per_s": members / wall, "warmup_s": warm_s,
        "driver_peak_extra_mb": rss.extra, "driver_maxrss_mb": _maxrss_mb(),
        "driver_growth_mb": rss.growth()[0], "driver_slope_mb_per_min": rss.growth()[1],
        "worker_maxrss_mb": worker_mb, "store_mb": du_mb(out),
        "failed": int((res.done & (res.result != 0)).sum()),
    }
    shutil.rmtree(out, ignore_errors=True)
    return row


# The driver loop before 0.4, kept as the baseline of the driver-memory table: every
# chunk submitted at once, completion polled with `wait` over all pending futures.
def _polling_run_dask(client, target, model, axes, cs, todo, bar, stop, path,
                      reverse=True) -> int:
    from distributed import wait

    from tendax.grid._run import GridInterrupted, run_chunk

    # Most expensive chunks first (the sorted order's tail) so that a worker does not
    # end the run alone on a costly chunk; the results do not depend on the order.
    futures = {
        client.submit(run_chunk, target, model, axes, cs, int(k), pure=False,
                      priority=int(k), key=f"tendax-grid-chunk-{k}-{os.getpid()}-"
                                          f"{time.monotonic_ns()}"): int(k)
        for k in todo
    }
    pending, failed = set(futures), 0
    try:
        while pending:
            try:  # a short wait, so that a signal is seen between chunks
                finished, pending = wait(pending, timeout=0.25, return_when="FIRST_COMPLETED")
            except TimeoutError:
                finished = ()
            for f in finished:
                info = f.result()  # a chunk's exception is raised here
                failed += info["failed"]
                bar.update(info["members"])
                bar.set_postfix(chunk_steps=info["max_steps"])
            if stop.count:
                client.cancel(list(pending))
                raise stop.interrupted(path, bar.n, bar.total)
    except GridInterrupted:
        raise
    except KeyboardInterrupt:
        client.cancel(list(pending))
        raise stop.interrupted(path, bar.n, bar.total, abandoned=True) from None
    except BaseException:
        client.cancel(list(pending))
        raise
    return failed


def dask_driver_memory(model, n, chunk, driver, tmp):
    """Driver peak RSS above its start for a whole `n`-member string grid on a
    2-worker LocalCluster, with the current driver or the polling one."""
    from distributed import Client, LocalCluster

    from tendax.grid import _run

    original = _run._run_dask
    if driver == "polling (before 0.4)":
        _run._run_dask = _polling_run_dask
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    client = Client(cluster)
    try:
        row = run_one("string-dask-memory", model, string_axes(n), chunk, client, 2, tmp)
    finally:
        _run._run_dask = original
        client.close()
        cluster.close()
    row["driver"] = driver
    row["chunks"] = -(-row["members"] // chunk)
    return row


def _table(rows, cols):
    def cell(v):
        return [round(x) for x in v] if isinstance(v, list) else v

    return markdown_table(cols, [[cell(r.get(c)) for c in cols] for r in rows])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10^3 string, 10^2 MTU members")
    ap.add_argument("--string-n", type=int, default=None)
    ap.add_argument("--mtu-n", type=int, default=None)
    ap.add_argument("--max-chunks", type=int, default=8, help="chunks of the 10^5 run")
    ap.add_argument("--workers", default="0,1,2", help="0 = in-process")
    ap.add_argument("--dask-memory-only", action="store_true",
                    help="only the dask driver-memory table")
    ap.add_argument("--dask-n", default=None,
                    help="members of the dask driver-memory runs, comma-separated "
                         "(default 100000; --quick 1000, in chunks of 1)")
    ap.add_argument("--dask-chunks", default="100",
                    help="members a chunk of the dask driver-memory runs, comma-separated "
                         "(the polling baseline runs the first only)")
    ap.add_argument("--polling-up-to", type=int, default=100_000,
                    help="run the polling baseline only up to this many members (at "
                         "10^5 it grew by 0.5 GiB; beyond, it takes long and grows GiBs)")
    args = ap.parse_args()
    n_string = args.string_n or (1000 if args.quick else 10_000)
    n_mtu = args.mtu_n or (125 if args.quick else 1000)
    workers = [int(w) for w in args.workers.split(",")]
    tmp = tempfile.mkdtemp(prefix="grid_scaling_")
    string = grid.string_model(**STRING)
    mtu = grid.mtu_model(t1=0.3, n_save=301)
    rows, dmem = [], []
    start = time.perf_counter()
    # The dask driver's memory over a whole run of many chunks, current against polling.
    dask_ns = ([int(x) for x in args.dask_n.split(",")] if args.dask_n else
               [1000 if args.quick else 100_000])
    dask_chunks = [1] if args.quick else [int(x) for x in args.dask_chunks.split(",")]
    # The polling runs last: the RSS they leave would hide a later run's growth.
    runs = [(n, c, d) for d in ("as_completed, bounded window", "polling (before 0.4)")
            for n in dask_ns for c in dask_chunks]
    for n_dask, chunk, driver in runs:
        if driver.startswith("polling") and (n_dask > args.polling_up_to
                                             or chunk != dask_chunks[0]):
            continue
        dmem.append(dask_driver_memory(string, n_dask, chunk, driver, tmp))
        print(dmem[-1], flush=True)
        if args.dask_memory_only:  # kept if a long run is stopped
            write_results("grid_scaling_dask_memory",
                          {"dask_memory": dmem, "loadavg": os.getloadavg(),
                           "string_settings": STRING, "partial": True})
    if args.dask_memory_only:
        workers = []
    for w, client in clients(workers):
        rows.append(run_one("string", string, string_axes(n_string), 256, client, w, tmp))
        print(rows[-1], flush=True)
        rows.append(run_one("mtu", mtu, mtu_axes(n_mtu), 50, client, w, tmp))
        print(rows[-1], flush=True)
    # Driver memory against grid size (in-process; the 10^5 grid stopped early).
    mem = []
    for n, max_chunks in (() if args.dask_memory_only else
                          ((10_000, args.max_chunks), (100_000, args.max_chunks))):
        r = run_one("string-memory", string, string_axes(n), 256, None, 0, tmp,
                    max_chunks=max_chunks)
        mem.append(r)
        print(r, flush=True)
    for r in rows:
        one = next((q for q in rows if q["workload"] == r["workload"] and q["workers"] == 1),
                   None)
        r["vs_1_worker"] = r["members_per_s"] / one["members_per_s"] if one else None
        r["efficiency"] = (r["vs_1_worker"] / r["workers"]
                           if one and r["workers"] else None)
    load = os.getloadavg()
    md = [
        "# grid scaling (tendax.grid.run_grid)\n",
        f"Shared 2-core machine, load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} "
        "(1/5/15 min) at the end: other jobs ran beside this one, so the timings are "
        "noisy. Warm runs (every process compiled first); zarr store written chunk by "
        "chunk. Efficiency = rate / (workers x 1-worker rate).\n",
        "## Executors\n",
        _table(rows, ["workload", "executor", "workers", "members", "chunk",
                              "wall_s", "members_per_s", "vs_1_worker", "efficiency",
                              "driver_peak_extra_mb", "worker_maxrss_mb", "store_mb"]),
        "\n## Driver memory against grid size (in-process, stopped after "
        f"{args.max_chunks} chunks)\n",
        _table(mem, ["grid", "members", "chunk", "driver_peak_extra_mb",
                             "store_mb", "members_per_s"]),
        "\n## Dask driver memory over a whole run (LocalCluster of 2 workers)\n",
        "Peak: the driver's peak RSS above its level before the run; growth: from a "
        "quarter of the run (past the start-up) to its end; slope: a line through the "
        "second half's RSS (sampled every 0.5 s).\n",
        _table(dmem, ["driver", "members", "chunks", "wall_s", "driver_peak_extra_mb",
                      "driver_growth_mb", "driver_slope_mb_per_min", "driver_maxrss_mb"]),
        f"\nWhole benchmark: {time.perf_counter() - start:.0f} s.\n",
    ]
    write_results("grid_scaling_dask_memory" if args.dask_memory_only else "grid_scaling",
                  {"rows": rows, "memory": mem, "dask_memory": dmem, "loadavg": load,
                                   "string_settings": STRING}, "\n".join(md))
    print("\n".join(md))
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
