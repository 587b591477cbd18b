"""Benchmark: every muscle of an OpenSim gait model in one batched tendax solve vs OpenSim.

Models: `gait10dof18musc` (18 `Millard2012EquilibriumMuscle`s, `tendax/examples/`) and
`gait2392` (92, `benchmarks/data/`), both opensim-core's (Apache-2.0, notice in
`tendax/examples/LICENSE-opensim-models.txt`). Motion: gait10dof18musc walking over
opensim-core's CMC window (`tests/data/gait10dof18musc_walk_q.sto`, 0.6-0.9 s, rows
every 10 ms), each coordinate's natural cubic spline resampled at `--rate` (default
1 kHz: 301 poses); gait2392 takes the same ten coordinates (its others at their
defaults). OpenSim poses the model at every sample and records each muscle's MTU length:
the l_MT(t) of the model's own geometry (wrapping included), t shifted to start at 0.
Each muscle gets a constant excitation (0.2 to 1.0 in file order); 0.3 s, 16 save
points.

Compared in one run, on each muscle's tendon force:

- tendax: `from_osim(model)` (all muscles, one batch), `SplineLength` (one record per
  muscle), one `simulate_contraction` call per tolerance `--rtol` (atol = rtol / 100).
  Cold = the first call of a fresh process (trace + compile + run; the persistent
  compilation cache is turned off unless `--cache`), warm = best of `--repeat`;
  compile ~ cold - warm. A new tolerance reuses the compiled program.
- OpenSim 4.6: each muscle alone on the slider rig of
  `tests/helpers.py::opensim_prescribed_rig` (all properties copied from the model's
  muscle, the coordinate a degree-3 `GCVSpline` through the same samples), a loop of
  `opensim.Manager` runs at each accuracy `--osim-accuracy`; the time includes building
  the rig and `initSystem` (a user's loop pays them too). OpenSim starts from tendax's
  initial fiber length (its equilibrium initialisation splits the moving MTU's speed by
  a heuristic; `tests/test_opensim_millard.py`).
- Reference: the OpenSim loop at accuracy `--ref-accuracy` (1e-10). Errors are the
  largest |F - F_ref| over time and muscles, relative to each muscle's peak force; a
  muscle whose OpenSim run fails (an exception from its integrator) is named in the
  results and left out of the errors.

Writes `benchmarks/results/opensim_model.json` and `.md`. Run from the repository root:
`python benchmarks/opensim_model.py [--quick] [--models gait10dof18musc gait2392]`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MODELS = {"gait10dof18musc": ROOT / "tendax" / "examples" / "gait10dof18musc.osim",
          "gait2392": ROOT / "benchmarks" / "data" / "gait2392.osim"}
MOTION = ROOT / "tests" / "data" / "gait10dof18musc_walk_q.sto"
T1 = 0.3
TS = np.linspace(0.0, T1, 16)


def walk_lengths(osim, model_path, rate):
    """`(opensim model, times, lengths (M, N))`: every muscle's MTU length along the walk."""
    from scipy.interpolate import CubicSpline

    from tendax.mtu import read_sto

    table = read_sto(MOTION)
    t_rows = np.asarray(table.time) - table.time[0]
    times = np.linspace(0.0, t_rows[-1], int(round(t_rows[-1] * rate)) + 1)
    q = CubicSpline(t_rows, np.asarray(table.data), bc_type="natural", axis=0)(times)
    model = osim.Model(str(model_path))
    state = model.initSystem()
    coords = model.getCoordinateSet()
    muscles = model.getMuscles()
    out = np.empty((muscles.getSize(), times.size))
    for k in range(times.size):
        for j, label in enumerate(table.labels):
            c = coords.get(label)
            value = float(q[k, j])
            c.setValue(state, np.deg2rad(value) if c.getMotionType() == 1 else value, False)
        model.realizePosition(state)
        for i in range(muscles.getSize()):
            out[i, k] = muscles.get(i).getLength(state)
    return model, times, out


