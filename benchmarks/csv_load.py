"""Benchmark: reading a large measured curve (`tendax.calibrate.load_curve`).

A CSV of 10^6 rows `t [s], X1 [mm], X2 [mm]` (about 60 MB of `repr` floats) is read in
a fresh interpreter per case, which prints its wall time and its peak resident memory
above the interpreter's after imports (`peak_rss_mb - base_mb`). Cases: `load_curve`
(plain numbers: NumPy's C parser), `load_curve, careful` (the same file with one comment
line after the header, which sends it through the line-by-line reader that names the
line and column of a bad value: the path every file took before 0.4), and, as what a
user could call instead, `pandas.read_csv` and `numpy.loadtxt` on the same file (no
units, no checks).

Usage::

    python benchmarks/csv_load.py [--rows N]

Writes `benchmarks/results/csv_load.{json,md}`.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from _common import load_average, machine_info, markdown_table, write_results

CASES = {
    "load_curve": ("from tendax.calibrate import load_curve", "load_curve(path)"),
    "load_curve, careful": ("from tendax.calibrate import load_curve", "load_curve(path)"),
    "pandas.read_csv": ("import pandas", "pandas.read_csv(path)"),
    "numpy.loadtxt": ("import numpy", "numpy.loadtxt(path, delimiter=',', skiprows=2)"),
}

CHILD = """
import json, resource, sys, time
{imports}
path = sys.argv[1]
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
t0 = time.perf_counter()
out = {call}
wall = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({{"wall_s": wall, "base_mb": base, "peak_mb": peak, "rows": len(out)}}))
"""


def write_file(path: Path, rows: int, comment: bool) -> None:
    rng = np.random.default_rng(0)
    t = np.arange(rows) * 1e-3
    x = rng.normal(size=(rows, 2))
    with open(path, "w") as fh:
        fh.write("# freq = 1.25 Hz\nt [s], X1 [mm], X2 [mm]\n")
        if comment:
            fh.write("# recorded on rig 2\n")
        np.savetxt(fh, np.column_stack([t, x]), delimiter=", ", fmt="%.17g")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    args = ap.parse_args()
    load_before = load_average()
    results = {"rows": args.rows, "machine": machine_info(), "cases": {}}
    with tempfile.TemporaryDirectory() as tmp:
        plain, careful = Path(tmp) / "plain.csv", Path(tmp) / "careful.csv"
        write_file(plain, args.rows, comment=False)
        write_file(careful, args.rows, comment=True)
        results["file_mb"] = plain.stat().st_size / 2**20
        for name, (imports, call) in CASES.items():
            path = careful if name.endswith("careful") else plain
            code = CHILD.format(imports=imports, call=call)
            proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                                  text=True, check=False)
            if proc.returncode != 0:
                results["cases"][name] = {"error": proc.stderr.strip().splitlines()[-1]}
                continue
            results["cases"][name] = json.loads(proc.stdout.strip().splitlines()[-1])
    results["load"] = {"before": load_before, "after": load_average()}
    base = results["cases"]["load_curve"].get("wall_s")
    rows = []
    for name, r in results["cases"].items():
        if "error" in r:
            rows.append([name, r["error"], "", ""])
            continue
        ratio = f"{r['wall_s'] / base:.2f}" if base else ""
        rows.append([name, f"{r['wall_s']:.2f}", f"{r['peak_mb'] - r['base_mb']:.0f}", ratio])
    table = markdown_table(["reader", "wall (s)", "peak memory above base (MiB)",
                            "time / load_curve"], rows)
    print(f"{args.rows} rows, {results['file_mb']:.1f} MiB file, load "
          f"{load_before[0]:.2f}\n" + table)
    write_results("csv_load", results, table)


if __name__ == "__main__":
    main()
