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

    from ._args import parse_range

    parts = [p.strip() for p in text.split(",") if p.strip()]
    values = [parse_range(p) for p in parts]
    if not values:
        raise ValueError("--freqs is empty; pass e.g. 0.25:3:0.25 or 1.5,1.75.")
    return np.unique(np.concatenate(values))


def frequencies(text: str):
    """argparse `type` of `--freqs`: `parse_freqs`, every value finite and > 0.

    Raised as `argparse.ArgumentTypeError`, so argparse names the option.
    """
    import numpy as np

    try:
        freqs = parse_freqs(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"{err} (e.g. 0.25:3:0.25,1.625 or 1.5,1.75)") \
            from None
    if not np.all(np.isfinite(freqs) & (freqs > 0)):
        raise argparse.ArgumentTypeError(f"frequencies must be finite and > 0 Hz, got {text!r}")
    return freqs


LEGEND = [
    "Columns: λ1, λ2, λ3 the three slow Lyapunov exponents (1/s), averaged over the window;",
    "±conv. the convergence band of λ1: its largest change over the window's second half;",
    "λ4 + β the stiff exponent plus the damping rate β: ≈ 0 checks λ4 ≈ -β (from the "
    "Jacobian trace);",
    "λ1/f the largest exponent per forcing period; f ln‖μ‖ the contraction rate of the "
    "(X2, X2') section",
    "from an affine fit x_(k+1) = A x_k + b (μ the eigenvalues of A), an estimate of the X2 "
    "pair's exponents",
    "independent of the tangent integration; ρ the rotation number of that section about "
    "its fixed point;",
    "locked q the period q <= 20 of frequency locking (ρ = p/q), or no; f_free/f the free X2 "
    "oscillation",
    "over the forcing frequency; f_X2,peak/f the largest spectral peak of X2 over f; verdict "
    "'chaotic'",
    "only if λ1 > 3 (±conv.) + 2 / window, 'undecided' if |λ1| is within that band and the "
    "band exceeds 0.05 f",
    "(the window is too short to judge the sign: under 40 forcing periods), else "
    "'non-chaotic'.",
]
"""The legend printed under the table and written to `lyapunov.md`."""


def window_cost(freqs, window: float, transient: float, intervals: int, saves: int) -> dict:
    """What a `tendax string lyapunov` run integrates, before running it.

    **Arguments:** `freqs` (Hz); `window`, `transient` (s); `intervals` QR intervals;
    `saves` samples per interval.

    **Returns:** a dict: `periods` (list, forcing periods averaged per frequency, as
    `tendax.string.window_periods`), `model_time` (s, transient + window summed over
    the frequencies), `forcing_periods` (the same in forcing periods), `samples`
    (trajectory samples kept per frequency).
    """
    import numpy as np

    from ..string._lyapunov import window_periods

    periods = np.array(window_periods(freqs, window, intervals * saves))
    windows = periods / np.asarray(freqs)
    work = periods + transient * np.asarray(freqs)
    return dict(periods=periods.tolist(), model_time=float(np.sum(windows + transient)),
                work=work.tolist(), forcing_periods=float(np.sum(work)),
                samples=intervals * saves)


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
            f"| {lyapunov_verdict(lam[0], rows['spread'][i][0], rows['window'][i], f)} |"
        )
    return lines


LYAPUNOV_DESCRIPTION = """\
Lyapunov spectrum of the [P14] string model and the rotation number of the X2
Poincaré section, for every frequency of --freqs (tendax.string.lyapunov_sweep).

The cost grows linearly with the number of frequencies and with --transient + --window:
each frequency integrates the 4-D state and a tangent frame (Q' = J Q) through
--intervals QR re-orthonormalisations. The command prints what it will integrate before
starting, runs --batch frequencies per solve with a progress bar, and estimates the
remaining time after the first solve (which also compiles). Prints a table with a legend
of its columns; writes lyapunov.md, lyapunov.json, lyapunov.npz and lyapunov.png."""


