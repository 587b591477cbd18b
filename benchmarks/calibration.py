"""Benchmark: calibration fits of the tendon law, the string model and the MTU.

Synthetic records from known parameters with 1 % noise (string: an independent scipy
Radau reference at rtol 1e-10, truth `E` = 24 MPa at 1.25 Hz over 8 s, start 20 MPa;
tendon: `stress_strain` of the cat soleus, start perturbed; MTU: the fixed-end
contraction, start `F_max` 30, `eta_t` 6). For each: wall time of the fit (cold: the
first fit compiles; warm: the same fit again), steps, relative recovery error,
`|error| / standard error`, `converged` and `fit_ok`. The string record is fitted by
plain single shooting, by multiple shooting and by continuation, and by an 8-start
single-shooting multistart (one vmapped job) against one start: the time per start.

Writes `benchmarks/results/calibration.json` and `.md`. The machine may be shared
(its load average is in the JSON): timings are noisy, ratios in one run are the
figures to compare.

Run from the repository root: `python benchmarks/calibration.py [--quick]`
(`--quick`: warm repeats skipped, MTU skipped).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import equinox as eqx
import numpy as np
from _common import machine_info, markdown_table, write_results

import tendax
from tendax import calibrate as cal

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from helpers import string_reference  # noqa: E402  (the scipy reference of the tests)


def _noisy(clean, seed, frac=0.01):
    sig = frac * np.sqrt(np.mean(np.square(clean), axis=0))
    return clean + sig * np.random.default_rng(seed).normal(size=clean.shape), sig


def _row(name, res, truth, cold, warm=None):
    truth = np.atleast_1d(np.asarray(truth, dtype=float))
    vals = np.asarray(res.values[: truth.size])
    err = np.max(np.abs(vals / truth - 1))
    se = np.asarray(res.uncertainty.stderr[: truth.size]) if res.uncertainty else np.nan
    return {
        "case": name, "method": res.method, "cold_s": cold, "warm_s": warm,
        "n_steps": res.n_steps, "time_per_start_s": res.time_per_start,
        "rel_error": float(err), "error_in_se": float(np.max(np.abs(vals - truth) / se)),
        "converged": res.converged, "fit_ok": res.fit_ok,
        "reduced_chi2": None if res.verdict is None else res.verdict.reduced_chi2,
    }


def _timed(fn, warm):
    t = time.perf_counter()
    res = fn()
    cold = time.perf_counter() - t
    w = None
    if warm:
        t = time.perf_counter()
        fn()
        w = time.perf_counter() - t
    return res, cold, w


def string_case():
    truth = tendax.StringParams(E=24e6)
    ts = np.linspace(0.0, 8.0, 201)
    clean = string_reference(truth, 1.25, 8.0, ts, rtol=1e-10, atol=1e-13)[:, :2]
    obs, sig = _noisy(clean, 0)
    return truth, {"t": ts, "X1": obs[:, 0], "X2": obs[:, 1]}, sig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    warm = not args.quick
    rows = []

    # Tendon law: three parameters on a stress-strain curve.
    true = tendax.TendonParams.cat_soleus()
    eps = np.linspace(0.002, 0.06, 30)
    clean = np.asarray(tendax.tendon.stress_strain(true, eps).sigma_t)
    obs, sig = _noisy(clean, 1)
    start = tendax.TendonParams.cat_soleus(r_a=0.09, r_f=3e-6, E_hat=1.3e9)
    res, cold, w = _timed(lambda: cal.fit_tendon({"strain": eps, "stress": obs}, start,
                                                 noise=sig, progress=False), warm)
    rows.append(_row("tendon r_a, r_f, E_hat", res, [true.r_a, true.r_f, true.E_hat], cold, w))

    # String: E from 20 MPa, 8 s at 1.25 Hz.
    truth, data, sig = string_case()
    start = tendax.StringParams(E=20e6)
    kw = dict(free=("E",), freq=1.25, noise=sig, progress=False)
    for method in ("single", "shooting", "continuation"):
        res, cold, w = _timed(lambda m=method: cal.fit_string(data, start, method=m, **kw),
                              warm)
        rows.append(_row(f"string E ({method})", res, truth.E, cold, w))
    res, cold, w = _timed(lambda: cal.fit_string(data, start, method="single", n_starts=8,
                                                 bounds={"E": (10e6, 40e6)}, **kw), warm)
    rows.append(_row("string E (single, 8 starts)", res, truth.E, cold, w))

    # MTU: F_max and eta_t from a fixed-end contraction, 1 s.
    if not args.quick:
        true = cal.MTUParams.cat_soleus()
        ts = np.linspace(0.0, 1.0, 41)
        fec = tendax.mtu.fixed_end_contraction(true.muscle, true.tendon, t1=1.0, ts=ts)
        obs, sig = _noisy(np.asarray(fec.force), 3)
        start = eqx.tree_at(lambda p: (p.muscle.F_max, p.tendon.eta_t), true, (30.0, 6.0))
        res, cold, w = _timed(lambda: cal.fit_mtu({"t": ts, "force": obs}, start,
                                                  noise=sig, progress=False), warm)
        rows.append(_row("mtu F_max, eta_t", res, [true.muscle.F_max, true.tendon.eta_t],
                         cold, w))

    header = ["case", "method", "cold (s)", "warm (s)", "steps", "s/start", "rel. error",
              "error/se", "converged", "fit_ok"]
    table = markdown_table(header, [
        [r["case"], r["method"], r["cold_s"], "-" if r["warm_s"] is None else r["warm_s"],
         r["n_steps"], "-" if r["time_per_start_s"] is None else r["time_per_start_s"],
         r["rel_error"], r["error_in_se"], r["converged"], r["fit_ok"]] for r in rows])
    one = next(r for r in rows if r["case"] == "string E (single)")
    multi = next(r for r in rows if r["case"] == "string E (single, 8 starts)")
    key = "warm_s" if warm else "cold_s"
    ratio = multi[key] / one[key]
    info = machine_info()
    table += (f"\n8 starts / 1 start (string, {key[:-2]}): {ratio:.2f}x. "
              f"Load average {info['load_average']} on {info['cpu_count']} CPUs: a shared "
              "machine, timings noisy.\n")
    print(table)
    path = write_results("calibration", {"rows": rows, "multistart_ratio": ratio,
                                         "machine": info}, table)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
