"""`tendax mtu ...` subcommands: the fixed-end contraction of [M12 §3.3, §4]."""

from __future__ import annotations

import argparse
import json
import pathlib

FIELDS = ("ts", "force", "muscle_length", "muscle_velocity", "n_e", "n_a",
          "tendon_elongation")


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register `tendax mtu fec`."""
    from ._string import TOLERANCE_HELP

    mtu = sub.add_parser("mtu", help="muscle-tendon unit [M12 §3]",
                         description="The Hill muscle-tendon unit of [M12 §3].")
    actions = mtu.add_subparsers(dest="action", required=True)
    fec = actions.add_parser(
        "fec", help="fixed-end contraction of the cat soleus: tendons, training, curves",
        description="Fixed-end contraction of the cat soleus under a 0.5 s tetanus "
                    "[M12 §4]: linear against multiscale tendon, untrained against trained "
                    "tendon; writes fec.npz, fec_summary.json and the figures.",
    )
    fec.add_argument("--tendon", default="both", choices=("multiscale", "linear", "both"),
                     help="tendon law(s) to compare; the trained tendon uses the last")
    fec.add_argument("--t1", type=float, default=1.0,
                     help="final time (s); the tetanus lasts 0.5 s")
    fec.add_argument("--samples", type=int, default=1001,
                     help="saved time points, evenly spaced over [0, t1]")
    fec.add_argument("--rtol", type=float, default=1e-8, help=TOLERANCE_HELP["rtol"])
    fec.add_argument("--atol", type=float, default=1e-10,
                     help="absolute tolerance of the step-size controller; the state "
                          "(tendon strain, activations) is dimensionless")
    fec.add_argument("--out", default="tendax-out/mtu",
                     help="output directory (fec.npz, fec_summary.json, PNGs)")
    fec.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    fec.set_defaults(func=run_fec)


def summarize(res) -> dict:
    """Peak force (N), its time (s), time to half peak (s), elongation at the peak (mm)."""
    import numpy as np

    i = int(np.argmax(np.asarray(res.force)))
    return {
        "peak_force_N": float(res.force[i]),
        "time_of_peak_s": float(res.ts[i]),
        "time_to_half_peak_s": float(res.time_to_fraction(0.5)),
        "elongation_at_peak_mm": 1e3 * float(res.tendon_elongation[i]),
        "muscle_length_at_peak_mm": 1e3 * float(res.muscle_length[i]),
        "num_steps": int(res.num_steps),
    }


def run_fec(args: argparse.Namespace) -> int:
    """Run the comparisons, write `fec.npz`, `fec_summary.json` and the figures.

    `fec.npz` holds, for every run label `L` (`linear`, `multiscale`,
    `multiscale_trained` or `linear_trained`), the arrays `L/ts` (s), `L/force` (N),
    `L/muscle_length` (m), `L/muscle_velocity` (m/s), `L/n_e`, `L/n_a` (-),
    `L/tendon_elongation` (m).
    """
    import jax.numpy as jnp
    import numpy as np

    # The models (and jax) load only here, after the arguments parsed.
    from ..mtu import TRAINED_CHANGES, fixed_end_contraction, tendon_table, trained_tendon
    from ..muscle import MuscleParams
    from ..tendon import TendonParams

    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    muscle, tendon = MuscleParams.cat_soleus(), TendonParams.cat_soleus()
    models = ("linear", "multiscale") if args.tendon == "both" else (args.tendon,)
    ts = jnp.linspace(0.0, args.t1, args.samples)
    kw = dict(t1=args.t1, ts=ts, rtol=args.rtol, atol=args.atol)
    runs = {m: fixed_end_contraction(muscle, tendon, tendon_model=m, **kw) for m in models}
    trained_model = models[-1]
    trained = trained_tendon(tendon)
    runs[f"{trained_model}_trained"] = fixed_end_contraction(
        muscle, trained, tendon_model=trained_model, **kw)
    np.savez(out / "fec.npz", **{f"{label}/{f}": np.asarray(getattr(r, f))
                                  for label, r in runs.items() for f in FIELDS})
    summary = {"trained_changes": TRAINED_CHANGES,
               "runs": {label: summarize(r) for label, r in runs.items()}}
    (out / "fec_summary.json").write_text(json.dumps(summary, indent=2))
    print(f"{'run':<22}{'peak F (N)':>12}{'t_half (ms)':>13}{'elong. (mm)':>13}")
    for label, s in summary["runs"].items():
        print(f"{label:<22}{s['peak_force_N']:>12.3f}{1e3 * s['time_to_half_peak_s']:>13.1f}"
              f"{s['elongation_at_peak_mm']:>13.3f}")
    if not args.no_figures:
        from ._figures import close, use_file_backend

        use_file_backend()
        from ..plot import plot_fec, plot_muscle_curves, plot_tendon_tables

        close(plot_fec({f"{m} tendon": runs[m] for m in models}, out / "fec_tendons.png",
                       title="Cat soleus FEC: linear vs multiscale tendon [M12 §4.1]"))
        close(plot_fec({"untrained": runs[trained_model],
                        "trained": runs[f"{trained_model}_trained"]},
                       out / "fec_training.png",
                       title=f"Cat soleus FEC, {trained_model} tendon: untrained vs "
                             f"trained (Ê {TRAINED_CHANGES['E_hat'] / 1e9:g} GPa, r_a "
                             f"{TRAINED_CHANGES['r_a']:g}) [M12 §4.2]"))
        close(plot_muscle_curves(muscle, out / "muscle_curves.png"))
        tables = {"linear (eq. 11)": tendon_table(tendon, "linear"),
                  "multiscale": tendon_table(tendon, "multiscale"),
                  "multiscale, trained": tendon_table(trained, "multiscale")}
        close(plot_tendon_tables(tables, float(tendon.x_o), out / "tendon_force.png"))
    print(f"wrote {out}/fec.npz, fec_summary.json" + ("" if args.no_figures else
                                                         " and figures"))
    return 0
