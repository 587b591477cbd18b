"""`tendax tendon grid` and `tendax mtu grid`: parameter grids of the tendon law [M12 §2]
and of the muscle-tendon unit's fixed-end contraction [M12 §3.3] (`tendax.grid`)."""

from __future__ import annotations

import argparse

from ._args import renamed_option
from ._grid import add_run_options, add_solve_options, parse_axis_items, run_and_report


def _actions(parser: argparse.ArgumentParser) -> argparse._SubParsersAction:
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))


def register(sub: argparse._SubParsersAction) -> None:
    """Add `grid` to the `tendon` and `mtu` families already registered in `sub`."""
    t = _actions(sub.choices["tendon"]).add_parser(
        "grid", help="resumable grid of TendonParams fields: stiffness and stress at strains",
        description="Outer product of --axis NAME=VALUES (TendonParams fields, e.g. "
                    "E_hat=0.8e9:1.2e9:0.1e9) over the tendon law; per member the "
                    "stiffness k_t = E_t A_t / x_o (N/m) and the stress at --strains.")
    t.add_argument("--axis", action="append", default=[], metavar="NAME=VALUES",
                   required=True, help="a TendonParams field and its values")
    t.add_argument("--strains", default="0.01,0.02,0.04", help="tissue strains (-)")
    t.add_argument("--tendon-model", default="multiscale", choices=("multiscale", "linear"),
                   help="the [M12] multiscale law or its linear bound")
    renamed_option(t, "--law", "--tendon-model")
    add_run_options(t, chunk=256, out="tendax-out/tendon-grid.zarr")
    t.set_defaults(func=run_tendon_grid)

    m = _actions(sub.choices["mtu"]).add_parser(
        "grid", help="resumable grid of MTUParams fields: peak force, time to half peak",
        description="Outer product of --axis NAME=VALUES (dotted MTUParams fields, e.g. "
                    "muscle.F_max=20:30:5, tendon.eta_t=2,4) over the fixed-end "
                    "contraction under the default tetanus; per member the peak force (N) "
                    "and the time to half the peak (s).")
    m.add_argument("--axis", action="append", default=[], metavar="NAME=VALUES",
                   required=True, help="a dotted MTUParams field and its values")
    m.add_argument("--t1", type=float, default=1.0, help="final time (s)")
    m.add_argument("--saves", type=int, default=1001, help="save times in [0, t1]")
    m.add_argument("--tendon-model", default="multiscale", choices=("multiscale", "linear"),
                   help="tendon law: the [M12] multiscale collagen tendon or a linear one")
    add_solve_options(m, rtol=1e-8, atol=1e-10, max_steps=100_000)
    add_run_options(m, chunk=64, out="tendax-out/mtu-grid.zarr")
    m.set_defaults(func=run_mtu_grid)


def _run(model, args) -> int:
    from ..grid import run_grid

    axes = parse_axis_items(args.axis)
    return run_and_report(lambda executor: run_grid(
        model, axes, chunk_size=args.chunk, out=args.out, resume=not args.restart,
        executor=executor, progress=not args.no_progress, max_chunks=args.max_chunks,
    ), args)


def run_tendon_grid(args: argparse.Namespace) -> int:
    """Run (or resume) a tendon grid and print a one-line summary."""
    from ..grid import tendon_model
    from ._args import parse_range

    return _run(tendon_model(strains=parse_range(args.strains), tendon_model=args.tendon_model),
                args)


def run_mtu_grid(args: argparse.Namespace) -> int:
    """Run (or resume) an MTU grid and print a one-line summary."""
    from ..grid import mtu_model

    return _run(mtu_model(t1=args.t1, n_save=args.saves, tendon_model=args.tendon_model,
                          rtol=args.rtol, atol=args.atol, max_steps=args.max_steps), args)
