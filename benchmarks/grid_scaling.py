"""Throughput and memory of `tendax.sweep_grid` against grid size, chunk size, devices.

Workload: the [P14] string model on a grid freq x E x eta, freq in 2-4 Hz, E in
10-30 MPa, eta in 1e8-4e8 N s/m^2 (Table-1 values elsewhere), 1 transient period + 1
kept period sampled 4 times, so each trajectory covers t1 = 1.75/f = 0.44-0.88 s;
Kvaerno5, rtol 1e-6, atol 1e-9, X(0) = 0. Every run writes its `.npz` after each
chunk, as a real run does.

Measured, all in one process with two host devices
(`XLA_FLAGS=--xla_force_host_platform_device_count=2`, set here before jax loads;
"1 device" runs use `jax.devices()[:1]`):

1. grid size 1e2, 1e3, 1e4 at chunk 512, on 1 and 2 devices;
2. chunk size 64, 256 and one chunk of the whole grid (the unchunked baseline, as
   `tendax.string.sweep` runs it) at 1e3, 1 and 2 devices;
3. members sorted by expected cost (default) against grid order (freq the first,
   slowest-varying axis, or the last), 1e3, 1 device, on a wider grid (freq
   0.5-4 Hz, t1 up to 3.5 s) whose members' costs differ more.

Reported: trajectories per second (warm: each chunk shape is compiled in a warm-up
call first; `compile_s` is that call), the lock-step efficiency (solver steps the
members need / steps the batch pays, each chunk running as long as its slowest
member), the peak RSS above the pre-run level (sampled every 5 ms; on CPU the
devices' memory is the process's) and XLA's temporary buffer size for one chunk.

Run from the repository root: `python benchmarks/grid_scaling.py [--quick]`.
"""

from __future__ import annotations

import os

if "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2"
    ).strip()

import argparse  # noqa: E402
import tempfile  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402

import jax  # noqa: E402
import numpy as np  # noqa: E402
from _common import current_rss_mb, markdown_table, write_results  # noqa: E402

import tendax  # noqa: E402

SETTINGS = dict(n_transient=1, n_periods=1, samples_per_period=4, rtol=1e-6, atol=1e-9)
SHAPES = {100: (4, 5, 5), 1000: (10, 10, 10), 10_000: (25, 20, 20)}


def grid_axes(n: int, freq_last: bool = False, fmin: float = 2.0) -> dict:
    nf, ne, nh = SHAPES[n]
    axes = {"freq": np.linspace(fmin, 4.0, nf), "E": np.linspace(10e6, 30e6, ne),
            "eta": np.linspace(1e8, 4e8, nh)}
    if freq_last:  # grid order then mixes all frequencies in every chunk
        axes = {"E": axes["E"], "eta": axes["eta"], "freq": axes["freq"]}
    return axes


def _oracle_efficiency(steps: np.ndarray, chunk: int) -> float:
    """Lock-step efficiency had the members been chunked by their measured steps."""
    s = np.sort(steps)
    return s.sum() / sum(chunk * s[i : i + chunk].max() for i in range(0, s.size, chunk))


class PeakRSS:
    """Peak resident set size (MiB) above the level at entry, sampled in a thread."""

    def __enter__(self):
        self.base = self.peak = current_rss_mb()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()
        return self

    def _sample(self):
        while not self._stop.wait(0.005):
            self.peak = max(self.peak, current_rss_mb())

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, current_rss_mb())
        self.extra = self.peak - self.base


def xla_temp_mb(chunk: int, devices) -> float:
    """XLA's temporary buffers for one compiled chunk (MiB, all devices together)."""
    compiled = tendax.grid.compile_chunk(chunk, devices=devices, max_steps=200_000,
                                         **SETTINGS)
    return compiled.memory_analysis().temp_size_in_bytes / 2**20


