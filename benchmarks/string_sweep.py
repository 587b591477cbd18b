"""Benchmark (issue 2): the 12-frequency [P14] string-model sweep, tendax vs scipy.

The workload of `docs/performance.md`: additive forcing at 0.25, 0.5, ...,
3 Hz, 60 s simulated per frequency, rtol 1e-8, atol 1e-10, X(0) = 0, float64, saved
every 0.1 s. Run in one process by

- (i) tendax batched: one jitted `jax.vmap` of `tendax.string.simulate` over the
  frequencies;
- (ii) a loop of scipy `Radau` (analytic Jacobian, same tolerances);
- (iii) a Python loop of per-frequency tendax solves, compiled once.

Each is compared with a tight reference (scipy Radau, rtol 1e-11, atol 1e-13; cached
in `benchmarks/results/string_sweep_reference.npz`, arrays `freqs`, `ts`, `ys`
`(F, T, 4)`). Then the batch grows to 48, 192, 768 trajectories (frequency x
Young's modulus E) and, with `--levers`, the solver settings of docs/performance.md are
measured one at a time on a shorter sweep.

Usage: ``python benchmarks/string_sweep.py [--quick] [--levers] [--reps N]``.
Writes `benchmarks/results/string_sweep.json` and `.md`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import diffrax  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from _common import (  # noqa: E402
    RESULTS_DIR,
    block,
    load_average,
    markdown_table,
    peak_rss_mb,
    time_call,
    write_results,
)

import tendax  # noqa: E402, F401  (enables float64)
from tendax.solvers import default_root_finder, integrate, make_solver  # noqa: E402
from tendax.string import StringParams, simulate, vector_field  # noqa: E402

RTOL, ATOL = 1e-8, 1e-10
REF_RTOL, REF_ATOL = 1e-11, 1e-13
FREQS = np.arange(1, 13) * 0.25


# --------------------------------------------------------------------------- scipy
def scipy_radau(params, freq, t1, ts, rtol, atol):
    """[P14, eq. 17] with scipy's Radau and the analytic Jacobian (docs/string.md).

    Stepped by hand (as `solve_ivp` does) to count the steps. Returns `(ys, steps,
    nfev, nlu)`.
    """
    from scipy.integrate import Radau

    p = {k: float(getattr(params, k)) for k in ("d_T", "L", "M", "rho", "E", "eta", "Z")}
    area = np.pi * p["d_T"] ** 2 / 4
    W = np.pi**2 / (4 * p["L"])
    wn2 = p["E"] * area / (p["L"] * p["M"])
    beta = p["eta"] * p["d_T"] * p["L"] / (p["rho"] * area)
    alpha = np.pi**2 * p["E"] / (p["rho"] * p["L"] ** 3)
    w, Z = 2 * np.pi * freq, p["Z"]

    def fun(t, y):
        x1, x2, x3, x4 = y
        a3 = -beta * x3 - alpha * x2 * x1 - alpha * W * x1**3 - alpha * Z * np.cos(w * t)
        return np.array([x3, x4, a3, -wn2 * x2 - wn2 * W * x1**2])

    def jac(t, y):
        x1, x2 = y[0], y[1]
        return np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                         [-alpha * x2 - 3 * alpha * W * x1**2, -alpha * x1, -beta, 0],
                         [-2 * wn2 * W * x1, -wn2, 0, 0]])

    solver = Radau(fun, 0.0, np.zeros(4), t1, rtol=rtol, atol=atol, jac=jac)
    ts = np.asarray(ts)
    ys = np.empty((ts.size, 4))
    ys[0] = 0.0
    i, steps = 1, 0
    while solver.status == "running":
        solver.step()
        steps += 1
        j = np.searchsorted(ts, solver.t, side="right")
        if j > i:
            ys[i:j] = solver.dense_output()(ts[i:j]).T
            i = j
    if solver.status != "finished":
        raise RuntimeError(f"Radau failed at f={freq}: {solver.status}")
    return ys, steps, solver.nfev, solver.nlu


def scipy_loop(params, freqs, t1, ts, rtol, atol):
    out = [scipy_radau(params, f, t1, ts, rtol, atol) for f in freqs]
    return (np.stack([o[0] for o in out]), np.array([o[1] for o in out]),
            int(sum(o[2] for o in out)), int(sum(o[3] for o in out)))


def reference(params, freqs, t1, ts):
    """Radau at rtol 1e-11, atol 1e-13, cached on disk (keyed by freqs, t1, ts)."""
    path = RESULTS_DIR / "string_sweep_reference.npz"
    if path.exists():
        data = np.load(path)
        if (data["freqs"].shape == freqs.shape and np.allclose(data["freqs"], freqs)
                and data["ts"].shape == ts.shape and np.allclose(data["ts"], ts)
                and float(data["rtol"]) == REF_RTOL and float(data["atol"]) == REF_ATOL):
            return data["ys"], True
    ys = scipy_loop(params, freqs, t1, ts, REF_RTOL, REF_ATOL)[0]
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    np.savez(path, freqs=freqs, ts=ts, ys=ys, rtol=REF_RTOL, atol=REF_ATOL)
    return ys, False


def rel_error(ys, ref):
    """Max over frequencies and time of |y - ref| / max_t |ref|, per component."""
    amp = np.max(np.abs(ref), axis=-2, keepdims=True)
    return np.max(np.abs(np.asarray(ys) - ref) / amp, axis=(0, 1))


# --------------------------------------------------------------------------- tendax
def batched_fn(solver, rtol=RTOL, atol=ATOL, max_steps=2_000_000, vmap_params=False):
    """One jitted vmapped solve over frequencies (and params if `vmap_params`)."""

    def one(params, freq, t1, ts):
        sol = simulate(params, freq, t1, ts=ts, y0=jnp.zeros(4), forcing="additive",
                       solver=solver, rtol=rtol, atol=atol, max_steps=max_steps,
                       throw=False)
        return sol.ys, sol.num_steps, sol.result == diffrax.RESULTS.successful

    axes = (0 if vmap_params else None, 0, None, None)
    return jax.jit(jax.vmap(one, in_axes=axes))


def run_batched(fn, params, freqs, t1, ts, reps):
    args = (params, jnp.asarray(freqs), jnp.asarray(t1, dtype=float), jnp.asarray(ts))
    cold = time_call(lambda: block(fn(*args)))
    warm = time_call(lambda: block(fn(*args)), repeat=reps)
    ys, steps, ok = (np.asarray(x) for x in warm.value)
    if not np.all(ok):
        raise RuntimeError(f"tendax solve failed for frequencies {np.flatnonzero(~ok)}")
    return cold, warm, ys, steps


def run_loop(solver, params, freqs, t1, ts, reps):
    fn = jax.jit(lambda p, f, t1_, ts_: simulate(
        p, f, t1_, ts=ts_, y0=jnp.zeros(4), forcing="additive", solver=solver, rtol=RTOL,
        atol=ATOL, max_steps=2_000_000, throw=False))
    t1 = jnp.asarray(t1, dtype=float)
    ts = jnp.asarray(ts)

    def loop():
        sols = [block(fn(params, jnp.asarray(f), t1, ts)) for f in freqs]
        return (np.stack([np.asarray(s.ys) for s in sols]),
                np.array([int(s.num_steps) for s in sols]))

    cold = time_call(loop)
    warm = time_call(loop, repeat=reps)
    return cold, warm, *warm.value


# --------------------------------------------------------------------------- levers
def lever_solvers():
    """Solver settings measured one at a time (the levers of docs/performance.md)."""
    # diffrax's default root finder: lineax LU, kappa 0.01.
    lu_chord = diffrax.with_stepsize_controller_tols(diffrax.VeryChord)()
    return [
        ("Kvaerno5, lineax LU, I controller (old default)", diffrax.Kvaerno5(root_finder=lu_chord),
         dict(pcoeff=0.0, icoeff=1.0)),
        ("Kvaerno5, lineax LU, PI 0.3/0.3", diffrax.Kvaerno5(root_finder=lu_chord),
         dict(pcoeff=0.3, icoeff=0.3)),
        ("Kvaerno5, small LU, I controller", make_solver("kvaerno5"),
         dict(pcoeff=0.0, icoeff=1.0)),
        ("Kvaerno5, small LU, PI 0.3/0.3, kappa 0.1 (tendax's Kvaerno5 settings)",
         make_solver("kvaerno5"), {}),
        ("Kvaerno5, small LU, PI 0.4/0.3", make_solver("kvaerno5"),
         dict(pcoeff=0.4, icoeff=0.3)),
        ("Kvaerno5, small LU, PI, Newton kappa 0.01 (diffrax's)",
         diffrax.Kvaerno5(root_finder=default_root_finder(kappa=0.01)), {}),
        ("Kvaerno4, small LU, PI 0.3/0.3", make_solver("kvaerno4"), {}),
        ("Kvaerno3, small LU, PI 0.3/0.3", make_solver("kvaerno3"), {}),
        ("TRBDF2, small LU, PI 0.3/0.3", make_solver("trbdf2"), {}),
    ]


def run_levers(params, t1, ts, reps):
    ref, _ = reference_short(params, t1, ts)
    rows = []
    for name, solver, ctrl in lever_solvers():
        def one(freq, solver=solver, ctrl=ctrl):
            ys, n, res = integrate(vector_field, jnp.zeros(4), t1, jnp.asarray(ts),
                                   (params, freq, "additive"), solver=solver, rtol=RTOL,
                                   atol=ATOL, max_steps=2_000_000, dt0=1e-4 / freq, **ctrl)
            return ys, n
        fn = jax.jit(jax.vmap(one))
        cold = time_call(lambda fn=fn: block(fn(jnp.asarray(FREQS))))
        warm = time_call(lambda fn=fn: block(fn(jnp.asarray(FREQS))), repeat=reps)
        ys, steps = (np.asarray(x) for x in warm.value)
        err = rel_error(ys, ref)
        rows.append(dict(name=name, cold_s=cold.best, warm_s=warm.best,
                         lockstep_steps=int(steps.max()), total_steps=int(steps.sum()),
                         us_per_lockstep_step=warm.best / steps.max() * 1e6,
                         rel_error=err.tolist()))
        print(f"  {name:48s} warm {warm.best:7.3f} s  steps max {steps.max():7d}  "
              f"err {err[:2].max():.1e}", flush=True)
    return rows


def reference_short(params, t1, ts):
    """Reference for the lever sweep (not cached: t1 is short)."""
    return scipy_loop(params, FREQS, t1, ts, REF_RTOL, REF_ATOL)[0], False


# --------------------------------------------------------------------------- main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short smoke run (t1 = 4 s)")
    ap.add_argument("--levers", action="store_true", help="also measure solver levers")
    ap.add_argument("--reps", type=int, default=3, help="warm repeats (best of N)")
    ap.add_argument("--scaling-t1", type=float, default=10.0,
                    help="simulated seconds per trajectory in the batch-growth part")
    args = ap.parse_args(argv)

    t1 = 4.0 if args.quick else 60.0
    reps = 1 if args.quick else args.reps
    scaling_t1 = 2.0 if args.quick else args.scaling_t1
    batches = (12, 48) if args.quick else (12, 48, 192, 768)
    ts = np.linspace(0.0, t1, int(round(10 * t1)) + 1)  # every 0.1 s
    params = StringParams.human_tendon()
    # Kvaerno5 (the generic default of make_solver): this benchmark keeps measuring the
    # previous string default; benchmarks/levers.py and peers.py measure Rodas5P.
    solver = make_solver(None)
    results = {"workload": dict(freqs=FREQS.tolist(), t1=t1, rtol=RTOL, atol=ATOL,
                                n_save=int(ts.size), solver=type(solver).__name__,
                                quick=args.quick, reps=reps),
               "load_average_start": load_average()}
    print(f"string sweep: 12 frequencies x {t1:g} s, rtol {RTOL:g}, atol {ATOL:g}; "
          f"load {load_average()}", flush=True)

    t_ref = time.perf_counter()
    ref, cached = reference(params, FREQS, t1, ts)
    results["reference"] = dict(rtol=REF_RTOL, atol=REF_ATOL, cached=cached,
                                seconds=time.perf_counter() - t_ref)
    print(f"reference ({'cached' if cached else 'computed'})", flush=True)

    # (i) tendax batched
    fn = batched_fn(solver)
    cold, warm, ys_b, steps_b = run_batched(fn, params, FREQS, t1, ts, reps)
    rss_b = peak_rss_mb()
    print(f"(i) tendax batched: cold {cold.best:.2f} s, warm {warm.best:.2f} s, "
          f"lock-step steps {steps_b.max()}", flush=True)
    # (iii) tendax loop
    cold_l, warm_l, ys_l, steps_l = run_loop(solver, params, FREQS, t1, ts, reps)
    rss_l = peak_rss_mb()
    print(f"(iii) tendax loop: cold {cold_l.best:.2f} s, warm {warm_l.best:.2f} s", flush=True)
    # (ii) scipy loop (no compile: one timing is both cold and warm)
    sc = time_call(lambda: scipy_loop(params, FREQS, t1, ts, RTOL, ATOL))
    ys_s, steps_s, nfev_s, nlu_s = sc.value
    rss_s = peak_rss_mb()
    print(f"(ii) scipy Radau loop: {sc.best:.2f} s, {steps_s.sum()} steps", flush=True)

    err = {k: rel_error(v, ref) for k, v in
           (("batched", ys_b), ("loop", ys_l), ("scipy", ys_s))}
    diff_bs = float(np.max(np.abs(ys_b - ys_s) / np.max(np.abs(ref), axis=1, keepdims=True)))
    diff_bl = float(np.max(np.abs(ys_b - ys_l) / np.max(np.abs(ref), axis=1, keepdims=True)))
    methods = {
        "tendax_batched": dict(cold_s=cold.best, warm=warm.as_dict(),
                               steps_per_freq=steps_b.tolist(),
                               lockstep_steps=int(steps_b.max()),
                               peak_rss_mb_after=rss_b, rel_error_vs_ref=err["batched"]),
        "tendax_loop": dict(cold_s=cold_l.best, warm=warm_l.as_dict(),
                            steps_per_freq=steps_l.tolist(), peak_rss_mb_after=rss_l,
                            rel_error_vs_ref=err["loop"]),
        "scipy_radau_loop": dict(cold_s=sc.best, warm=sc.as_dict(),
                                 steps_per_freq=steps_s.tolist(), nfev=nfev_s, nlu=nlu_s,
                                 peak_rss_mb_after=rss_s, rel_error_vs_ref=err["scipy"]),
    }
    ratios = {
        "scipy_over_batched_warm": sc.best / warm.best,
        "scipy_over_batched_cold": sc.best / cold.best,
        "loop_warm_over_batched_warm": warm_l.best / warm.best,
        "scipy_over_loop_warm": sc.best / warm_l.best,
    }
    results.update(methods=methods, ratios=ratios,
                   max_rel_difference=dict(batched_vs_scipy=diff_bs,
                                           batched_vs_loop=diff_bl))

    # Batch growth: frequency x E.
    ts_sc = np.linspace(0.0, scaling_t1, int(round(10 * scaling_t1)) + 1)
    fn_p = batched_fn(solver, vmap_params=True)
    scaling = []
    for n in batches:
        n_e = n // FREQS.size
        es = np.linspace(15e6, 25e6, n_e) if n_e > 1 else np.array([20e6])
        f_all = np.tile(FREQS, n_e)
        p_all = StringParams(E=jnp.asarray(np.repeat(es, FREQS.size)))
        p_all = jax.tree_util.tree_map(
            lambda x, n=n: jnp.broadcast_to(jnp.asarray(x, dtype=float), (n,)), p_all)
        c, w, _, st = run_batched(fn_p, p_all, f_all, scaling_t1, ts_sc,
                                  reps if n <= 192 else 1)
        row = dict(batch=n, cold_s=c.best, warm_s=w.best, lockstep_steps=int(st.max()),
                   total_steps=int(st.sum()), ms_per_trajectory=w.best / n * 1e3,
                   us_per_member_step=w.best / (n * st.max()) * 1e6,
                   lockstep_efficiency=float(st.sum() / (n * st.max())),
                   peak_rss_mb_after=peak_rss_mb())
        scaling.append(row)
        print(f"batch {n:4d}: warm {w.best:7.2f} s, {row['ms_per_trajectory']:.1f} ms per "
              f"trajectory, lock-step {st.max()}", flush=True)
    results["scaling"] = dict(t1=scaling_t1, rows=scaling)

    if args.levers:
        lt1 = 2.0 if args.quick else 10.0
        lts = np.linspace(0.0, lt1, int(round(10 * lt1)) + 1)
        print(f"levers (12 frequencies x {lt1:g} s):", flush=True)
        results["levers"] = dict(t1=lt1, rows=run_levers(params, lt1, lts, reps))

    results["load_average_end"] = load_average()
    table = make_table(results)
    write_results("string_sweep", results, table)
    print(table)


def make_table(r) -> str:
    m, w = r["methods"], r["workload"]
    out = [f"### String-model sweep: 12 frequencies x {w['t1']:g} s "
           f"(rtol {w['rtol']:g}, atol {w['atol']:g}, {w['solver']})\n",
           f"Load average at start {r['load_average_start']}, end "
           f"{r['load_average_end']} (2 shared cores); warm = best of {w['reps']}.\n"]
    rows = []
    for key, label in (("tendax_batched", "tendax batched (one jit(vmap))"),
                       ("tendax_loop", "tendax loop, compiled once"),
                       ("scipy_radau_loop", "scipy Radau loop (analytic jac)")):
        d = m[key]
        e = d["rel_error_vs_ref"]
        rows.append([label, d["cold_s"], d["warm"]["best_s"], int(sum(d["steps_per_freq"])),
                     max(d["steps_per_freq"]), d["peak_rss_mb_after"],
                     f"{max(e[:2]):.1e} / {max(e):.1e}"])
    out.append(markdown_table(
        ["method", "cold (s)", "warm (s)", "steps (sum)", "steps (max)",
         "peak RSS after (MiB)", "error vs Radau 1e-11: X1,X2 / all"], rows))
    ra = r["ratios"]
    out.append(f"\nscipy / tendax batched: **{ra['scipy_over_batched_warm']:.1f}x** warm, "
               f"**{ra['scipy_over_batched_cold']:.1f}x** cold; tendax loop / batched: "
               f"{ra['loop_warm_over_batched_warm']:.2f}x. Largest difference batched vs "
               f"scipy: {r['max_rel_difference']['batched_vs_scipy']:.1e} of the "
               "amplitude.\n")
    sc = r["scaling"]
    out.append(f"\nBatch growth (frequency x E, {sc['t1']:g} s each):\n\n")
    out.append(markdown_table(
        ["trajectories", "cold (s)", "warm (s)", "ms / trajectory", "us / member-step",
         "lock-step steps", "lock-step efficiency"],
        [[x["batch"], x["cold_s"], x["warm_s"], x["ms_per_trajectory"],
          x["us_per_member_step"], x["lockstep_steps"], x["lockstep_efficiency"]]
         for x in sc["rows"]]))
    if "levers" in r:
        lv = r["levers"]
        out.append(f"\nSolver levers (12 frequencies x {lv['t1']:g} s, one jit(vmap)):\n\n")
        out.append(markdown_table(
            ["setting", "warm (s)", "lock-step steps", "us / lock-step step",
             "error X1,X2"],
            [[x["name"], x["warm_s"], x["lockstep_steps"], x["us_per_lockstep_step"],
              f"{max(x['rel_error'][:2]):.1e}"] for x in lv["rows"]]))
    return "".join(out)


if __name__ == "__main__":
    main()
