"""`tendax string lyapunov`: Lyapunov exponents and X2 frequency locking across a sweep.

The science is `tendax.string.lyapunov_sweep` (spectra, rotation numbers, locking,
[P14] and `docs/string.md`, results 6-7); this module parses the
arguments, prints the table and writes the files and the figure.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time
from fractions import Fraction

DEFAULT_FREQS = "0.25:3.0:0.25,1.625,1.875"


def parse_freqs(text: str):
    """Comma-separated items, each a frequency or a `start:stop:step` range (Hz).

    **Raises:** `ValueError` for a malformed item or an empty list.
    """
    import numpy as np

    from ._string import parse_range

    parts = [p.strip() for p in text.split(",") if p.strip()]
    values = [parse_range(p) if ":" in p else np.array([float(p)]) for p in parts]
    if not values:
        raise ValueError("--freqs is empty; pass e.g. 0.25:3:0.25 or 1.5,1.75.")
    return np.unique(np.concatenate(values))


def table(rows, beta) -> list[str]:
    """Markdown table of a sweep.

    **Arguments:**

    - `rows`: the dict of `tendax.string.lyapunov_sweep`.
    - `beta`: the damping rate `beta` (1/s) of its parameters (`λ4 + β` is printed).

    **Returns:** the lines of the table, a header, a rule and one row per frequency.
    """
    from ..string import lyapunov_verdict

    head = ("| f (Hz) | window (s) | λ1 (1/s) | ±conv. | λ2 (1/s) | λ3 (1/s) | λ4 + β (1/s) "
            "| λ1/f | f ln‖μ‖ (1/s) | ρ = frac(f_free/f) | locked q | f_free/f "
            "| f_X2,peak/f | verdict |")
    lines = [head, "|" + "---|" * 14]
    for i, f in enumerate(rows["freqs"]):
        lam = rows["exponents"][i]
        q = int(rows["locked_period"][i])
        lock = "no" if q == 0 else f"{q} ({Fraction(rows['rho'][i]).limit_denominator(q)})"
        lines.append(
            f"| {f:.3f} | {rows['window'][i]:.0f} | {lam[0]:+.4f} | {rows['spread'][i][0]:.4f} "
            f"| {lam[1]:+.4f} | {lam[2]:+.4f} | {lam[3] + beta:+.4f} | {lam[0] / f:+.4f} "
            f"| {rows['section_rate'][i]:+.4f} "
            f"| {rows['rho'][i]:.4f} | {lock} | {rows['free_ratio'][i]:.4f} "
            f"| {rows['dominant_ratio'][i]:.3f} "
            f"| {lyapunov_verdict(lam[0], rows['spread'][i][0], rows['window'][i])} |"
        )
    return lines


def add_lyapunov_parser(actions: argparse._SubParsersAction) -> None:
    """Register `tendax string lyapunov` under the `tendax string` subparsers."""
    ly = actions.add_parser(
        "lyapunov", help="Lyapunov spectrum and X2 rotation number across a sweep [P14]"
    )
    ly.add_argument("--freqs", default=DEFAULT_FREQS,
                    help="comma list of frequencies or start:stop:step ranges (Hz)")
    ly.add_argument("--window", type=float, default=400.0,
                    help="averaging time per frequency (s), rounded to whole periods")
    ly.add_argument("--transient", type=float, default=40.0, help="discarded time (s)")
    ly.add_argument("--intervals", type=int, default=400, help="QR intervals per window")
    ly.add_argument("--saves", type=int, default=64, help="samples per QR interval")
    ly.add_argument("--forcing", default="additive", help="additive|parametric")
    ly.add_argument("--solver", default=None, help="kvaerno3|kvaerno5|trbdf2 (default: "
                    "Kvaerno5 with full Newton)")
    ly.add_argument("--rtol", type=float, default=1e-8)
    ly.add_argument("--atol", type=float, default=1e-10)
    ly.add_argument("--max-steps", type=int, default=200_000, help="steps per interval")
    ly.add_argument("--out", default="tendax-out/string-lyapunov", help="output directory")
    ly.add_argument("--no-figures", action="store_true", help="skip the PNG figure")
    ly.set_defaults(func=run_lyapunov)


def run_lyapunov(args: argparse.Namespace) -> int:
    """Run the sweep; print the table; write `lyapunov.{md,json,npz}` and the figure.

    `lyapunov.npz` holds the arrays of `tendax.string.lyapunov_sweep` (names, shapes
    and units in its docstring).
    """
    import numpy as np

    # The models (and jax) load only here, after the arguments parsed.
    from .._internal._validate import check_choice, check_positive
    from ..string import FORCINGS, StringParams, lyapunov_sweep, lyapunov_verdict

    check_choice("forcing", args.forcing, FORCINGS)
    freqs = parse_freqs(args.freqs)
    check_positive("--freqs", freqs, unit="Hz")
    check_positive("--window", args.window, unit="s")
    if args.transient < 0 or args.intervals < 1 or args.saves < 1:
        raise ValueError("need --transient >= 0, --intervals >= 1 and --saves >= 1.")
    params = StringParams()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"tendax string lyapunov: {len(freqs)} frequencies, window ~{args.window:g} s, "
          f"one vmapped solve (compiling, then integrating) ...", flush=True)
    start = time.perf_counter()
    rows = lyapunov_sweep(
        params, freqs, window=args.window, transient=args.transient,
        n_qr=args.intervals, saves=args.saves, forcing=args.forcing, solver=args.solver,
        rtol=args.rtol, atol=args.atol, max_steps=args.max_steps,
    )
    wall = time.perf_counter() - start
    beta = float(params.beta)
    lines = table(rows, beta)
    print("\n".join(lines))
    print(f"beta = {beta:.6e} 1/s; wall time {wall:.1f} s; solver steps "
          f"{int(rows['num_steps'].max())} (largest member)")
    np.savez(out / "lyapunov.npz", **rows)
    settings = dict(window=args.window, transient=args.transient, intervals=args.intervals,
                    saves=args.saves, forcing=args.forcing, solver=args.solver or
                    "kvaerno5+newton", rtol=args.rtol, atol=args.atol, wall_s=wall)
    records = [
        dict(freq=float(f), window_s=float(rows["window"][i]),
             periods=int(rows["periods"][i]),
             exponents=[float(x) for x in rows["exponents"][i]],
             spread=[float(x) for x in rows["spread"][i]],
             section_rate=float(rows["section_rate"][i]),
             rho=float(rows["rho"][i]), locked_period=int(rows["locked_period"][i]),
             free_ratio=float(rows["free_ratio"][i]),
             dominant_ratio=float(rows["dominant_ratio"][i]),
             verdict=lyapunov_verdict(rows["exponents"][i][0], rows["spread"][i][0],
                                      rows["window"][i]),
             num_steps=int(rows["num_steps"][i]))
        for i, f in enumerate(rows["freqs"])
    ]
    (out / "lyapunov.json").write_text(json.dumps(
        dict(settings=settings, beta=beta, results=records), indent=2))
    (out / "lyapunov.md").write_text("\n".join(lines) + "\n")
    if not args.no_figures:
        from ._figures import close, use_file_backend

        use_file_backend()
        from ..plot import plot_lyapunov_sweep

        close(plot_lyapunov_sweep(rows, params, out / "lyapunov.png"))
    print(f"wrote {out}/lyapunov.{{md,json,npz}}" + ("" if args.no_figures else " and .png"))
    return 0
