"""Benchmark: stress-strain and force-stiffness curves of the multiscale tendon [M12 §2].

For 1, 100 and 1000 parameter sets around the cat soleus (`V_f` 0.25-0.65, `r_f`
2-6 µm, `r_a` 0.05-0.09, `Ê` 0.5-2 GPa, drawn with a fixed seed), one batched,
jitted tendax call computes the stress-strain curve (101 strains, 0-10 %) and another
the force-stiffness curve (101 forces, 0-10 N, [M12] Fig. 2). Baseline in the same
run: a Python loop of scipy `solve_ivp` (DOP853) on the same equations (docs/tendon.md,
averages from the elliptic closed forms), at the same `rtol`. Reports cold (compile +
run) and warm wall times, per-set costs, the ratio scipy / tendax, and the largest
difference (relative to each set's peak stress or stiffness). Writes
`benchmarks/results/tendon_curves.json` and `.md`.

Run from the repository root: `python benchmarks/tendon_curves.py [--quick]`.
"""

from __future__ import annotations

import argparse

import jax
import numpy as np
from _common import block, machine_info, markdown_table, time_call, write_results
from scipy import integrate, special

import tendax  # noqa: F401  (float64)
from tendax.tendon import TendonParams, force_stiffness, stress_strain

EPS = np.linspace(0.0, 0.10, 101)
FORCES = np.linspace(0.0, 10.0, 101)


def parameter_sets(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "V_f": rng.uniform(0.25, 0.65, n), "r_f": rng.uniform(2e-6, 6e-6, n),
        "r_a": rng.uniform(0.05, 0.09, n), "E_hat": rng.uniform(0.5e9, 2e9, n),
    }


def _averages(H, L):
    m = -((2 * np.pi * H / L) ** 2)
    E, K = special.ellipe(m), special.ellipk(m)
    if abs(m) < 1e-3:  # series: no 1/m cancellation for a nearly straight fiber
        i_f = np.pi / 4 - m * np.pi / 32 - m**2 * np.pi / 256 - 5 * m**3 * np.pi / 4096
    else:
        i_f = E - ((1 - m) * K + (2 * m - 1) * E) / (3 * m)
    cos = np.pi / (2 * E)
    return cos, cos * 2 / np.pi * K, H**2 * i_f / E


def _fiber(p, e, H):
    L_c = p["L_o"] * (1 + e)
    cos, cos2, f2 = _averages(H, L_c)
    E_f = p["E_hat"] * cos / (cos2 + 4 * f2 / p["r_f"] ** 2)
    return E_f, cos, (L_c / (np.pi * p["r_f"])) ** 2


def scipy_stress_strain(p, eps, rtol):
    """sigma_t at `eps`: the strain ODE in (sigma_f, H) with scipy DOP853."""

    def rhs(e, y):
        E_f, _, lam = _fiber(p, e, y[1])
        return [E_f, -y[1] * E_f / p["E_hat"] * lam]

    sol = integrate.solve_ivp(rhs, (0, eps[-1]), [0.0, p["r_a"] * p["L_o"]], method="DOP853",
                              t_eval=eps, rtol=rtol, atol=[1e-6, 1e-22])
    return p["V_f"] * sol.y[0] + (1 - p["V_f"]) * p["E_m"] * eps


def scipy_force_stiffness(p, forces, rtol):
    """k_t at `forces`: the same ODE with sigma_t as independent variable."""
    matrix = (1 - p["V_f"]) * p["E_m"]

    def E_t(e, H):
        return p["V_f"] * _fiber(p, e, H)[0] + matrix

    def rhs(s, z):
        e, H = z
        E_f, _, lam = _fiber(p, e, H)
        et = p["V_f"] * E_f + matrix
        return [1 / et, -H * E_f / p["E_hat"] * lam / et]

    sig = forces / p["A_t"]
    sol = integrate.solve_ivp(rhs, (0, sig[-1]), [0.0, p["r_a"] * p["L_o"]], method="DOP853",
                              t_eval=sig, rtol=rtol, atol=[1e-16, 1e-22])
    return np.array([E_t(e, H) for e, H in sol.y.T]) * p["A_t"] / p["x_o"]


