"""`tendax string ...` subcommands."""

from __future__ import annotations

import argparse


def parse_range(text: str):
    """Parse `start:stop:step` (inclusive stop) or a comma list into frequencies (Hz).

    **Raises:** `ValueError` for a malformed range or a non-positive step.
    """
    import numpy as np

    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"range must be start:stop:step, got {text!r}.")
        start, stop, step = (float(p) for p in parts)
        if step <= 0 or stop < start:
            raise ValueError(f"range {text!r} needs step > 0 and stop >= start.")
        n = int(round((stop - start) / step)) + 1
        return start + step * np.arange(n)
    return np.array([float(p) for p in text.split(",") if p.strip()])


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register `tendax string sweep`."""
    string = sub.add_parser("string", help="dissipative string model [P14]")
    actions = string.add_subparsers(dest="action", required=True)
    sw = actions.add_parser("sweep", help="frequency sweep with Poincaré maps and figures")
    sw.add_argument("--freqs", default="0.25:3.0:0.25", help="start:stop:step or a,b,c (Hz)")
    sw.add_argument("--periods", type=int, default=30, help="periods in the Poincaré section")
    sw.add_argument("--transient", type=int, default=5, help="periods discarded first")
    sw.add_argument("--samples", type=int, default=64, help="samples per forcing period")
    sw.add_argument("--solver", default="kvaerno5", help="kvaerno3|kvaerno5|trbdf2")
    sw.add_argument("--rtol", type=float, default=1e-8)
    sw.add_argument("--atol", type=float, default=1e-10)
    sw.add_argument("--out", default="tendax-out/string", help="output directory")
    sw.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    sw.set_defaults(func=run_sweep)
    from ._grid import add_grid_parser
    from ._lyapunov import add_lyapunov_parser

    add_grid_parser(actions)
    add_lyapunov_parser(actions)


def run_sweep(args: argparse.Namespace) -> int:
    """Run the sweep, save `sweep.npz` and the figures."""
    from ..string._io import run_and_save

    run_and_save(
        freqs=parse_range(args.freqs), n_periods=args.periods, n_transient=args.transient,
        samples_per_period=args.samples, solver=args.solver, rtol=args.rtol,
        atol=args.atol, out=args.out, figures=not args.no_figures,
    )
    return 0
