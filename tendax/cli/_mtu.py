"""`tendax mtu ...` subcommands: the fixed-end contraction of [M12 §3.3, §4] (`fec`) and
the general MTU (`contract`: muscle model, tendon law, contraction type)."""

from __future__ import annotations

import argparse
import json
import pathlib

from ._args import input_file, renamed_option


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register `tendax mtu fec`."""
    from ._args import TOLERANCE_HELP

    mtu = sub.add_parser("mtu", help="muscle-tendon unit [M12 §3]",
                         description="The Hill muscle-tendon unit of [M12 §3].")
    actions = mtu.add_subparsers(dest="action", required=True)
    fec = actions.add_parser(
        "fec", help="fixed-end contraction of the cat soleus: tendons, training, curves",
        description="Fixed-end contraction of the cat soleus under a 0.5 s tetanus "
                    "[M12 §4]: linear against multiscale tendon, untrained against trained "
                    "tendon; writes fec.npz, fec_summary.json and the figures.",
    )
    fec.add_argument("--tendon-model", default="both", choices=("multiscale", "linear", "both"),
                     help="tendon model(s) to compare; the trained tendon uses the last")
    renamed_option(fec, "--tendon", "--tendon-model")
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
    _add_contract(actions)


CONTRACTIONS = ("fixed", "stretch", "shortening", "sinusoid", "file")
MUSCLES = ("degroote", "thelen", "m12")
TENDONS = ("degroote", "thelen", "multiscale", "linear")


def _add_contract(actions) -> None:
    from ._args import TOLERANCE_HELP

    c = actions.add_parser(
        "contract", help="general MTU: any muscle model, any tendon, a prescribed length")
    c.add_argument("--muscle", default="degroote", choices=MUSCLES,
                   help="muscle model: DeGroote-Fregly 2016 or Thelen 2003 (both with "
                        "OpenSim 4.6's defaults) or the [M12] cat soleus (default degroote)")
    c.add_argument("--osim", type=input_file,
                   help="read the muscle from this OpenSim model file instead (with --name; "
                        "without it, every muscle of the file along its --lengths column)")
    c.add_argument("--lengths", type=input_file,
                   help="with --osim and no --name: an OpenSim .sto/.mot table of MTU "
                        "lengths (m), one column per muscle (e.g. MuscleAnalysis "
                        "*_Length.sto)")
    c.add_argument("--length-quantity", default=None,
                   help="the quantity of path-style --lengths labels "
                        "(/forceset/<muscle>/<quantity>); default: bare muscle names")
    c.add_argument("--excitations", type=input_file,
                   help="with --lengths: an OpenSim .sto table of excitations in [0, 1], one "
                        "column per muscle (e.g. CMC controls), on the --lengths clock")
    c.add_argument("--excitation-quantity", default=None,
                   help="the quantity of path-style --excitations labels; default: bare "
                        "muscle names")
    c.add_argument("--muscle-class", default=None,
                   help="with --osim and no --name: only the muscles of this OpenSim class "
                        "(needed when the file mixes classes)")
    c.add_argument("--name", help="muscle name in the --osim file")
    c.add_argument("--tendon", default=None, choices=TENDONS,
                   help="tendon law (default: the muscle's own, degroote or thelen; "
                        "multiscale for m12); multiscale/linear use the cat soleus tendon with "
                        "rest length x_o = the muscle's tendon slack length")
    c.add_argument("--contraction", default="fixed", choices=CONTRACTIONS,
                   help="fixed end, isokinetic stretch/shortening at --speed, a sinusoid, "
                        "or l_MT(t) from --length-csv")
    c.add_argument("--speed", type=float, default=0.1, help="ramp speed (m/s), > 0")
    c.add_argument("--amplitude", type=float, default=0.01, help="sinusoid amplitude (m)")
    c.add_argument("--frequency", type=float, default=2.0, help="sinusoid frequency (Hz)")
    c.add_argument("--length-csv", type=input_file,
                   help="CSV with columns t, l_MT (load_curve format)")
    c.add_argument("--excitation-csv", type=input_file,
                   help="CSV with columns t, u in [0, 1] (default: constant excitation 1)")
    c.add_argument("--t1", type=float, default=None,
                   help="final time (s); default 0.5, or the --lengths table's span")
    c.add_argument("--samples", type=int, default=501, help="save points")
    c.add_argument("--rtol", type=float, default=1e-8, help=TOLERANCE_HELP["rtol"])
    c.add_argument("--atol", type=float, default=1e-10,
                   help="absolute tolerance of the step-size controller (m for the fiber length)")
    c.add_argument("--out", default="tendax-out/mtu-contract", help="output directory")
    c.add_argument("--no-figures", action="store_true", help="skip contract.png")
    c.set_defaults(func=run_contract)


CONTRACT_FIELDS = ("ts", "tendon_force", "fiber_length", "fiber_velocity", "pennation",
                   "tendon_length", "mtu_length", "activation")
FEC_FIELDS = CONTRACT_FIELDS + ("state",)
"""The arrays of `fec.npz` per run: a `ContractionResult`'s (the [M12] state
`(l / l_opt, n_e, n_a)` last)."""


def run_contract(args: argparse.Namespace) -> int:
    """Run one contraction; write `contract.npz` (the `CONTRACT_FIELDS`, SI units) and
    `contract_summary.json` (settings, peak force). `--osim` without `--name`: every
    muscle of the file (`_model_contract.run_model_contract`)."""
    if args.osim and not args.name:
        from ._model_contract import run_model_contract

        return run_model_contract(args)
    if args.t1 is None:
        args.t1 = 0.5
    import jax.numpy as jnp
    import numpy as np

    from ..mtu import (
        CollagenTendon,
        DeGrooteTendon,
        FixedLength,
        Isokinetic,
        MuscleTendonUnit,
        SampledLength,
        Sinusoid,
        ThelenTendon,
        excitation_from_csv,
        from_osim,
        simulate_contraction,
    )
    from ..muscle import DeGrooteParams, MuscleParams, ThelenParams
    from ..tendon import TendonParams

    if args.osim:
        unit = from_osim(args.osim, args.name)
    elif args.muscle == "degroote":
        unit = MuscleTendonUnit(DeGrooteParams(a_0=0.02), DeGrooteTendon())
    elif args.muscle == "thelen":
        unit = MuscleTendonUnit(ThelenParams(a_0=0.02), ThelenTendon())
    else:
        unit = MuscleTendonUnit(MuscleParams.cat_soleus(),
                                CollagenTendon(TendonParams.cat_soleus()))
    own = {DeGrooteTendon: "degroote", ThelenTendon: "thelen"}.get(type(unit.tendon))
    tendon = args.tendon or own or "multiscale"
    if tendon == "degroote" and own != "degroote":
        unit = unit.with_tendon(DeGrooteTendon(l_s=float(unit.slack_length())))
    elif tendon == "thelen" and own != "thelen":
        unit = unit.with_tendon(ThelenTendon(l_s=float(unit.slack_length())))
    elif tendon in ("multiscale", "linear"):
        unit = unit.with_tendon(CollagenTendon(
            TendonParams.cat_soleus(x_o=float(unit.slack_length())), tendon))
    if isinstance(unit.muscle, MuscleParams):
        l0 = float(unit.muscle.l_o) + float(unit.slack_length())
    else:
        l0 = float(unit.muscle.l_opt * np.cos(unit.muscle.alpha_opt)
                   + 1.01 * unit.slack_length())
    if args.contraction in ("stretch", "shortening") and args.speed <= 0:
        raise ValueError(f"--speed must be > 0 (m/s), got {args.speed}; the contraction "
                         "type sets the sign.")
    if args.contraction == "fixed":
        path = FixedLength(l0)
    elif args.contraction in ("stretch", "shortening"):
        sign = 1.0 if args.contraction == "stretch" else -1.0
        path = Isokinetic(length=l0, speed=sign * args.speed, t_start=0.0, duration=args.t1)
    elif args.contraction == "sinusoid":
        path = Sinusoid(length=l0, amplitude=args.amplitude, frequency=args.frequency)
    else:
        if not args.length_csv:
            raise ValueError("--contraction file needs --length-csv.")
        path = SampledLength.from_csv(args.length_csv)
    excitation = excitation_from_csv(args.excitation_csv) if args.excitation_csv else 1.0
    if args.samples < 2:
        raise ValueError(f"--samples must be >= 2, got {args.samples}.")
    if not args.t1 > 0:
        raise ValueError(f"t1 must be > 0 s, got {args.t1}.")
    ts = jnp.linspace(0.0, args.t1, args.samples)
    res = simulate_contraction(unit, path, t1=args.t1, ts=ts, excitation=excitation,
                               rtol=args.rtol, atol=args.atol)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / "contract.npz", **{f: np.asarray(getattr(res, f)) for f in CONTRACT_FIELDS})
    summary = {"muscle": type(unit.muscle).__name__, "tendon": tendon,
               "contraction": args.contraction, "t1_s": args.t1,
               "peak_force_N": float(res.peak_force()),
               "final_fiber_length_mm": 1e3 * float(res.fiber_length[-1]),
               "num_steps": int(res.num_steps)}
    (out / "contract_summary.json").write_text(json.dumps(summary, indent=2))
    print(f"{summary['muscle']} + {tendon} tendon, {args.contraction}: peak tendon force "
          f"{summary['peak_force_N']:.2f} N ({summary['num_steps']} steps)")
    wrote = "contract.npz, contract_summary.json"
    if not args.no_figures:
        from ..plot import plot_contraction
        from ._figures import close, use_file_backend

        use_file_backend()
        label = f"{summary['muscle']} + {tendon} tendon, {args.contraction}"
        close(plot_contraction({label: res}, out / "contract.png"))
        wrote += ", contract.png"
    print(f"wrote {out}/{wrote}")
    return 0


def summarize(res, x_o) -> dict:
    """Peak force (N), its time (s), time to half peak (s), tendon elongation at the peak
    (mm, from the rest length `x_o`, m), muscle length at the peak (mm)."""
    import numpy as np

    i = int(np.argmax(np.asarray(res.tendon_force)))
    return {
        "peak_force_N": float(res.tendon_force[i]),
        "time_of_peak_s": float(res.ts[i]),
        "time_to_half_peak_s": float(res.time_to_fraction(0.5)),
        "elongation_at_peak_mm": 1e3 * (float(res.tendon_length[i]) - float(x_o)),
        "muscle_length_at_peak_mm": 1e3 * float(res.fiber_length[i]),
        "num_steps": int(res.num_steps),
    }


def run_fec(args: argparse.Namespace) -> int:
    """Run the comparisons, write `fec.npz`, `fec_summary.json` and the figures.

    `fec.npz` holds, for every run label `L` (`linear`, `multiscale`,
    `multiscale_trained` or `linear_trained`), the `FEC_FIELDS` of its
    `ContractionResult`: `L/ts` (s), `L/tendon_force` (N), `L/fiber_length` (m),
    `L/fiber_velocity` (m/s), `L/pennation` (rad), `L/tendon_length` (m),
    `L/mtu_length` (m), `L/activation` (-), `L/state` (`(l / l_opt, n_e, n_a)`, -).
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
    models = (("linear", "multiscale") if args.tendon_model == "both"
              else (args.tendon_model,))
    ts = jnp.linspace(0.0, args.t1, args.samples)
    kw = dict(t1=args.t1, ts=ts, rtol=args.rtol, atol=args.atol)
    runs = {m: fixed_end_contraction(muscle, tendon, tendon_model=m, **kw) for m in models}
    trained_model = models[-1]
    trained = trained_tendon(tendon)
    runs[f"{trained_model}_trained"] = fixed_end_contraction(
        muscle, trained, tendon_model=trained_model, **kw)
    np.savez(out / "fec.npz", **{f"{label}/{f}": np.asarray(getattr(r, f))
                                  for label, r in runs.items() for f in FEC_FIELDS})
    summary = {"trained_changes": TRAINED_CHANGES,
               "runs": {label: summarize(r, tendon.x_o) for label, r in runs.items()}}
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
