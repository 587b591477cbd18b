"""`tendax string ...` subcommands: `sweep` (here), `grid` and `lyapunov`.

`tendax string sweep` runs the [P14] frequency sweep of the figures, writes
`sweep.npz` (`tendax.string.save_sweep`, array names in its module docstring) and
the figures (`tendax.plot.write_sweep_figures`).
"""

from __future__ import annotations

import argparse
import pathlib
import time

from ._args import TOLERANCE_HELP, frequencies
from ._help import RawHelpFormatter
from ._jax_setup import add_devices_option

EXTRA_FREQS = (1.625, 1.875)
"""Frequencies (Hz) of the [P14] figures beyond the 0.25:3:0.25 grid: the 0.125
Hz-resolution look at 1.5-2 Hz (Fig. 5)."""
LOW_FREQ = 0.125
"""The low-frequency case of [P14] Fig. 2 (Hz), run as a second, short solve: inside
the batched sweep its long period (8 s) would set the lock-step cost of every member."""
LOW_PERIODS = 4
"""Forcing periods simulated of the `LOW_FREQ` case."""


SWEEP_DESCRIPTION = f"""\
Frequency sweep of the [P14] string model: one batched solve over the frequencies,
saved as sweep.npz, and the figures of [P14] Figs 2-10 as PNGs.

Besides --freqs the command always runs {EXTRA_FREQS[0]} and {EXTRA_FREQS[1]} Hz (with
1.5, 1.75 and 2 Hz they make the 0.125 Hz steps of the beating figure, Fig. 5) and a
separate, short {LOW_FREQ} Hz run ({LOW_PERIODS} periods, Fig. 2); the output lists them.
A figure the frequencies cannot draw (Fig. 6 needs 1.75 Hz) is skipped with a message."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register `tendax string sweep`."""
    string = sub.add_parser("string", help="dissipative string model [P14]",
                            description="The dissipative string model of [P14].")
    actions = string.add_subparsers(dest="action", required=True)
    sw = actions.add_parser(
        "sweep", help="frequency sweep with Poincaré maps and the [P14] figures",
        description=SWEEP_DESCRIPTION, formatter_class=RawHelpFormatter,
    )
    sw.add_argument("--freqs", type=frequencies, default="0.25:3.0:0.25",
                    help="forcing frequencies (Hz): start:stop:step (stop included) or "
                         f"a,b,c; {EXTRA_FREQS[0]} and {EXTRA_FREQS[1]} Hz are added")
    sw.add_argument("--periods", type=int, default=30,
                    help="forcing periods after the transient: points per Poincaré section")
    sw.add_argument("--transient", type=int, default=5,
                    help="forcing periods simulated first and discarded")
    sw.add_argument("--samples", type=int, default=64, help="saved samples per forcing period")
    sw.add_argument("--solver", default="rodas5p",
                    help="stiff solver by name: rodas5p (Rosenbrock, the library default), "
                         "rodas4, kvaerno5, kvaerno3 or trbdf2")
    sw.add_argument("--rtol", type=float, default=1e-8, help=TOLERANCE_HELP["rtol"])
    sw.add_argument("--atol", type=float, default=1e-10, help=TOLERANCE_HELP["atol"])
    sw.add_argument("--out", default="tendax-out/string",
                    help="output directory (sweep.npz and the PNGs)")
    sw.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    sw.add_argument("--no-progress", action="store_true",
                    help="no progress bar (it refreshes every 30 s when stderr is not a "
                         "terminal)")
    add_devices_option(sw)
    sw.set_defaults(func=run_sweep)
    from ._grid import add_grid_parser
    from ._lyapunov import add_lyapunov_parser

    add_grid_parser(actions)
    add_lyapunov_parser(actions)


def run_sweep(args: argparse.Namespace) -> int:
    """Run the sweep, save `sweep.npz` and the figures."""
    sweep_job(
        freqs=args.freqs, n_periods=args.periods, n_transient=args.transient,
        samples_per_period=args.samples, solver=args.solver, rtol=args.rtol,
        atol=args.atol, out=args.out, figures=not args.no_figures,
        progress=not args.no_progress,
    )
    return 0


def sweep_job(*, freqs, n_periods: int = 30, n_transient: int = 5,
              samples_per_period: int = 64, solver: str = "rodas5p", rtol: float = 1e-8,
              atol: float = 1e-10, out="tendax-out/string", figures: bool = True,
              params=None, progress: bool = True) -> pathlib.Path:
    """The `tendax string sweep` job: one batched sweep, `sweep.npz`, the figures.

    The requested frequencies and `EXTRA_FREQS` run together in one batched solve
    (`tendax.string.sweep`); the `LOW_FREQ` case of Fig. 2 runs as a second short
    solve. Progress and the files written are printed.

    **Arguments:**

    - `freqs`: the requested forcing frequencies (Hz).
    - `n_periods`, `n_transient`, `samples_per_period`, `solver`, `rtol`, `atol`:
      as `tendax.string.sweep`.
    - `out`: output folder.
    - `figures`: also write the PNG figures.
    - `params`: a `StringParams` (None: [P14, Table 1]).
    - `progress`: show the progress bar of the batched solve.

    **Returns:** the output folder.
    """
    import jax
    import numpy as np

    # The models (and jax) load only here, after the arguments parsed.
    from ..string import StringParams, load_sweep, save_sweep, sweep

    params = StringParams() if params is None else params
    out = pathlib.Path(out)
    requested = np.asarray(freqs, dtype=float)
    all_freqs = np.unique(np.round(np.concatenate([requested, EXTRA_FREQS]), 12))
    added = [f for f in EXTRA_FREQS if not np.any(np.abs(requested - f) < 1e-9)]
    extra = (f"; added {' and '.join(f'{f:g}' for f in added)} Hz for Fig. 5" if added
             else "")
    print(
        f"tendax string sweep: {all_freqs.size} frequencies {all_freqs.min():g}-"
        f"{all_freqs.max():g} Hz{extra}, {n_transient}+{n_periods} periods, "
        f"rtol={rtol:g}, solver={solver} (one batched solve on {len(jax.devices())} "
        f"device(s)), then a {LOW_FREQ:g} Hz run "
        f"for Fig. 2",
        flush=True,
    )
    start = time.perf_counter()
    result = sweep(
        params, all_freqs, n_periods=n_periods, n_transient=n_transient,
        samples_per_period=samples_per_period, solver=solver, rtol=rtol, atol=atol,
        progress=progress,
    )
    result.ys.block_until_ready()
    print(f"solved in {time.perf_counter() - start:.1f} s "
          f"(max {int(np.max(result.num_steps))} steps)", flush=True)
    start = time.perf_counter()
    low = sweep(params, [LOW_FREQ], n_periods=LOW_PERIODS, n_transient=0,
                samples_per_period=256, solver=solver, rtol=rtol, atol=atol)
    low.ys.block_until_ready()
    print(f"solved the {LOW_FREQ:g} Hz run ({LOW_PERIODS} periods) in "
          f"{time.perf_counter() - start:.1f} s", flush=True)
    path = save_sweep(out / "sweep.npz", result, params, low=low, solver=solver,
                      rtol=rtol, atol=atol, forcing="additive")
    print(f"wrote {path}", flush=True)
    if figures:
        from ._figures import use_file_backend

        use_file_backend()
        from ..plot import write_sweep_figures

        write_sweep_figures(load_sweep(path), out, report=lambda line: print(line, flush=True))
    return out
