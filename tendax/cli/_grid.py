"""`tendax string grid ...`: a large, resumable parameter grid (`tendax.sweep_grid`)."""

from __future__ import annotations

import argparse


def add_grid_parser(actions: argparse._SubParsersAction) -> None:
    """Register the `grid` action under the `tendax string` subparsers `actions`."""
    g = actions.add_parser(
        "grid",
        help="large resumable grid (frequency x parameters) with Poincaré points",
        description=(
            "Run the outer product of the given axes in chunks, sharded over all JAX "
            "devices, saving to --out after every chunk; rerun to resume. Any "
            "StringParams field can be an axis with --axis NAME=VALUES."
        ),
    )
    g.add_argument("--freqs", default="1:3:0.5", help="start:stop:step or a,b,c (Hz)")
    g.add_argument("--E", default=None, help="Young's modulus axis (Pa), as --freqs")
    g.add_argument("--eta", default=None, help="fluid damping axis (N s/m^2), as --freqs")
    g.add_argument("--axis", action="append", default=[], metavar="NAME=VALUES",
                   help="another StringParams field as an axis, e.g. Z=0.005,0.01")
    g.add_argument("--periods", type=int, default=8, help="Poincaré points per trajectory")
    g.add_argument("--transient", type=int, default=10, help="periods discarded first")
    g.add_argument("--samples", type=int, default=8, help="samples per period (stats)")
    g.add_argument("--chunk", type=int, default=1024, help="trajectories per solve")
    g.add_argument("--max-chunks", type=int, default=None, help="stop after N chunks")
    g.add_argument("--solver", default="kvaerno5", help="kvaerno3|kvaerno5|trbdf2")
    g.add_argument("--rtol", type=float, default=1e-6)
    g.add_argument("--atol", type=float, default=1e-9)
    g.add_argument("--max-steps", type=int, default=200_000)
    g.add_argument("--out", default="grid.npz", help="output .npz (resumed if present)")
    g.add_argument("--restart", action="store_true", help="ignore and overwrite --out")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.set_defaults(func=run_grid)


def _axes_from_args(args: argparse.Namespace) -> dict:
    from ._string import parse_range  # here, not at the top: _string imports this module

    axes = {"freq": parse_range(args.freqs)}
    for name in ("E", "eta"):
        if getattr(args, name) is not None:
            axes[name] = parse_range(getattr(args, name))
    for item in args.axis:
        name, sep, values = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"--axis takes NAME=VALUES, got {item!r}.")
        axes[name.strip()] = parse_range(values)
    return axes


def run_grid(args: argparse.Namespace) -> int:
    """Run (or resume) the grid and print a one-line summary."""
    # The models (and jax) load only here, after the arguments parsed.
    from ..grid import sweep_grid

    res = sweep_grid(
        None, _axes_from_args(args), n_periods=args.periods, n_transient=args.transient,
        samples_per_period=args.samples, chunk_size=args.chunk, out=args.out,
        resume=not args.restart, progress=not args.no_progress,
        max_chunks=args.max_chunks, solver=args.solver, rtol=args.rtol, atol=args.atol,
        max_steps=args.max_steps,
    )
    n, done = res.done.size, int(res.done.sum())
    failed = int((res.done & (res.result != 0)).sum())
    shape = "x".join(str(s) for s in res.shape)
    print(f"grid {shape} ({', '.join(res.axes)}): {done}/{n} done, {failed} failed, "
          f"saved {args.out}")
    return 0
