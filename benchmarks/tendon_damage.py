"""Benchmark: rupture curves of the damaged multiscale tendon (`docs/tendon.md`, "Damage,
yield and rupture").

For N parameter sets around the human patellar tendon (`V_f` 0.35-0.65, `r_a`
0.05-0.09, `r_f` 6-14 µm, `Ê` 1.5-3.5 GPa) and Weibull fibril failure (scale 4-6 %,
shape 6), drawn with a fixed seed, one batched, jitted tendax call computes the
loading path to complete rupture, `damage_curve` on 200 strains (0-15 %): stress and
damage. Baseline in the same run: a Python loop of scipy `solve_ivp` (DOP853) on the
same strain ODE in (sigma_f, H, eps_c) (the averages from the elliptic closed forms of
`benchmarks/tendon_curves.py`), then the damage integral `D = int_0^eps_c p(u) du` of
each tendon (`scipy.stats.weibull_min.cdf`, the Weibull integral in closed form). Both
are measured against a tight reference (scipy DOP853 at rtol 1e-13), relative to each
set's peak stress; the scipy loop is timed at the loosest rtol whose error is at most
tendax's at `--rtol` (matched accuracy), and also at `--rtol` itself. Reports cold
(compile + run) and warm wall times, per-set costs and the ratios scipy / tendax.
Writes `benchmarks/results/tendon_damage.json` and `.md`.

Run from the repository root: `python benchmarks/tendon_damage.py [--quick]`.
"""

from __future__ import annotations

import argparse

import jax
import numpy as np
from _common import block, machine_info, markdown_table, time_call, write_results
from scipy import integrate, stats
from tendon_curves import _fiber

import tendax  # noqa: F401  (float64)
from tendax.tendon import TendonParams, WeibullFailure, damage_curve

EPS = np.linspace(0.0, 0.15, 200)
SHAPE = 6.0
#: scipy tolerances tried, loosest first, for the one that matches tendax's error.
SCIPY_RTOLS = (1e-6, 3e-7, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10, 3e-11, 1e-11)


def parameter_sets(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "V_f": rng.uniform(0.35, 0.65, n), "r_a": rng.uniform(0.05, 0.09, n),
        "r_f": rng.uniform(6e-6, 14e-6, n), "E_hat": rng.uniform(1.5e9, 3.5e9, n),
        "scale": rng.uniform(0.04, 0.06, n),
    }


