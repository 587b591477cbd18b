"""Benchmark: force-controlled load cycles of the damaged tendon (`docs/tendon.md`, "A
force-controlled cycle").

For N parameter sets around the human patellar tendon with Weibull fibril failure (the
sets of `benchmarks/tendon_damage.py`, fixed seed), one batched, jitted tendax call of
`damage_force_cycle` gives the strain and damage at 41 samples of a load–unload–reload
force cycle to 80 % and then 90 % of each set's peak force. Baseline in the same run, the
strongest plain-scipy route: per set one `solve_ivp` (DOP853, dense output) of the same
strain ODE in (sigma_f, H, eps_c), the peak by a scan and `minimize_scalar` (bounded) on
the dense solution, then per sample `brentq` for the largest strain so far and for the
strain on the damaged elastic branch. Both against a tight reference (the scipy route at rtol 1e-12,
brentq xtol 1e-15), as the largest relative strain error; scipy timed at the loosest rtol
whose error is at most tendax's (matched accuracy). Cold (compile + run) and warm wall
times, per-set costs, ratios scipy / tendax. Writes
`benchmarks/results/tendon_force_cycle.json` and `.md`.

Run from the repository root: `python benchmarks/tendon_force_cycle.py [--quick]`.
"""

from __future__ import annotations

import argparse

import jax
import numpy as np
from _common import block, machine_info, markdown_table, time_call, write_results
from scipy import integrate, optimize, stats
from tendon_curves import _fiber
from tendon_damage import SHAPE, parameter_sets

import tendax  # noqa: F401  (float64)
from tendax.tendon import TendonParams, WeibullFailure, damage_force_cycle

M = 41
TS = np.linspace(0.0, 4.0, M)
SHAPE_OF_CYCLE = np.interp(TS, [0, 1, 2, 3, 4], [0.0, 0.8, 0.0, 0.9, 0.0])  # x peak force
SCIPY_RTOLS = (1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10)


