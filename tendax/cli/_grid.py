"""`tendax string grid ...`: a large, resumable parameter grid (`tendax.sweep_grid`),
and the run options every `grid` action shares (store, chunks, executor)."""

from __future__ import annotations

import argparse
import contextlib
import sys


def add_solve_options(g: argparse.ArgumentParser, *, rtol: float, atol: float,
                      max_steps: int) -> None:
    """`--rtol`, `--atol`, `--max-steps` of a grid command, with its defaults."""
    g.add_argument("--rtol", type=float, default=rtol,
                   help="relative tolerance of the adaptive step-size controller")
    g.add_argument("--atol", type=float, default=atol,
                   help="absolute tolerance of the step-size controller (state units)")
    g.add_argument("--max-steps", type=int, default=max_steps,
                   help="step budget per member; a member that runs out is marked failed")


def add_run_options(g: argparse.ArgumentParser, *, chunk: int, out: str) -> None:
    """The options of a grid run: chunks, store, restart, progress, dask executor."""
    g.add_argument("--chunk", type=int, default=chunk, help="members per compiled solve")
    g.add_argument("--max-chunks", type=int, default=None, help="stop after N chunks")
    g.add_argument("--out", default=out, help="zarr store directory (resumed if present)")
    g.add_argument("--restart", action="store_true", help="replace the grid store at --out")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    ex = g.add_mutually_exclusive_group()
    ex.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run the chunks on this dask scheduler (e.g. tcp://host:8786)")
    ex.add_argument("--workers", type=int, default=None, metavar="N",
                    help="run the chunks on a local dask cluster of N one-thread workers")


def parse_axis_items(items: list[str]) -> dict:
    """`["NAME=VALUES", ...]` (VALUES as `parse_range`) -> `{name: values}`."""
    from ._args import parse_range

    axes = {}
    for item in items:
        name, sep, values = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"--axis takes NAME=VALUES, got {item!r}.")
        axes[name.strip()] = parse_range(values)
    return axes


@contextlib.contextmanager
def executor_from_args(args: argparse.Namespace):
    """None (in-process), a Client of `--scheduler`, or one of a `--workers` cluster."""
    if args.scheduler is None and args.workers is None:
        yield None
        return
    from distributed import Client

    if args.scheduler is not None:
        with Client(args.scheduler) as client:
            yield client
        return
    from ..grid import local_client

    client = local_client(args.workers)
    try:
        yield client
    finally:
        client.close()
        client.cluster.close()


def run_and_report(run, args: argparse.Namespace) -> int:
    """Run `run(executor)` and print its one-line summary; 130 after SIGINT/SIGTERM."""
    from ..grid import GridInterrupted

    try:
        with executor_from_args(args) as executor:
            res = run(executor)
    except GridInterrupted as stop:
        print(f"tendax: {stop}", file=sys.stderr)
        return 130
    n, done = res.done.size, int(res.done.sum())
    failed = int((res.done & (res.result != 0)).sum())
    shape = "x".join(str(s) for s in res.shape)
    print(f"grid {shape} ({', '.join(res.axes)}): {done}/{n} done, {failed} failed, "
          f"saved {args.out}")
    return 0


def add_grid_parser(actions: argparse._SubParsersAction) -> None:
    """Register the `grid` action under the `tendax string` subparsers `actions`."""
    g = actions.add_parser(
        "grid",
        help="large resumable grid (frequency x parameters) with Poincaré points",
        description=(
            "Run the outer product of the given axes in chunks, writing each chunk to "
            "the zarr store --out; rerun to resume. Any StringParams field can be an "
            "axis with --axis NAME=VALUES. --workers/--scheduler run chunks on dask."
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
    g.add_argument("--solver", default="rodas5p",
                   help="solver by name: rodas5p (Rosenbrock, one LU per step), rodas4, "
                        "kvaerno5, kvaerno3 or trbdf2")
    add_solve_options(g, rtol=1e-6, atol=1e-9, max_steps=200_000)
    add_run_options(g, chunk=1024, out="tendax-out/string-grid.zarr")
    g.set_defaults(func=run_grid)


def _axes_from_args(args: argparse.Namespace) -> dict:
    from ._args import parse_range

    axes = {"freq": parse_range(args.freqs)}
    for name in ("E", "eta"):
        if getattr(args, name) is not None:
            axes[name] = parse_range(getattr(args, name))
    axes.update(parse_axis_items(args.axis))
    return axes


def run_grid(args: argparse.Namespace) -> int:
    """Run (or resume) the grid and print a one-line summary."""
    # The models (and jax) load only here, after the arguments parsed.
    from ..grid import sweep_grid

    axes = _axes_from_args(args)
    return run_and_report(lambda executor: sweep_grid(
        None, axes, n_periods=args.periods, n_transient=args.transient,
        samples_per_period=args.samples, chunk_size=args.chunk, out=args.out,
        resume=not args.restart, progress=not args.no_progress, executor=executor,
        max_chunks=args.max_chunks, solver=args.solver, rtol=args.rtol, atol=args.atol,
        max_steps=args.max_steps,
    ), args)
