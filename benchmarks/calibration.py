"""Benchmark: calibration fits of the tendon law, the string model and the MTU.

Synthetic records from known parameters with 1 % noise (string: an independent scipy
Radau reference at rtol 1e-10, truth `E` = 24 MPa at 1.25 Hz over 8 s, start 20 MPa;
tendon: `stress_strain` of the cat soleus, start perturbed; MTU: the independent scipy
reference of the fixed-end contraction (`tests/test_mtu_reference.scipy_fec`, Radau,
rtol 1e-10), cat soleus (`F_max` 36 N), 1 s, 41 samples, from `F_max` 30, `eta_t` 6 and
from a bad start `F_max` 10, `eta_t` 30). For each: wall time of the fit (cold: the
first fit compiles; warm: the same fit again, compile excluded), steps, relative
recovery error, `|error| / standard error`, `converged` and `fit_ok`. The string record
and the MTU record are fitted by plain single shooting and by multiple shooting
(string also by continuation, and the plain fit from 16 MPa, which stops in a side
lobe); the string also by 8-start multistarts (one job, single and multiple shooting;
every start to its end on all cores, on one worker thread, and `until="fit_ok"`)
against one start: the time per start and the warm ratio 8 starts / 1 start.

Writes `benchmarks/results/calibration.json` and `.md`. The machine may be shared
(its load average before and after each case is in the JSON): timings are noisy,
ratios in one run are the figures to compare.

Run from the repository root: `python benchmarks/calibration.py [--quick] [--cases
tendon,string,multistart,mtu]` (`--quick`: warm repeats skipped; `--cases`: a subset).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import equinox as eqx
import numpy as np
from _common import load_average, machine_info, markdown_table, write_results

import tendax
from tendax import calibrate as cal

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from helpers import string_reference  # noqa: E402  (the scipy reference of the tests)
from test_mtu_reference import multiscale_tendon_force, scipy_fec  # noqa: E402


def _noisy(clean, seed, frac=0.01):
    sig = frac * np.sqrt(np.mean(np.square(clean), axis=0))
    return clean + sig * np.random.default_rng(seed).normal(size=clean.shape), sig


def _row(name, res, truth, cold, warm=None, n_starts=1, load=None):
    truth = np.atleast_1d(np.asarray(truth, dtype=float))
    vals = np.asarray(res.values[: truth.size])
    err = np.max(np.abs(vals / truth - 1))
    se = np.asarray(res.uncertainty.stderr[: truth.size]) if res.uncertainty else np.nan
    per = None if warm is None else warm / n_starts
    return {
        "case": name, "method": res.method, "n_starts": n_starts, "cold_s": cold,
        "warm_s": warm, "warm_per_start_s": per, "n_steps": res.n_steps,
        "stage_steps": [st.n_steps for st in res.stages], "load_average": load,
        "rel_error": float(err), "error_in_se": float(np.max(np.abs(vals - truth) / se)),
        "converged": res.converged, "fit_ok": res.fit_ok,
        "reduced_chi2": None if res.verdict is None else res.verdict.reduced_chi2,
        "start_reasons": _start_reasons(res),
    }


def _start_reasons(res):
    """How each start of a multistart ended (a shooting fit: its multistart stage)."""
    for r in (res, *res.stages):
        if r.start_reasons is not None:
            return [str(x) for x in r.start_reasons]
    return None


def _timed(fn, warm):
    """`(result, cold s, warm s or None, load average before/after)`."""
    load = [load_average()[0]]
    t = time.perf_counter()
    res = fn()
    cold = time.perf_counter() - t
    w = None
    if warm:
        t = time.perf_counter()
        fn()
        w = time.perf_counter() - t
    return res, cold, w, load + [load_average()[0]]


def mtu_case():
    truth = cal.MTUParams.cat_soleus()
    ts = np.linspace(0.0, 1.0, 41)
    ref = scipy_fec(truth.muscle, truth.tendon, multiscale_tendon_force(truth.tendon), ts,
                    rtol=1e-10, atol=1e-12)
    obs, sig = _noisy(ref["force"], 3)
    return truth, {"t": ts, "force": obs}, float(sig)


def string_case():
    truth = tendax.StringParams(E=24e6)
    ts = np.linspace(0.0, 8.0, 201)
    clean = string_reference(truth, 1.25, 8.0, ts, rtol=1e-10, atol=1e-13)[:, :2]
    obs, sig = _noisy(clean, 0)
    return truth, {"t": ts, "X1": obs[:, 0], "X2": obs[:, 1]}, sig


CASES = ("tendon", "string", "multistart", "mtu")
RESULTS = Path(__file__).resolve().parent / "results" / "calibration.json"


def _table(rows, warm):
    """The markdown table of `rows` and the 8-start / 1-start ratios (string)."""
    header = ["case", "method", "cold (s)", "warm (s)", "warm/start (s)", "steps",
              "rel. error", "error/se", "converged", "fit_ok", "run"]

    def dash(x):
        return "-" if x is None else x

    table = markdown_table(header, [
        [r["case"], r["method"], r["cold_s"], dash(r.get("warm_s")),
         dash(r.get("warm_per_start_s")),
         "+".join(map(str, r.get("stage_steps", []) + [r["n_steps"]])), r["rel_error"],
         r["error_in_se"], r["converged"], r["fit_ok"], r.get("run", "this run")]
        for r in rows])
    ratios = {}
    for r in rows:
        if not r["case"].startswith("string E (") or ", 8 starts" not in r["case"]:
            continue
        method = r["case"][len("string E ("):].split(",")[0]
        one = [q for q in rows if q["case"] == f"string E ({method})"]
        for key in ("warm_s", "cold_s"):
            if one and r.get(key) and one[0].get(key):
                ratios[r["case"]] = (key[:-2], r[key] / one[0][key])
                ends = r.get("start_reasons") or []
                tally = ", ".join(f"{ends.count(k)} {k}" for k in sorted(set(ends)))
                table += (f"\n{r['case']} / 1 start ({key[:-2]}): "
                          f"{ratios[r['case']][1]:.2f}x (starts: {tally or 'n/a'}).")
                break
    return table, ratios


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--cases", default=",".join(CASES))
    args = ap.parse_args(argv)
    cases = set(args.cases.split(","))
    if not cases <= set(CASES):
        ap.error(f"--cases: choose from {CASES}")
    warm = not args.quick
    rows = []

    def run(name, fn, truth, n_starts=1):
        res, cold, w, load = _timed(fn, warm)
        rows.append(_row(name, res, truth, cold, w, n_starts, load))
        print(rows[-1], flush=True)

    if "tendon" in cases:  # three parameters on a stress-strain curve
        true = tendax.TendonParams.cat_soleus()
        eps = np.linspace(0.002, 0.06, 30)
        clean = np.asarray(tendax.tendon.stress_strain(true, eps).sigma_t)
        obs, sig = _noisy(clean, 1)
        start = tendax.TendonParams.cat_soleus(r_a=0.09, r_f=3e-6, E_hat=1.3e9)
        run("tendon r_a, r_f, E_hat",
            lambda: cal.fit_tendon({"strain": eps, "stress": obs}, start, noise=sig,
                                   progress=False), [true.r_a, true.r_f, true.E_hat])

    if cases & {"string", "multistart"}:  # E from 20 MPa, 8 s at 1.25 Hz
        truth, data, sig = string_case()
        start = tendax.StringParams(E=20e6)
        kw = dict(free=("E",), freq=1.25, noise=sig, progress=False)
        methods = ("single", "shooting") + (("continuation",) if "string" in cases else ())
        for method in methods:
            run(f"string E ({method})",
                lambda m=method: cal.fit_string(data, start, method=m, **kw), truth.E)
        if "string" in cases:  # a start whose plain fit stops in a side lobe
            run("string E (single, from 16 MPa)",
                lambda: cal.fit_string(data, tendax.StringParams(E=16e6), method="single",
                                       **kw), truth.E)
        if "multistart" in cases:
            ms = dict(n_starts=8, bounds={"E": (10e6, 40e6)}, **kw)
            variants = (("single", "all", None), ("single", "all", 1),
                        ("single", "fit_ok", None), ("shooting", "all", None))
            for method, until, workers in variants:
                label = f"string E ({method}, 8 starts" + (
                    ", until fit_ok" if until == "fit_ok" else "") + (
                    f", {workers} worker" if workers else "") + ")"
                run(label, lambda m=method, u=until, w=workers: cal.fit_string(
                    data, start, method=m, until=u, workers=w, **ms), truth.E, n_starts=8)

    if "mtu" in cases:  # F_max and eta_t from a fixed-end contraction, 1 s
        true, data, sig = mtu_case()
        values = [true.muscle.F_max, true.tendon.eta_t]
        for label, (f_max, eta_t) in (("", (30.0, 6.0)), (", bad start", (10.0, 30.0))):
            start = eqx.tree_at(lambda p: (p.muscle.F_max, p.tendon.eta_t), true,
                                (f_max, eta_t))
            for method in ("single", "shooting"):
                run(f"mtu F_max, eta_t ({method}{label})",
                    lambda m=method, s=start: cal.fit_mtu(data, s, noise=sig, method=m,
                                                          progress=False), values)

    info = machine_info()
    results = RESULTS
    if cases != set(CASES) and results.exists():
        # A subset run replaces its own rows and keeps the others (marked with their run).
        old = json.loads(results.read_text())
        mine = {r["case"] for r in rows}
        kept = [dict(r, run="earlier run" if r.get("run", "this run") == "this run"
                     else r["run"]) for r in old.get("rows", []) if r["case"] not in mine]
        rows = kept + [dict(r, run="this run") for r in rows]
    table, ratios = _table(rows, warm)
    table += (f"\nLoad average {info['load_average']} on {info['cpu_count']} CPUs at the end "
              "(per case in the JSON): a shared machine, timings noisy. Steps: the "
              "iterations of each stage + the final plain fit. Cold: the first fit of its "
              "kind in the process (a later row of the same kind reuses the compiled "
              "model).\n")
    print(table)
    path = write_results("calibration", {"rows": rows, "multistart_ratio": ratios,
                                         "cases": sorted(cases), "machine": info}, table)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