def scipy_rupture_curve(p, eps, rtol):
    """`(sigma_t, D)` at `eps`: the strain ODE in (sigma_f, H, eps_c) with scipy DOP853,
    then the Weibull damage integral at each collagen strain."""

    def rhs(e, y):
        E_f, cos, lam = _fiber(p, e, y[1])
        ratio = E_f / p["E_hat"]
        return [E_f, -y[1] * ratio * lam, ratio * cos]

    sol = integrate.solve_ivp(rhs, (0, eps[-1]), [0.0, p["r_a"] * p["L_o"], 0.0],
                              method="DOP853", t_eval=eps, rtol=rtol,
                              atol=[1e-6, 1e-22, 1e-16])
    sigma_f, eps_c = sol.y[0], sol.y[2]
    D = stats.weibull_min.cdf(eps_c, SHAPE, scale=p["scale"])
    return p["V_f"] * (1 - D) * sigma_f + (1 - p["V_f"]) * p["E_m"] * eps, D


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,64,256")
    ap.add_argument("--rtol", type=float, default=1e-10)
    ap.add_argument("--repeat", type=int, default=3, help="warm repeats (best reported)")
    ap.add_argument("--quick", action="store_true", help="sizes 1,8 (smoke run)")
    args = ap.parse_args(argv)
    sizes = [1, 8] if args.quick else [int(s) for s in args.sizes.split(",")]
    rtol, atol = args.rtol, args.rtol * 1e-2

    fn = jax.jit(lambda p, f: damage_curve(p, f, EPS, rtol=rtol, atol=atol).sigma_t)
    base = TendonParams.human_patellar()
    fixed = {k: float(getattr(base, k)) for k in ("L_o", "E_m", "x_o", "A_t")}
    rows, results = [], {"rtol": rtol, "n_eps": EPS.size, "eps_max": EPS[-1],
                         "reference": "scipy DOP853 at rtol 1e-13", "sizes": {}}
    for n in sizes:
        sets = parameter_sets(n)
        params = TendonParams.human_patellar(**{k: v for k, v in sets.items() if k != "scale"})
        failure = WeibullFailure(scale=sets["scale"], shape=SHAPE)

        def batched(params=params, failure=failure):
            return block(fn(params, failure))

        cold = time_call(batched, repeat=1)
        warm = time_call(batched, repeat=args.repeat)
        got = np.asarray(warm.value).reshape(n, -1)
        members = [{**fixed, **{k: float(v[i]) for k, v in sets.items()}} for i in range(n)]
        tight = [scipy_rupture_curve(p, EPS, 1e-13) for p in members]
        ref = np.stack([t[0] for t in tight])
        peak = np.max(np.abs(ref), axis=1, keepdims=True)

        def error(curves, ref=ref, peak=peak):
            return float(np.max(np.abs(np.stack(curves) - ref) / peak))

        def loop(tol, members=members):
            return [scipy_rupture_curve(p, EPS, tol)[0] for p in members]

        err_tendax = error(got)
        # Matched accuracy: the loosest scipy rtol whose error is at most tendax's.
        matched = next((tol for tol in SCIPY_RTOLS if error(loop(tol)) <= err_tendax), rtol)
        scipy_t = time_call(lambda tol=matched: loop(tol), repeat=1)
        same_t = time_call(lambda: loop(rtol), repeat=1)
        r = {"tendax_cold_s": cold.best, "tendax_warm_s": warm.best,
             "scipy_rtol_matched": matched, "scipy_loop_s": scipy_t.best,
             "scipy_loop_same_rtol_s": same_t.best,
             "ratio_scipy_over_warm": scipy_t.best / warm.best,
             "ratio_scipy_over_cold": scipy_t.best / cold.best,
             "ratio_scipy_same_rtol_over_warm": same_t.best / warm.best,
             "tendax_max_rel_err": err_tendax, "scipy_max_rel_err": error(scipy_t.value),
             "scipy_same_rtol_max_rel_err": error(same_t.value),
             "min_damage_at_eps_max": float(np.min([t[1][-1] for t in tight]))}
        results["sizes"][str(n)] = r
        rows.append([n, r["tendax_cold_s"], r["tendax_warm_s"], 1e3 * r["tendax_warm_s"] / n,
                     f"{matched:g}", r["scipy_loop_s"], 1e3 * r["scipy_loop_s"] / n,
                     r["ratio_scipy_over_warm"], r["ratio_scipy_over_cold"], err_tendax,
                     r["scipy_max_rel_err"], r["ratio_scipy_same_rtol_over_warm"]])
        print(f"n={n:5d} cold {r['tendax_cold_s']:8.3f} s  warm {r['tendax_warm_s']:8.4f} s  "
              f"scipy {r['scipy_loop_s']:8.3f} s (rtol {matched:g})  "
              f"ratio {r['ratio_scipy_over_warm']:7.1f}  err tendax {err_tendax:.1e} "
              f"scipy {r['scipy_max_rel_err']:.1e}", flush=True)
    header = ["sets", "tendax cold (s)", "tendax warm (s)", "warm per set (ms)",
              "scipy rtol (matched)", "scipy loop (s)", "scipy per set (ms)",
              "scipy / warm", "scipy / cold", "tendax err", "scipy err",
              f"scipy at rtol {rtol:g} / warm"]
    info = machine_info()
    table = (f"Rupture curves (damage_curve, {EPS.size} strains 0-{100 * EPS[-1]:g} % per "
             f"set; tendax rtol {rtol:g}, scipy at the matched error; errors against scipy "
             f"DOP853 at rtol 1e-13, relative to each set's peak stress); "
             f"{info['cpu_count']} CPUs, load "
             f"{info.get('load_average')}\n\n" + markdown_table(header, rows))
    path = write_results("tendon_damage" + ("_quick" if args.quick else ""),
                         {**results, "machine": info}, table)
    print(table)
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
