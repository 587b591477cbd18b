"""`tendax tendon ...` subcommands: the multiscale tendon law's curves [M12 §2]."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register `tendax tendon curves`."""
    tendon = sub.add_parser("tendon", help="multiscale collagen-fiber tendon law [M12]",
                            description="The multiscale collagen-fibre tendon law of [M12 §2].")
    actions = tendon.add_subparsers(dest="action", required=True)
    cv = actions.add_parser(
        "curves",
        help="stress-strain, force-stiffness [M12 Fig. 2], hysteresis [Fig. 3], slides",
        description="Curves of the multiscale tendon law: stress-strain with its toe, "
                    "heel and linear regions, force-stiffness [M12 Fig. 2], the "
                    "Kelvin-Voigt hysteresis [M12 Fig. 3], the slides' microstructure "
                    "comparisons and training; writes curves.npz, summary.json and PNGs.",
    )
    cv.add_argument("--preset", default="cat_soleus",
                    choices=("cat_soleus", "human_patellar", "slides_tendon"),
                    help="reference tendon (TendonParams preset)")
    cv.add_argument("--out", default="tendax-out/tendon",
                    help="output directory (curves.npz, summary.json, PNGs)")
    cv.add_argument("--no-figures", action="store_true", help="only write curves.npz")
    cv.set_defaults(func=run_curves)


def run_curves(args: argparse.Namespace) -> int:
    """Compute the curves, save `curves.npz`, `summary.json` and the PNGs.

    `curves.npz` holds the arrays of `tendax.tendon.figure_curves` (names in its
    docstring).
    """
    import json
    import pathlib

    import numpy as np

    # The models (and jax) load only here, after the arguments parsed.
    from ..tendon import figure_curves

    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    data = figure_curves(args.preset)
    np.savez(out / "curves.npz", **data)
    summary = {
        "preset": args.preset,
        "k_lin_N_per_mm": float(data["k_lin"][0]) / 1e3,
        "initial_over_linear": float(
            data["E_t"][0, np.argmin(np.abs(data["eps"]))] / data["E_t"][0, -1]),
        "toe_end": data["toe_end"], "heel_end": data["heel_end"],
        "hysteresis_at_eta_t": data["loop_hysteresis"], "eta_t": data["loop_eta"],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    written = [out / "curves.npz", out / "summary.json"]
    if not args.no_figures:
        from ._figures import use_file_backend

        use_file_backend()
        from ..plot import write_tendon_figures

        written += write_tendon_figures(data, out)
    for path in written:
        print(path)
    return 0