def opensim_run(osim, source, times, lengths, excitation, fiber_length, accuracy):
    """One muscle on the slider rig: tendon force at `TS` (from `fiber_length` at t = 0,
    or OpenSim's own equilibrium for None)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from helpers import opensim_prescribed_rig, opensim_record

    spline = osim.GCVSpline()
    spline.setDegree(3)
    for t, length in zip(times, lengths, strict=True):
        spline.addPoint(float(t), float(length))
    m = osim.Millard2012EquilibriumMuscle()
    for i in range(source.getNumProperties()):
        name = source.getPropertyByIndex(i).getName()
        if name not in ("components", "path", "GeometryPath"):
            m.updPropertyByName(name).assign(source.getPropertyByName(name))
    m.setName("m")
    model = opensim_prescribed_rig(osim, m, spline, excitation=float(excitation),
                                   default=lengths[0])
    _, out = opensim_record(osim, model, m, fiber_length, TS,
                            lambda state: (m.getTendonForce(state),), accuracy=accuracy)
    return out[0]


def opensim_loop(osim, model, times, lengths, excitation, l_f0, accuracy):
    """`(wall s, forces (M, len(TS)), names of the muscles whose run failed)` of the loop
    over every muscle (a failed run's row is NaN)."""
    muscles = model.getMuscles()
    forces, failed = np.full((muscles.getSize(), TS.size), np.nan), []
    t0 = time.perf_counter()
    for i in range(muscles.getSize()):
        try:
            forces[i] = opensim_run(
                osim, osim.Millard2012EquilibriumMuscle.safeDownCast(muscles.get(i)), times,
                lengths[i], excitation[i], l_f0[i], accuracy)
        except RuntimeError:  # e.g. "Fiber velocity Newton method did not converge"
            failed.append(muscles.get(i).getName())
    return time.perf_counter() - t0, forces, failed


def rel_error(forces, ref):
    """Largest |F - F_ref| over time and muscles, relative to each muscle's peak (muscles
    without a reference or a result left out)."""
    per = np.max(np.abs(forces - ref), axis=1) / np.max(np.abs(ref), axis=1)
    return float(np.nanmax(per)) if np.any(np.isfinite(per)) else float("nan")


def bench_model(osim, name, args):
    from _common import block, time_call

    from tendax.mtu import Samples, SplineLength, from_osim, simulate_contraction

    model, times, lengths = walk_lengths(osim, MODELS[name], args.rate)
    muscles = from_osim(MODELS[name])
    m = len(muscles.names)
    excitation = np.linspace(0.2, 1.0, m)
    path = SplineLength(times, lengths)
    u = Samples([0.0, T1], np.repeat(excitation[:, None], 2, axis=1))
    print(f"{name}: {m} muscles, {times.size} length samples", flush=True)

    def solve(rtol):
        return block(simulate_contraction(muscles.unit, path, t1=T1, ts=TS, excitation=u,
                                          rtol=rtol, atol=rtol * 1e-2))

    tendax_rows = []
    for k, rtol in enumerate(args.rtol):
        cold = time_call(lambda rtol=rtol: solve(rtol)) if k == 0 else None
        warm = time_call(lambda rtol=rtol: solve(rtol), repeat=args.repeat)
        res = warm.value
        tendax_rows.append({"rtol": rtol, "cold_s": None if cold is None else cold.best,
                            "warm": warm.as_dict(),
                            "steps_max": int(np.max(np.asarray(res.num_steps))),
                            "forces": np.asarray(res.tendon_force),
                            "l_f0": np.asarray(res.fiber_length[:, 0])})
        print(f"  tendax rtol {rtol:g}: warm {warm.best:.3g} s"
              + ("" if cold is None else f", cold {cold.best:.3g} s"), flush=True)
    l_f0 = tendax_rows[-1]["l_f0"]  # tendax's initial state (the same at every rtol)
    # A tendax initial fiber length that is not a fiber's (tendax.mtu.initial_fiber_length
    # can return one, docs/performance.md#a-whole-opensim-model): OpenSim starts that
    # muscle from its own equilibrium, and the muscle is left out of tendax's errors.
    bad = ~np.isfinite(l_f0) | (l_f0 > 3.0 * np.asarray(muscles.unit.muscle.l_opt))
    bad_init = [muscles.names[i] for i in np.flatnonzero(bad)]
    l_f0 = [None if b else x for b, x in zip(bad, l_f0, strict=True)]
    print(f"  tendax initial fiber length not a fiber's: {bad_init}", flush=True)
    ref_s, ref, ref_failed = opensim_loop(osim, model, times, lengths, excitation, l_f0,
                                          args.ref_accuracy)
    print(f"  OpenSim reference (accuracy {args.ref_accuracy:g}): {ref_s:.3g} s, failed: "
          f"{ref_failed}", flush=True)
    osim_rows = []
    for acc in args.osim_accuracy:
        wall, forces, failed = opensim_loop(osim, model, times, lengths, excitation, l_f0,
                                            acc)
        osim_rows.append({"accuracy": acc, "wall_s": wall, "error": rel_error(forces, ref),
                          "failed": failed})
        print(f"  OpenSim accuracy {acc:g}: {wall:.3g} s, error {osim_rows[-1]['error']:.2e}"
              f", failed: {failed}", flush=True)
    for row in tendax_rows:
        forces = np.array(row.pop("forces"))  # a writable copy
        forces[bad] = np.nan
        row["error"] = rel_error(forces, ref)
        row.pop("l_f0")
    return {"model": name, "muscles": m, "names": list(muscles.names),
            "length_samples": int(times.size), "rate_hz": args.rate,
            "tendax_bad_initial_fiber_length": bad_init,
            "tendax": tendax_rows, "opensim_loop": osim_rows,
            "reference": {"opensim_accuracy": args.ref_accuracy, "wall_s": ref_s,
                          "failed": ref_failed}}


def table_rows(r):
    """Rows of the table: method, tolerance, wall time, per muscle, error, ratio."""
    rows = []
    cold = r["tendax"][0]
    best_warm = {row["rtol"]: row["warm"]["best_s"] for row in r["tendax"]}
    for row in r["tendax"]:
        rows.append([r["model"], r["muscles"], f"tendax batched, warm, rtol {row['rtol']:g}",
                     row["warm"]["best_s"], 1e3 * row["warm"]["best_s"] / r["muscles"],
                     f"{row['error']:.1e}"])
    rows.append([r["model"], r["muscles"],
                 f"tendax batched, cold (compile + run), rtol {cold['rtol']:g}",
                 cold["cold_s"], 1e3 * cold["cold_s"] / r["muscles"], f"{cold['error']:.1e}"])
    for row in r["opensim_loop"]:
        rows.append([r["model"], r["muscles"], f"OpenSim loop, accuracy {row['accuracy']:g}",
                     row["wall_s"], 1e3 * row["wall_s"] / r["muscles"], f"{row['error']:.1e}"])
    return rows, best_warm


def matched(r):
    """For each OpenSim accuracy: the fastest tendax tolerance at least as accurate."""
    out = []
    for o in r["opensim_loop"]:
        ok = [t for t in r["tendax"] if t["error"] <= o["error"]]
        if not ok:
            continue
        t = min(ok, key=lambda t: t["warm"]["best_s"])
        out.append({"opensim_accuracy": o["accuracy"], "opensim_error": o["error"],
                    "opensim_s": o["wall_s"], "tendax_rtol": t["rtol"],
                    "tendax_error": t["error"], "tendax_warm_s": t["warm"]["best_s"],
                    "tendax_cold_s": r["tendax"][0]["cold_s"],
                    "opensim_over_tendax_warm": o["wall_s"] / t["warm"]["best_s"],
                    "opensim_over_tendax_cold": o["wall_s"] / r["tendax"][0]["cold_s"]})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", choices=tuple(MODELS), default=list(MODELS))
    ap.add_argument("--rate", type=float, default=1000.0, help="length samples per s")
    ap.add_argument("--rtol", type=float, nargs="+", default=[1e-6, 1e-8])
    ap.add_argument("--osim-accuracy", type=float, nargs="+", default=[1e-6, 1e-8])
    ap.add_argument("--ref-accuracy", type=float, default=1e-10)
    ap.add_argument("--repeat", type=int, default=1, help="warm calls (best is reported)")
    ap.add_argument("--cache", action="store_true",
                    help="keep tendax's persistent compilation cache (cold = cache read)")
    ap.add_argument("--quick", action="store_true",
                    help="gait10dof18musc, 100 Hz, rtol 1e-6, accuracy 1e-6 (smoke run)")
    args = ap.parse_args(argv)
    if args.quick:
        args.models, args.rate, args.rtol = ["gait10dof18musc"], 100.0, [1e-6]
        args.osim_accuracy, args.ref_accuracy, args.repeat = [1e-6], 1e-8, 1
    if not args.cache:
        os.environ["TENDAX_NO_COMPILE_CACHE"] = "1"  # before tendax is imported
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import opensim as osim
    from _common import machine_info, markdown_table, write_results

    osim.Logger.setLevelString("Error")  # not the missing-mesh warnings
    osim.Logger.removeFileSink()
    results = {"t1_s": T1, "save_points": TS.size, "cache": args.cache, "models": []}
    for name in args.models:
        results["models"].append(bench_model(osim, name, args))
        if not args.quick:  # what is done survives a later model's failure
            write_results("opensim_model", results)
    results["matched"] = {r["model"]: matched(r) for r in results["models"]}
    results["machine"] = machine_info()
    rows = []
    for r in results["models"]:
        rows += table_rows(r)[0]
    table = markdown_table(["model", "muscles", "method", "wall (s)", "per muscle (ms)",
                            "force error"], rows)
    match_rows = [[name, f"{x['opensim_accuracy']:g} ({x['opensim_error']:.1e})",
                   f"{x['tendax_rtol']:g} ({x['tendax_error']:.1e})", x["opensim_s"],
                   x["tendax_warm_s"], x["opensim_over_tendax_warm"],
                   x["opensim_over_tendax_cold"]]
                  for name, xs in results["matched"].items() for x in xs]
    table += "\n" + markdown_table(
        ["model", "OpenSim accuracy (error)", "tendax rtol (error)", "OpenSim loop (s)",
         "tendax warm (s)", "OpenSim / tendax warm", "OpenSim / tendax cold"], match_rows)
    m = results["machine"]
    table += (f"\nWalking l_MT(t) of each model's geometry ({args.rate:g} Hz samples), "
              f"constant excitations 0.2-1.0, {T1} s, {TS.size} save points. Force error: "
              f"largest |F - F_ref| relative to each muscle's peak, F_ref the OpenSim loop at "
              f"accuracy {args.ref_accuracy:g}. Matched: the fastest tendax tolerance at "
              f"least as accurate as OpenSim's. Persistent compilation cache "
              f"{'on' if args.cache else 'off'}. Load average {m.get('load_average')} on "
              f"{m.get('cpu_count')} cores.\n")
    if not args.quick:
        write_results("opensim_model", results, table)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
