"""`tendax string ...` subcommands: `sweep` (here), `grid` and `lyapunov`.

`tendax string sweep` runs the [P14] frequency sweep of the figures, writes
`sweep.npz` (`tendax.string.save_sweep`, array names in its module docstring) and
the figures (`tendax.plot.write_sweep_figures`).
"""

from __future__ import annotations

import argparse
import pathlib
import time

EXTRA_FREQS = (1.625, 1.875)
"""Frequencies (Hz) of the [P14] figures beyond the 0.25:3:0.25 grid: the 0.125
Hz-resolution look at 1.5-2 Hz (Fig. 5)."""
LOW_FREQ = 0.125
"""The low-frequency case of [P14] Fig. 2 (Hz), run as a second, short solve: inside
the batched sweep its long period (8 s) would set the lock-step cost of every member."""
LOW_PERIODS = 4
"""Forcing periods simulated of the `LOW_FREQ` case."""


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
    sweep_job(
        freqs=parse_range(args.freqs), n_periods=args.periods, n_transient=args.transient,
        samples_per_period=args.samples, solver=args.solver, rtol=args.rtol,
        atol=args.atol, out=args.out, figures=not args.no_figures,
    )
    return 0


def sweep_job(*, freqs, n_periods: int = 30, n_transient: int = 5,
              samples_per_period: int = 64, solver: str = "kvaerno5", rtol: float = 1e-8,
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
    import numpy as np

    # The models (and jax) load only here, after the arguments parsed.
    from ..string import StringParams, load_sweep, save_sweep, sweep

    params = StringParams() if params is None else params
    out = pathlib.Path(out)
    requested = np.asarray(freqs, dtype=float)
    all_freqs = np.unique(np.round(np.concatenate([requested, EXTRA_FREQS]), 12))
    print(
        f"tendax string sweep: {all_freqs.size} frequencies {all_freqs.min():g}-"
        f"{all_freqs.max():g} Hz, {n_transient}+{n_periods} periods, rtol={rtol:g}, "
        f"solver={solver} (one batched solve)",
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
    low = sweep(params, [LOW_FREQ], n_periods=LOW_PERIODS, n_transient=0,
                samples_per_period=256, solver=solver, rtol=rtol, atol=atol)
    path = save_sweep(out / "sweep.npz", result, params, low=low, solver=solver,
                      rtol=rtol, atol=atol, forcing="additive")
    print(f"wrote {path}", flush=True)
    if figures:
        from ._figures import use_file_backend

        use_file_backend()
        from ..plot import write_sweep_figures

        for fig_path in write_sweep_figures(load_sweep(path), out):
            print(f"wrote {fig_path}", flush=True)
    return out