def measure(fn, ref_fn, grid, params, sets, fixed, rtol, repeat) -> dict:
    """Time the batched tendax call (cold, warm) and the scipy loop; compare them."""
    n = len(next(iter(sets.values())))
    cold = time_call(lambda: block(fn(params)), repeat=1)
    warm = time_call(lambda: block(fn(params)), repeat=repeat)
    got = np.asarray(warm.value).reshape(n, -1)
    members = [{**fixed, **{k: float(v[i]) for k, v in sets.items()}} for i in range(n)]
    scipy_t = time_call(lambda: [ref_fn(p, grid, rtol) for p in members], repeat=1)
    ref = np.stack(scipy_t.value)
    diff = np.max(np.abs(got - ref) / np.max(np.abs(ref), axis=1, keepdims=True))
    return {"tendax_cold_s": cold.best, "tendax_warm_s": warm.best,
            "scipy_loop_s": scipy_t.best, "ratio_scipy_over_warm": scipy_t.best / warm.best,
            "ratio_scipy_over_cold": scipy_t.best / cold.best, "max_rel_diff": float(diff)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,100,1000")
    ap.add_argument("--rtol", type=float, default=1e-10)
    ap.add_argument("--repeat", type=int, default=3, help="warm repeats (best reported)")
    ap.add_argument("--quick", action="store_true", help="sizes 1,10 (smoke run)")
    args = ap.parse_args(argv)
    sizes = [1, 10] if args.quick else [int(s) for s in args.sizes.split(",")]
    rtol, atol = args.rtol, args.rtol * 1e-2

    ss_fn = jax.jit(lambda p: stress_strain(p, EPS, rtol=rtol, atol=atol).sigma_t)
    fs_fn = jax.jit(lambda p: force_stiffness(p, FORCES, rtol=rtol, atol=atol))
    base = TendonParams.cat_soleus()
    fixed = {k: float(getattr(base, k)) for k in ("L_o", "E_m", "x_o", "A_t")}
    rows, results = [], {"rtol": rtol, "n_eps": EPS.size, "n_forces": FORCES.size,
                         "sizes": {}}
    for n in sizes:
        sets = parameter_sets(n)
        params = TendonParams.cat_soleus(**sets)
        record = {}
        for kind, fn, ref_fn, grid in (("stress_strain", ss_fn, scipy_stress_strain, EPS),
                                       ("force_stiffness", fs_fn, scipy_force_stiffness,
                                        FORCES)):
            record[kind] = measure(fn, ref_fn, grid, params, sets, fixed, rtol, args.repeat)
            r = record[kind]
            rows.append([kind, n, r["tendax_cold_s"], r["tendax_warm_s"],
                         1e3 * r["tendax_warm_s"] / n, r["scipy_loop_s"],
                         1e3 * r["scipy_loop_s"] / n, r["ratio_scipy_over_warm"],
                         r["max_rel_diff"]])
            print(f"{kind:16s} n={n:5d} cold {r['tendax_cold_s']:8.3f} s  warm "
                  f"{r['tendax_warm_s']:8.4f} s  scipy {r['scipy_loop_s']:8.3f} s  ratio "
                  f"{r['ratio_scipy_over_warm']:7.1f}  max rel diff {r['max_rel_diff']:.2e}",
                  flush=True)
        results["sizes"][str(n)] = record
    header = ["curve", "sets", "tendax cold (s)", "tendax warm (s)", "warm per set (ms)",
              "scipy loop (s)", "scipy per set (ms)", "scipy / warm", "max rel diff"]
    info = machine_info()
    table = (f"Tendon curves ({EPS.size} strains / {FORCES.size} forces per set, rtol "
             f"{rtol:g}); {info['cpu_count']} CPUs, load {info.get('load_average')}\n\n"
             + markdown_table(header, rows))
    path = write_results("tendon_curves" + ("_quick" if args.quick else ""),
                         {**results, "machine": info}, table)
    print(table)
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