def add_lyapunov_parser(actions: argparse._SubParsersAction) -> None:
    """Register `tendax string lyapunov` under the `tendax string` subparsers."""
    from ._args import TOLERANCE_HELP
    from ._help import RawHelpFormatter

    ly = actions.add_parser(
        "lyapunov", help="Lyapunov spectrum and X2 rotation number across a sweep [P14]",
        description=LYAPUNOV_DESCRIPTION, formatter_class=RawHelpFormatter,
    )
    ly.add_argument("--freqs", type=frequencies, default=DEFAULT_FREQS,
                    help="comma list of frequencies or start:stop:step ranges (Hz)")
    ly.add_argument("--window", type=float, default=400.0,
                    help="averaging time per frequency (s), rounded to whole periods")
    ly.add_argument("--transient", type=float, default=40.0,
                    help="time simulated first and discarded (s)")
    ly.add_argument("--intervals", type=int, default=400,
                    help="QR re-orthonormalisations per window")
    ly.add_argument("--saves", type=int, default=64,
                    help="trajectory samples per QR interval (for the section and spectrum)")
    ly.add_argument("--forcing", default="additive", choices=("additive", "parametric"),
                    help="how the muscle command enters the model")
    ly.add_argument("--solver", default=None,
                    help="kvaerno3, kvaerno5 or trbdf2 (default: Kvaerno5 with full Newton)")
    ly.add_argument("--rtol", type=float, default=1e-8, help=TOLERANCE_HELP["rtol"])
    ly.add_argument("--atol", type=float, default=1e-10, help=TOLERANCE_HELP["atol"])
    ly.add_argument("--max-steps", type=int, default=200_000,
                    help="solver step budget per QR interval")
    ly.add_argument("--batch", type=int, default=4,
                    help="frequencies per vmapped solve, each batch one step of the progress "
                         "bar; a short last batch is padded so one compilation serves all "
                         "(measured on 2 CPU cores: 4 per solve ran 1.6x faster than 1)")
    ly.add_argument("--out", default="tendax-out/string-lyapunov", help="output directory")
    ly.add_argument("--no-figures", action="store_true", help="skip the PNG figure")
    ly.add_argument("--no-progress", action="store_true",
                    help="no progress bar (it refreshes every 30 s when stderr is not a "
                         "terminal)")
    ly.set_defaults(func=run_lyapunov)


def _concat(parts: list[dict]) -> dict:
    """Join the row dicts of several `lyapunov_sweep` calls along the frequency axis.

    `sections` (F, K, 2) is NaN-padded to the longest K, as `lyapunov_sweep` does.
    """
    import numpy as np

    out = {}
    for key in parts[0]:
        arrays = [np.asarray(p[key]) for p in parts]
        if key == "sections":
            k = max(a.shape[1] for a in arrays)
            arrays = [np.concatenate([a, np.full((a.shape[0], k - a.shape[1], 2), np.nan)],
                                     axis=1) for a in arrays]
        out[key] = np.concatenate(arrays, axis=0)
    return out