class Bench:
    def __init__(self, progress: bool, repeat: int):
        self.progress, self.repeat = progress, repeat
        self.compiled: dict = {}
        self.tmp = tempfile.mkdtemp(prefix="grid_scaling_")

    def run(self, n: int, chunk: int, n_dev: int, sort: bool = True,
            freq_last: bool = False, fmin: float = 2.0) -> dict:
        axes, devices = grid_axes(n, freq_last, fmin), jax.devices()[:n_dev]
        kw = dict(SETTINGS, chunk_size=chunk, devices=devices, sort=sort)
        cs = -(-min(chunk, n) // n_dev) * n_dev
        if (cs, n_dev) not in self.compiled:
            start = time.perf_counter()
            tendax.sweep_grid(None, axes, out=None, max_chunks=1, progress=False, **kw)
            self.compiled[(cs, n_dev)] = time.perf_counter() - start
        out = os.path.join(self.tmp, f"g{n}_{cs}_{n_dev}_{sort:d}{freq_last:d}_{fmin}.npz")
        walls = []
        with PeakRSS() as mem:
            for _ in range(self.repeat):  # best of `repeat`: the cores are shared
                start = time.perf_counter()
                res = tendax.sweep_grid(None, axes, out=out, resume=False,
                                        progress=self.progress, **kw)
                walls.append(time.perf_counter() - start)
        wall = min(walls)
        steps = res.num_steps.astype(float)
        lockstep = sum(cs * steps[res.chunk == c].max() for c in np.unique(res.chunk))
        row = {
            "n": n, "chunk": cs, "devices": n_dev, "sort": sort, "freq_last": freq_last,
            "fmin": fmin,
            "wall_s": wall, "walls_s": walls,
            "traj_per_s": n / wall, "steps_mean": steps.mean(), "steps_max": steps.max(),
            "lockstep_efficiency": steps.sum() / lockstep,
            "oracle_efficiency": _oracle_efficiency(steps, cs),
            "us_per_member_step": 1e6 * wall * n_dev / lockstep,
            "peak_rss_extra_mb": mem.extra, "peak_rss_mb": mem.peak,
            "compile_s": self.compiled[(cs, n_dev)],
            "failed": int(np.sum(res.result != 0)),
            "load_1min": os.getloadavg()[0],  # other agents share the 2 cores
        }
        print(f"n={n:>6} chunk={cs:>5} dev={n_dev} sort={sort:d}{freq_last:d} "
              f"wall={wall:7.2f}s {row['traj_per_s']:8.1f} traj/s "
              f"eff={row['lockstep_efficiency']:.2f} rss+={mem.extra:6.1f}MiB "
              f"failed={row['failed']}", flush=True)
        return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="grids up to 1e3 only")
    ap.add_argument("--progress", action="store_true", help="progress bars on stderr")
    ap.add_argument("--repeat", type=int, default=2, help="timed runs per config (best)")
    args = ap.parse_args()
    assert jax.device_count() >= 2, "needs two devices (XLA_FLAGS set before jax)"
    bench = Bench(args.progress, args.repeat)
    sizes = [100, 1000] if args.quick else [100, 1000, 10_000]
    t_start = time.perf_counter()

    by_size = [bench.run(n, 512, d) for n in sizes for d in (1, 2)]
    by_chunk = [bench.run(1000, c, d) for c in (64, 256, 1000) for d in (1, 2)]
    by_sort = [bench.run(1000, c, 1, sort=s, freq_last=fl, fmin=0.5) for c in (64, 256)
               for s, fl in ((True, False), (False, False), (False, True))]
    temp = {c: xla_temp_mb(c, jax.devices()[:1]) for c in (64, 256, 1000)}
    for row in by_chunk:
        if row["devices"] == 1:
            row["xla_temp_mb"] = temp[row["chunk"]]

    def find(rows, **kv):
        return next(r for r in rows if all(r[k] == v for k, v in kv.items()))

    t1 = "1.75/f = 0.44-0.88 s"
    md = [f"# sweep_grid scaling\n\nString model, freq 2-4 Hz x E 10-30 MPa x eta "
          f"1e8-4e8, t1 = {t1} per trajectory, Kvaerno5 rtol 1e-6; two host devices "
          "on a shared 2-core CPU (load average ~7-9 from other jobs: timings are "
          "noisy, best of --repeat runs). Warm runs (compile excluded), output file "
          "written after every chunk. Lock-step eff. = steps needed / steps paid by the "
          "batch.\n\n## Grid size (chunk 512)\n"]
    rows = []
    for n in sizes:
        one, two = find(by_size, n=n, devices=1), find(by_size, n=n, devices=2)
        for r in (one, two):
            rows.append([n, r["devices"], r["chunk"], r["wall_s"], r["traj_per_s"],
                         r["traj_per_s"] / one["traj_per_s"], r["lockstep_efficiency"],
                         r["us_per_member_step"], r["peak_rss_mb"]])
    md.append(markdown_table(
        ["trajectories", "devices", "chunk", "wall s", "traj/s", "vs 1 device",
         "lock-step eff.", "device-us/member-step", "peak RSS MiB"], rows))
    md.append("\n## Chunk size (1e3 trajectories; chunk 1000 = unchunked baseline)\n")
    rows = []
    for r in by_chunk:
        base = find(by_chunk, chunk=1000, devices=r["devices"])
        rows.append([r["chunk"], r["devices"], r["wall_s"], r["traj_per_s"],
                     r["traj_per_s"] / base["traj_per_s"], r["lockstep_efficiency"],
                     r["peak_rss_mb"], r.get("xla_temp_mb", ""), r["compile_s"]])
    md.append(markdown_table(
        ["chunk", "devices", "wall s", "traj/s", "vs unchunked", "lock-step eff.",
         "peak RSS MiB", "XLA temp MiB", "compile+1 chunk s"], rows))
    md.append("\n## Sorting members by expected cost (1e3 trajectories, freq 0.5-4 Hz, "
              "1 device; oracle = chunks sorted by the measured steps)\n")
    rows = []
    labels = {(True, False): "sorted by cost (default)",
              (False, False): "grid order, freq axis first",
              (False, True): "grid order, freq axis last"}
    for r in by_sort:
        s = find(by_sort, chunk=r["chunk"], sort=True)
        rows.append([r["chunk"], labels[(r["sort"], r["freq_last"])], r["wall_s"],
                     r["traj_per_s"], r["lockstep_efficiency"],
                     s["lockstep_efficiency"] / r["lockstep_efficiency"],
                     r["oracle_efficiency"]])
    md.append(markdown_table(
        ["chunk", "order", "wall s", "traj/s", "lock-step eff.",
         "sorted eff. / this eff.", "oracle eff."], rows))
    total = time.perf_counter() - t_start
    md.append(f"\nWhole benchmark: {total:.0f} s.\n")
    table = "".join(md)
    print(table)
    write_results("grid_scaling_quick" if args.quick else "grid_scaling", {
        "workload": {"t1": t1, **SETTINGS, "shapes": SHAPES, "solver": "Kvaerno5"},
        "by_size": by_size, "by_chunk": by_chunk, "by_sort": by_sort,
        "xla_temp_mb": temp, "total_s": total,
    }, table)


if __name__ == "__main__":
    main()
