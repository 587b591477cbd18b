"""`tendax mtu contract --osim FILE --lengths FILE.sto [--excitations FILE.sto]`: every
muscle of a model, each along its own MTU length with its own excitation, in one batched
solve; results per muscle by name (`.sto`, JSON, PNG)."""

from __future__ import annotations

import argparse
import json
import pathlib


def run_model_contract(args: argparse.Namespace) -> int:
    """Run every muscle of `--osim` (of one OpenSim class) along its `--lengths` column.

    The table's times are shifted to start at 0 (the solve starts from equilibrium at
    `t = 0`); `--t1` defaults to the table's span. Writes `contract.sto`
    (`/forceset/<muscle>/<output>`, SI), `contract_summary.json` (peak tendon force per
    muscle) and `contract.png`.
    """
    import jax
    import jax.numpy as jnp
    import numpy as np

    from .._internal._sto import read_sto
    from ..mtu import SplineLength, excitation_from_csv, from_osim, simulate_contraction

    if not args.lengths:
        raise ValueError("--osim without --name runs every muscle of the file and needs "
                         "--lengths FILE.sto (their l_MT(t) in m, e.g. a MuscleAnalysis "
                         "*_Length.sto); or give --name for one muscle.")
    muscles = from_osim(args.osim, muscle_class=args.muscle_class)
    table = read_sto(args.lengths)
    rows = np.stack([table.muscle_column(m, args.length_quantity) for m in muscles.names])
    path = SplineLength(table.time - table.time[0], rows)
    span = float(path.times[-1])
    t1 = span if args.t1 is None else args.t1
    if not t1 > 0:
        raise ValueError(f"--t1 must be > 0 s, got {t1}.")
    if args.samples < 2:
        raise ValueError(f"--samples must be >= 2, got {args.samples}.")
    if args.excitations and args.excitation_csv:
        raise ValueError("give --excitations (one column per muscle) or --excitation-csv "
                         "(one excitation for all), not both.")
    if args.excitations:
        from ..muscle import Samples

        ex = read_sto(args.excitations)
        u = np.stack([ex.muscle_column(m, args.excitation_quantity) for m in muscles.names])
        if np.any(u < 0) or np.any(u > 1):
            raise ValueError(f"--excitations {args.excitations}: excitations must lie in "
                             f"[0, 1], got {u.min():g} .. {u.max():g}.")
        # the same time shift as the lengths: both tables on one clock
        excitation = Samples(ex.time - table.time[0], u)
    else:
        excitation = excitation_from_csv(args.excitation_csv) if args.excitation_csv else 1.0
    ts = jnp.linspace(0.0, t1, args.samples)
    res = simulate_contraction(muscles.unit, path, t1=t1, ts=ts, excitation=excitation,
                               rtol=args.rtol, atol=args.atol, names=muscles.names)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res.to_sto(out / "contract.sto", muscles=muscles.names)
    peaks = np.asarray(res.peak_force())
    summary = {"osim": str(args.osim), "lengths": str(args.lengths),
               "muscle_class": muscles.muscle_class, "t1_s": t1,
               "time_shift_s": float(table.time[0]),
               "peak_tendon_force_N": dict(zip(muscles.names, map(float, peaks), strict=True)),
               "num_steps": dict(zip(muscles.names, map(int, np.asarray(res.num_steps)),
                                     strict=True))}
    (out / "contract_summary.json").write_text(json.dumps(summary, indent=2))
    for name, peak in zip(muscles.names, peaks, strict=True):
        print(f"{name}: peak tendon force {peak:.2f} N")
    wrote = "contract.sto, contract_summary.json"
    if not args.no_figures:
        from ..plot import plot_contraction
        from ._figures import close, use_file_backend

        use_file_backend()
        members = {name: jax.tree.map(lambda x, k=k: x[k], res)
                   for k, name in enumerate(muscles.names)}
        close(plot_contraction(members, out / "contract.png",
                               title=f"{len(muscles.names)} muscles of {args.osim}, each "
                                     f"along its MTU length from {args.lengths}"))
        wrote += ", contract.png"
    print(f"wrote {out}/{wrote}")
    return 0
