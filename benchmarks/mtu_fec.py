"""Benchmark: a 1000-point grid of fixed-end contractions [M12 §3.3] in one batched call.

Grid `F_max x eta_t x r_a` (10 x 10 x 10 by default) around the cat soleus, the
multiscale tendon (its force table built per member inside the same call), the
paper's tetanus, `t1 = 1 s`, 1001 save points. Compared in one run against

- a loop of the independent scipy reference (`tests/test_mtu_reference.scipy_fec`:
  `solve_ivp` Radau + `brentq` for `l'`) at the same `rtol`/`atol`, over an evenly
  spaced subset of the grid (`--n-ref`, default 20) and extrapolated to the grid;
  the reference's tendon law (one `stress_strain` per `r_a`) is built beforehand and
  not timed;
- a Python loop of the jitted single-member `fixed_end_contraction` (same subset).

Reports cold (compile + run) and warm wall times of the batched call, the per-member
costs, the ratios, and the largest force difference to the reference (relative to
the member's peak force). Writes `benchmarks/results/mtu_fec.json` and `.md`.

Run from the repository root: `python benchmarks/mtu_fec.py [--quick]`.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
from _common import block, machine_info, markdown_table, time_call, write_results

import tendax
from tendax.mtu import fixed_end_contraction

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from test_mtu_reference import multiscale_tendon_force, scipy_fec  # noqa: E402


def grid(n: int):
    """`n^3` members: F_max 25-45 N, eta_t 2-6 N s/m ([M12] Fig. 3b), r_a 0.05-0.09."""
    F = np.linspace(25.0, 45.0, n)
    eta = np.linspace(2.0, 6.0, n)
    ra = np.linspace(0.05, 0.09, n)
    FF, EE, RR = np.meshgrid(F, eta, ra, indexing="ij")
    return FF.ravel(), EE.ravel(), RR.ravel()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10, help="points per axis (grid n^3)")
    ap.add_argument("--n-ref", type=int, default=20, help="members looped in scipy/jax")
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--atol", type=float, default=1e-10)
    ap.add_argument("--quick", action="store_true", help="n = 4, n_ref = 4 (smoke run)")
    args = ap.parse_args(argv)
    if args.quick:
        args.n, args.n_ref = 4, 4
    rtol, atol = args.rtol, args.atol
    F, E, R = grid(args.n)
    size = F.size
    ts = jnp.linspace(0.0, 1.0, 1001)

    def one(F_max, eta_t, r_a):
        res = fixed_end_contraction(
            tendax.MuscleParams(F_max=F_max),
            tendax.TendonParams.cat_soleus(eta_t=eta_t, r_a=r_a),
            ts=ts, rtol=rtol, atol=atol,
        )
        return res.tendon_force, res.num_steps

    batched = jax.jit(jax.vmap(one))
    args_j = (jnp.asarray(F), jnp.asarray(E), jnp.asarray(R))
    cold = time_call(lambda: block(batched(*args_j)))
    warm = time_call(lambda: block(batched(*args_j)), repeat=2)
    forces, steps = (np.asarray(x) for x in warm.value)

    pick = np.unique(np.linspace(0, size - 1, args.n_ref).round().astype(int))
    single = jax.jit(one)
    block(single(F[0], E[0], R[0]))  # compile outside the timing
    t0 = time.perf_counter()
    for i in pick:
        block(single(F[i], E[i], R[i]))
    jax_loop_each = (time.perf_counter() - t0) / pick.size

    laws = {}
    t0 = time.perf_counter()
    for r in np.unique(R[pick]):
        laws[float(r)] = multiscale_tendon_force(tendax.TendonParams.cat_soleus(r_a=r))
    law_s = time.perf_counter() - t0
    ref_s, diffs = 0.0, []
    for i in pick:
        muscle = tendax.MuscleParams(F_max=float(F[i]))
        tendon = tendax.TendonParams.cat_soleus(eta_t=float(E[i]), r_a=float(R[i]))
        t0 = time.perf_counter()
        ref = scipy_fec(muscle, tendon, laws[float(R[i])], np.asarray(ts), rtol=rtol,
                        atol=atol)
        ref_s += time.perf_counter() - t0
        diffs.append(float(np.max(np.abs(forces[i] - ref["force"]))
                           / np.max(ref["force"])))
    ref_each = ref_s / pick.size

    results = {
        "grid": {"n_per_axis": args.n, "members": size, "F_max_N": [F.min(), F.max()],
                 "eta_t_Ns_per_m": [E.min(), E.max()], "r_a": [R.min(), R.max()]},
        "rtol": rtol, "atol": atol, "n_ref": int(pick.size),
        "batched_cold_s": cold.best, "batched_warm": warm.as_dict(),
        "batched_per_member_ms": 1e3 * warm.best / size,
        "steps_per_member": {"min": int(steps.min()), "median": float(np.median(steps)),
                             "max": int(steps.max())},
        "jax_loop_per_member_s": jax_loop_each,
        "scipy_per_member_s": ref_each, "scipy_law_setup_s": law_s,
        "scipy_loop_extrapolated_s": ref_each * size,
        "jax_loop_extrapolated_s": jax_loop_each * size,
        "speedup_vs_scipy_loop": ref_each * size / warm.best,
        "speedup_vs_jax_loop": jax_loop_each * size / warm.best,
        "max_rel_force_diff_vs_scipy": max(diffs),
        "machine": machine_info(),
    }
    rows = [
        ["batched jit(vmap), warm", f"{size}", warm.best, 1e3 * warm.best / size, 1.0],
        ["batched jit(vmap), cold (compile + run)", f"{size}", cold.best,
         1e3 * cold.best / size, cold.best / warm.best],
        [f"loop of jitted single solves (timed on {pick.size})", f"{size} (extrap.)",
         jax_loop_each * size, 1e3 * jax_loop_each, jax_loop_each * size / warm.best],
        [f"loop of scipy Radau + brentq (timed on {pick.size})", f"{size} (extrap.)",
         ref_each * size, 1e3 * ref_each, ref_each * size / warm.best],
    ]
    table = markdown_table(["method", "members", "wall (s)", "per member (ms)",
                            "time / batched warm"], rows)
    table += (f"\nGrid F_max {F.min():g}-{F.max():g} N x eta_t {E.min():g}-{E.max():g} "
              f"N s/m x r_a {R.min():g}-{R.max():g} (multiscale tendon, tetanus, "
              f"t1 = 1 s), rtol {rtol:g}, atol {atol:g}; steps per member "
              f"{steps.min()}-{steps.max()}. Largest force difference to the scipy "
              f"reference: {max(diffs):.2e} of the peak force. Load average "
              f"{results['machine'].get('load_average')} on "
              f"{results['machine'].get('cpu_count')} cores.\n")
    if not args.quick:  # a smoke run does not overwrite the recorded results
        write_results("mtu_fec", results, table)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
