"""Benchmark: 1000 isokinetic contractions of a DeGroote–Fregly MTU, tendax vs OpenSim.

Grid `speed x F_max x alpha_opt` (10 x 10 x 10 by default): ramps from -0.1 to +0.1 m/s
(shortening to stretch), F_max 500-1500 N, pennation 0-0.4 rad; OpenSim's default
`DeGrooteFregly2016Muscle` otherwise (l_opt 0.1 m, l_s 0.2 m, a_0 0.02), excitation 1,
0.3 s, 16 save points. Compared in one run:

- tendax: one batched `tendax.mtu.simulate_contraction` call over the whole grid
  (cold = compile + run, warm = best of 2);
- OpenSim 4.6: a loop of `opensim.Manager` simulations (the model of
  `tests/test_opensim_crosscheck.py`: a prescribed slider), at integrator accuracy
  `--osim-accuracy`, timed on an evenly spaced subset (`--n-ref`, default 20) and
  **extrapolated** to the grid (model building and `initSystem` included: a user's
  loop pays them too).

Same accuracy: the largest tendon-force difference between the two on the subset is
reported (relative to each member's peak force). Writes
`benchmarks/results/opensim_grid.json` and `.md`.

`--muscle thelen` runs the same grid with OpenSim's `Thelen2003Muscle` (and tendax's
`ThelenParams` + `ThelenTendon`); OpenSim then starts from tendax's initial fiber length
(its Thelen initialisation splits the MTU velocity by a stiffness heuristic, tendax's
keeps the tendon still, `docs/mtu.md#how-tendax-solves-it-and-the-choice-made`) and the
results go to `opensim_grid_thelen.{json,md}`.

Run from the repository root: `python benchmarks/opensim_grid.py [--quick] [--muscle thelen]`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _common import block, machine_info, markdown_table, time_call, write_results

from tendax.mtu import (
    DeGrooteTendon,
    Isokinetic,
    MuscleTendonUnit,
    ThelenTendon,
    simulate_contraction,
)
from tendax.muscle import DeGrooteParams, ThelenParams

OSIM_CLASS = {"degroote": "DeGrooteFregly2016Muscle", "thelen": "Thelen2003Muscle"}

T1 = 0.3
L_MT0 = 0.3
A_0 = 0.02

ROOT = Path(__file__).resolve().parents[1]


def grid(n: int):
    """`n^3` members: speed -0.1..0.1 m/s, F_max 500-1500 N, alpha_opt 0-0.4 rad."""
    s = np.linspace(-0.1, 0.1, n)
    F = np.linspace(500.0, 1500.0, n)
    a = np.linspace(0.0, 0.4, n)
    SS, FF, AA = np.meshgrid(s, F, a, indexing="ij")
    return SS.ravel(), FF.ravel(), AA.ravel()


def opensim_run(osim, speed, F_max, alpha, ts, accuracy, muscle="degroote",
                fiber_length=None):
    """One OpenSim simulation: tendon force at `ts` (from `fiber_length` (m) at t = 0 if
    given, else from OpenSim's own muscle equilibrium)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from helpers import opensim_prescribed_rig, opensim_record

    m = getattr(osim, OSIM_CLASS[muscle])()
    m.setName("m")
    m.set_max_isometric_force(float(F_max))
    m.set_pennation_angle_at_optimal(float(alpha))
    m.set_default_activation(A_0)
    model = opensim_prescribed_rig(osim, m, osim.LinearFunction(float(speed), L_MT0))
    _, out = opensim_record(osim, model, m, fiber_length, ts,
                            lambda state: (m.getTendonForce(state),), accuracy=accuracy)
    return out[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10, help="points per axis (grid n^3)")
    ap.add_argument("--n-ref", type=int, default=20, help="members simulated by OpenSim")
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--atol", type=float, default=1e-10)
    ap.add_argument("--osim-accuracy", type=float, default=1e-8)
    ap.add_argument("--quick", action="store_true", help="n = 3, n_ref = 3 (smoke run)")
    ap.add_argument("--muscle", choices=tuple(OSIM_CLASS), default="degroote",
                    help="muscle model on both sides (default degroote)")
    args = ap.parse_args(argv)
    if args.quick:
        args.n, args.n_ref = 3, 3
    import opensim as osim

    osim.Logger.setLevelString("Warn")
    osim.Logger.removeFileSink()

    S, F, A = grid(args.n)
    size = S.size
    ts = np.linspace(0.0, T1, 16)
    if args.muscle == "thelen":
        unit = MuscleTendonUnit(ThelenParams(F_max=F, alpha_opt=A, a_0=A_0), ThelenTendon())
    else:
        unit = MuscleTendonUnit(DeGrooteParams(F_max=F, alpha_opt=A, a_0=A_0),
                                DeGrooteTendon())
    path = Isokinetic(length=L_MT0, speed=S, t_start=0.0, duration=T1)

    def batched():
        res = simulate_contraction(unit, path, t1=T1, ts=ts, excitation=1.0, rtol=args.rtol,
                                   atol=args.atol)
        return block(res)

    print(f"tendax: {size} members, batched ...", flush=True)
    cold = time_call(batched)
    warm = time_call(batched, repeat=2)
    forces = np.asarray(warm.value.tendon_force)
    l0 = np.asarray(warm.value.fiber_length)[:, 0]
    steps = np.asarray(warm.value.num_steps)

    pick = np.unique(np.linspace(0, size - 1, args.n_ref).round().astype(int))
    print(f"OpenSim: {pick.size} members ...", flush=True)
    osim_s, diffs = 0.0, []
    for k, i in enumerate(pick):
        t0 = time.perf_counter()
        ref = opensim_run(osim, S[i], F[i], A[i], ts, args.osim_accuracy, args.muscle,
                          l0[i] if args.muscle == "thelen" else None)
        osim_s += time.perf_counter() - t0
        diffs.append(float(np.max(np.abs(forces[i] - ref)) / np.max(ref)))
        print(f"  {k + 1}/{pick.size}: {diffs[-1]:.1e} of the peak", flush=True)
    osim_each = osim_s / pick.size

    results = {
        "muscle": OSIM_CLASS[args.muscle],
        "grid": {"n_per_axis": args.n, "members": size, "speed_m_per_s": [S.min(), S.max()],
                 "F_max_N": [F.min(), F.max()], "alpha_opt_rad": [A.min(), A.max()]},
        "t1_s": T1, "save_points": ts.size, "rtol": args.rtol, "atol": args.atol,
        "opensim_accuracy": args.osim_accuracy, "n_ref": int(pick.size),
        "batched_cold_s": cold.best, "batched_warm": warm.as_dict(),
        "batched_per_member_ms": 1e3 * warm.best / size,
        "steps_per_member": {"min": int(steps.min()), "median": float(np.median(steps)),
                             "max": int(steps.max())},
        "opensim_per_member_s": osim_each,
        "opensim_loop_extrapolated_s": osim_each * size,
        "speedup_warm_vs_opensim_loop": osim_each * size / warm.best,
        "speedup_cold_vs_opensim_loop": osim_each * size / cold.best,
        "max_rel_force_diff_vs_opensim": max(diffs),
        "machine": machine_info(),
    }
    rows = [
        ["tendax batched, warm", f"{size}", warm.best, 1e3 * warm.best / size, 1.0],
        ["tendax batched, cold (compile + run)", f"{size}", cold.best, 1e3 * cold.best / size,
         cold.best / warm.best],
        [f"OpenSim loop (timed on {pick.size})", f"{size} (extrap.)", osim_each * size,
         1e3 * osim_each, osim_each * size / warm.best],
    ]
    table = markdown_table(["method", "members", "wall (s)", "per member (ms)",
                            "time / tendax warm"], rows)
    name = {"degroote": "DeGroote–Fregly", "thelen": "Thelen 2003"}[args.muscle]
    table += (f"\n{name} MTU, isokinetic {S.min():g}..{S.max():g} m/s x F_max "
              f"{F.min():g}-{F.max():g} N x alpha_opt {A.min():g}-{A.max():g} rad, 0.3 s; "
              f"tendax rtol {args.rtol:g}, OpenSim accuracy {args.osim_accuracy:g}; steps "
              f"per member {steps.min()}-{steps.max()}. Largest tendon-force difference "
              f"tendax - OpenSim on the subset: {max(diffs):.2e} of the peak. The OpenSim "
              f"loop is extrapolated from {pick.size} members. Load average "
              f"{results['machine'].get('load_average')} on "
              f"{results['machine'].get('cpu_count')} cores.\n")
    if not args.quick:
        write_results("opensim_grid" + ("_thelen" if args.muscle == "thelen" else ""),
                      results, table)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