def _solve_in_batches(params, freqs, args, work) -> dict:
    """`lyapunov_sweep` over `freqs` in batches of `args.batch`, with a progress bar.

    `work` is the forcing periods each frequency integrates. The bar shows one
    remaining-time estimate (tqdm's own, which assumes every frequency costs the same
    and counts the compile, is left out): the time per forcing period of the batches
    after the first, times the periods left; after the first batch alone, that batch's
    rate (an overestimate by the compile time, which only the first batch pays).
    """
    import warnings

    import numpy as np
    from tqdm import tqdm

    from .._internal._errors import PlausibilityWarning
    from .._internal._progress import bar_options
    from ..string import lyapunov_sweep

    batch = min(int(args.batch), len(freqs))
    parts = []
    work = np.asarray(work, dtype=float)
    fmt = "{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]"
    first = later = later_work = 0.0
    with tqdm(total=len(freqs), unit="freq", desc="lyapunov", bar_format=fmt,
              **bar_options(not args.no_progress)) as bar:
        for i in range(0, len(freqs), batch):
            chunk = freqs[i : i + batch]
            # Padded with its last frequency to the batch size: the same compiled solve.
            padded = np.concatenate([chunk, np.full(batch - len(chunk), chunk[-1])])
            start = time.perf_counter()
            with warnings.catch_warnings():
                # The table's verdict column and the figure carry the caveat.
                warnings.simplefilter("ignore", PlausibilityWarning)
                rows = lyapunov_sweep(
                    params, padded, window=args.window, transient=args.transient,
                    n_qr=args.intervals, saves=args.saves, forcing=args.forcing,
                    solver=args.solver, rtol=args.rtol, atol=args.atol,
                    max_steps=args.max_steps,
                )
            parts.append({k: np.asarray(v)[: len(chunk)] for k, v in rows.items()})
            took = time.perf_counter() - start
            done = float(np.sum(work[i : i + len(chunk)]))
            if i == 0:
                first, first_work = took, done
            else:
                later, later_work = later + took, later_work + done
            rate = later / later_work if later_work else first / first_work
            left = rate * float(np.sum(work[i + len(chunk) :]))
            bar.update(len(chunk))
            # Drawn once per batch (each takes seconds to minutes), in a log file too.
            bar.set_postfix_str(f"{chunk[-1]:g} Hz, last {took:.0f} s"
                                + (f", ~{left:.0f} s left" if left else ""), refresh=True)
    return _concat(parts)


def run_lyapunov(args: argparse.Namespace) -> int:
    """Run the sweep; print the table; write `lyapunov.{md,json,npz}` and the figure.

    `lyapunov.npz` holds the arrays of `tendax.string.lyapunov_sweep` (names, shapes
    and units in its docstring).
    """
    import numpy as np

    # The models (and jax) load only here, after the arguments parsed.
    from .._internal._validate import check_positive
    from ..string import StringParams, lyapunov_verdict

    freqs = args.freqs
    check_positive("--window", args.window, unit="s")
    if args.transient < 0 or args.intervals < 1 or args.saves < 1 or args.batch < 1:
        raise ValueError("need --transient >= 0 and --intervals, --saves, --batch >= 1.")
    params = StringParams()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cost = window_cost(freqs, args.window, args.transient, args.intervals, args.saves)
    print(f"tendax string lyapunov: {len(freqs)} frequencies {freqs.min():g}-{freqs.max():g} "
          f"Hz; each integrates {args.transient:g} s of transient + a ~{args.window:g} s "
          f"window (state + tangent frame, {args.intervals} QR intervals): "
          f"{cost['model_time']:.0f} s of model time, {cost['forcing_periods']:.0f} forcing "
          f"periods in all; {min(args.batch, len(freqs))} frequencies per solve", flush=True)
    start = time.perf_counter()
    rows = _solve_in_batches(params, freqs, args, np.asarray(cost["work"]))
    wall = time.perf_counter() - start
    beta = float(params.beta)
    lines = table(rows, beta)
    print("\n".join(lines))
    print("\n".join(LEGEND))
    print(f"beta = {beta:.6e} 1/s; wall time {wall:.1f} s; solver steps "
          f"{int(rows['num_steps'].max())} (largest member)")
    np.savez(out / "lyapunov.npz", **rows)
    settings = dict(window=args.window, transient=args.transient, intervals=args.intervals,
                    saves=args.saves, forcing=args.forcing, batch=args.batch,
                    solver=args.solver or "kvaerno5+newton", rtol=args.rtol, atol=args.atol,
                    wall_s=wall)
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
                                      rows["window"][i], f),
             num_steps=int(rows["num_steps"][i]))
        for i, f in enumerate(rows["freqs"])
    ]
    (out / "lyapunov.json").write_text(json.dumps(
        dict(settings=settings, beta=beta, results=records), indent=2))
    (out / "lyapunov.md").write_text("\n".join(lines) + "\n\n" + "\n".join(LEGEND) + "\n")
    if not args.no_figures:
        from ._figures import close, use_file_backend

        use_file_backend()
        from ..plot import plot_lyapunov_sweep

        close(plot_lyapunov_sweep(rows, params, out / "lyapunov.png"))
    print(f"wrote {out}/lyapunov.{{md,json,npz}}" + ("" if args.no_figures else " and .png"))
    return 0