def scipy_cycle(p, force, rtol, xtol=1e-13):
    """Strains at the forces: dense DOP853 solve, bounded peak search, brentq per sample."""

    def rhs(e, y):
        E_f, cos, lam = _fiber(p, e, y[1])
        ratio = E_f / p["E_hat"]
        return [E_f, -y[1] * ratio * lam, ratio * cos]

    top = 0.3  # past every set's peak (the toe alone reaches pi^2 r_a^2 = 8 %)
    sol = integrate.solve_ivp(rhs, (0, top), [0.0, p["r_a"] * p["L_o"], 0.0],
                              method="DOP853", rtol=rtol, atol=[1e-6, 1e-22, 1e-16],
                              dense_output=True).sol
    weibull = stats.weibull_min(SHAPE, scale=p["scale"])
    m = (1 - p["V_f"]) * p["E_m"]

    def branch(e, S):
        return p["A_t"] * (p["V_f"] * S * sol(e)[0] + m * e)

    def virgin(e):
        return branch(e, weibull.sf(sol(e)[2]))

    # A coarse scan brackets the peak (past rupture the matrix alone rises again), the
    # bounded search refines it.
    grid = np.linspace(0.0, top, 301)
    k = int(np.argmax([virgin(e) for e in grid]))
    e_pk = optimize.minimize_scalar(lambda e: -virgin(e), bounds=(grid[k - 1], grid[k + 1]),
                                    method="bounded", options={"xatol": 1e-12}).x
    out, f_max, e_max, S = [], 0.0, 0.0, 1.0
    for F in force:
        if F > f_max:
            f_max = F
            e_max = optimize.brentq(lambda e, F=F: virgin(e) - F, 0.0, e_pk, xtol=xtol)
            S = weibull.sf(sol(e_max)[2])
        out.append(0.0 if F <= 0 else e_max if F == f_max else optimize.brentq(
            lambda e, F=F, S=S: branch(e, S) - F, 0.0, e_max, xtol=xtol))
    return np.array(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,16,64")
    ap.add_argument("--rtol", type=float, default=1e-10)
    ap.add_argument("--repeat", type=int, default=3, help="warm repeats (best reported)")
    ap.add_argument("--quick", action="store_true", help="sizes 1,4 (smoke run)")
    args = ap.parse_args(argv)
    sizes = [1, 4] if args.quick else [int(s) for s in args.sizes.split(",")]
    rtol, atol = args.rtol, args.rtol * 1e-2

    def run(p, f, force):
        return damage_force_cycle(p, f, force, TS, rtol=rtol, atol=atol).eps

    fn = jax.jit(jax.vmap(run, in_axes=(0, 0, 0)))
    base = TendonParams.human_patellar(eta_t=0.0)
    fixed = {k: float(getattr(base, k)) for k in ("L_o", "E_m", "x_o", "A_t")}
    rows, results = [], {"rtol": rtol, "samples": M, "sizes": {},
                         "reference": "scipy DOP853 rtol 1e-12 + brentq xtol 1e-15"}
    for n in sizes:
        sets = parameter_sets(n)
        params = TendonParams.human_patellar(
            eta_t=0.0, **{k: v for k, v in sets.items() if k != "scale"})
        failure = WeibullFailure(scale=sets["scale"], shape=SHAPE)
        peaks = np.asarray(damage_force_cycle(params, failure, np.zeros(M), TS).peak_force)
        # Every field batched, so one vmap maps tendon, failure and force cycle together.
        params, failure = jax.tree.map(lambda v, n=n: np.broadcast_to(v, (n,)), (params, failure))
        forces = peaks[:, None] * SHAPE_OF_CYCLE[None, :]

        def batched(params=params, failure=failure, forces=forces):
            return block(fn(params, failure, forces))

        cold = time_call(batched, repeat=1)
        warm = time_call(batched, repeat=args.repeat)
        got = np.asarray(warm.value)
        members = [{**fixed, **{k: float(v[i]) for k, v in sets.items()}} for i in range(n)]
        ref = np.stack([scipy_cycle(p, forces[i], 1e-12, 1e-15) for i, p in enumerate(members)])
        scale = np.max(np.abs(ref), axis=1, keepdims=True)

        def error(eps, ref=ref, scale=scale):
            return float(np.max(np.abs(np.asarray(eps) - ref) / scale))

        def loop(tol, members=members, forces=forces):
            return np.stack([scipy_cycle(p, forces[i], tol) for i, p in enumerate(members)])

        err_tendax = error(got)
        matched = next((tol for tol in SCIPY_RTOLS if error(loop(tol)) <= err_tendax), rtol)
        scipy_t = time_call(lambda tol=matched: loop(tol), repeat=1)
        r = {"tendax_cold_s": cold.best, "tendax_warm_s": warm.best,
             "scipy_rtol_matched": matched, "scipy_loop_s": scipy_t.best,
             "ratio_scipy_over_warm": scipy_t.best / warm.best,
             "ratio_scipy_over_cold": scipy_t.best / cold.best,
             "tendax_max_rel_err": err_tendax, "scipy_max_rel_err": error(scipy_t.value)}
        results["sizes"][str(n)] = r
        rows.append([n, r["tendax_cold_s"], r["tendax_warm_s"], 1e3 * r["tendax_warm_s"] / n,
                     f"{matched:g}", r["scipy_loop_s"], 1e3 * r["scipy_loop_s"] / n,
                     r["ratio_scipy_over_warm"], r["ratio_scipy_over_cold"], err_tendax,
                     r["scipy_max_rel_err"]])
        print(f"n={n:4d} cold {cold.best:7.2f} s warm {warm.best:8.4f} s scipy "
              f"{scipy_t.best:7.2f} s (rtol {matched:g}) ratio "
              f"{r['ratio_scipy_over_warm']:6.1f} err tendax {err_tendax:.1e} scipy "
              f"{r['scipy_max_rel_err']:.1e}", flush=True)
    header = ["sets", "tendax cold (s)", "tendax warm (s)", "warm per set (ms)",
              "scipy rtol (matched)", "scipy loop (s)", "scipy per set (ms)",
              "scipy / warm", "scipy / cold", "tendax err", "scipy err"]
    info = machine_info()
    table = (f"Force-controlled cycles (damage_force_cycle, {M} samples per set, to 80 % then "
             f"90 % of each set's peak force; tendax rtol {rtol:g}, scipy at the matched "
             f"error; strain errors against {results['reference']}, relative to each set's "
             f"largest strain); {info['cpu_count']} CPUs, load {info.get('load_average')}"
             "\n\n" + markdown_table(header, rows))
    path = write_results("tendon_force_cycle" + ("_quick" if args.quick else ""),
                         {**results, "machine": info}, table)
    print(table)
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
