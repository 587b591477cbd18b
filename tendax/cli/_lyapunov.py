"""`tendax string lyapunov`: Lyapunov exponents and X2 frequency locking across a sweep.

Answers [P14]'s "quasi-periodic, not chaotic" reading of its Poincaré sections
(`../shared/spec/MODELS.md` §1 items 6-7) with numbers: for every forcing frequency the
full Lyapunov spectrum of the 4-D flow (`tendax.dynamics.lyapunov_spectrum`; the
stiff exponent ~ -beta from the Jacobian trace) and the rotation number of the `X2`
stroboscopic section (`tendax.dynamics.rotation_number`), lifted to the ratio
`f_free / f` of the free `X2` oscillation to the forcing.
"""

from __future__ import annotations

import argparse
import json
import math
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


def window_periods(freqs, window: float, total_samples: int, min_spp: int = 8):
    """Whole forcing periods `N_f` per frequency, each a divisor of `total_samples`.

    The averaging window of frequency `f` is `N_f / f ~ window` seconds, with `N_f`
    the divisor of `total_samples` nearest `f * window` (and at most
    `total_samples / min_spp`), so the `total_samples` trajectory samples that every
    frequency shares (one compiled, vmapped solve) fall on `spp = total_samples / N_f`
    per forcing period and the stroboscopic section is every `spp`-th sample.

    **Raises:** `ValueError` when no divisor fits.
    """
    divisors = [d for d in range(1, total_samples // min_spp + 1) if total_samples % d == 0]
    if not divisors:
        raise ValueError(f"total samples {total_samples} too few for {min_spp} per period.")
    out = []
    for f in freqs:
        target = f * window
        out.append(min(divisors, key=lambda d: (abs(math.log(d / target)), d)))
    return out


def section_focus(section):
    """Least-squares affine map `x_{k+1} = A x_k + b` of a 2-D section: `(p, mu)`.

    `p = (I - A)^-1 b` is the fixed point the section turns about (for a spiral that
    converges onto a period-1 orbit the points' mean is off it, so this is the centre
    handed to `rotation_number`), and the eigenvalues `mu` of `A` give the contraction
    per forcing period: `f log|mu|` (1/s) estimates the exponents of the `X2` pair
    independently of the tangent integration. Falls back to the mean when the fit is
    singular (e.g. all points equal).
    """
    import numpy as np

    mean, std = section.mean(axis=0), section.std(axis=0)
    if np.any(std == 0):
        return mean, np.full(2, np.nan + 0j)
    z = (section - mean) / std
    design = np.hstack([z[:-1], np.ones((len(z) - 1, 1))])
    coef, *_ = np.linalg.lstsq(design, z[1:], rcond=None)
    a, b = coef[:2].T, coef[2]
    try:
        fixed = np.linalg.solve(np.eye(2) - a, b)
    except np.linalg.LinAlgError:
        return mean, np.full(2, np.nan + 0j)
    return mean + std * fixed, np.linalg.eigvals(a)


def string_lyapunov_sweep(params, freqs, *, window=400.0, transient=40.0, n_qr=400,
                          saves=64, forcing="additive", solver=None, rtol=1e-8,
                          atol=1e-10, max_steps=200_000):
    """Spectra and rotation numbers of the string model [P14, eq. 17] over frequencies.

    All frequencies run in one `jax.vmap` of `tendax.dynamics.lyapunov_spectrum` from
    `X(0) = 0`: transient `[0, transient]`, averaging window `N_f / f ~ window` s
    (see `window_periods`), `n_qr` re-orthonormalisations, `saves` samples per
    interval. Then per frequency: the rotation number of the `(X2, X2')` section,
    the locked period (`tendax.dynamics.locked_period`, tolerance 1e-6 of the
    section's extent), and the spectral peaks of `X2`.

    **Returns:** a dict of NumPy arrays / lists (see `run_lyapunov` for the names).
    """
    import jax
    import jax.numpy as jnp
    import numpy as np

    from ..dynamics._lyapunov import lyapunov_spectrum
    from ..dynamics._rotation import frequency_ratio, locked_period, rotation_number, spectral_peak
    from ..string._model import vector_field

    freqs = np.asarray(freqs, dtype=float)
    total = int(n_qr) * int(saves)
    periods = np.array(window_periods(freqs, window, total))
    y0 = jnp.zeros(4) if forcing == "additive" else jnp.array([1e-3, 0.0, 0.0, 0.0])

    def one(f, n_f, t_tr):
        return lyapunov_spectrum(
            vector_field, y0, (params, f, forcing), t_transient=t_tr,
            t1=t_tr + n_f / f, n_qr=int(n_qr), saves_per_interval=int(saves),
            solver=solver, rtol=rtol, atol=atol, max_steps=max_steps, throw=False,
        )

    spec = jax.vmap(one)(jnp.asarray(freqs), jnp.asarray(periods, dtype=float),
                         jnp.full(freqs.shape, float(transient)))
    from .._internal._errors import raise_if_failed

    raise_if_failed(spec.result, what="tendax string lyapunov", max_steps=max_steps)
    running = np.asarray(spec.running)
    ys = np.asarray(spec.ys)
    half = running.shape[1] // 2
    rows = dict(
        freqs=freqs, periods=periods, window=periods / freqs,
        exponents=np.asarray(spec.exponents), running=running,
        ts_qr=np.asarray(spec.ts_qr), mean_trace=np.asarray(spec.mean_trace),
        num_steps=np.asarray(spec.num_steps),
        # Convergence: the largest change of each estimate over the window's 2nd half.
        spread=np.max(np.abs(running[:, half:] - running[:, -1:]), axis=1),
    )
    rho, locked, dominant, free, ratio, sections, decay = [], [], [], [], [], [], []
    for i, f in enumerate(freqs):
        spp = total // int(periods[i])
        section = ys[i, spp - 1 :: spp][:, [1, 3]]
        extent = np.ptp(section, axis=0)
        centre, mu = section_focus(section)
        r = float(rotation_number(section, centre=centre,
                                  tol=1e-9 * float(np.max(np.abs(ys[i, :, 1])))))
        decay.append(f * np.log(np.max(np.abs(mu))))
        q = locked_period(section, tol=1e-6 * extent + 1e-300,
                          max_period=min(20, len(section) - 1))
        x2 = ys[i, :, 1]
        dt = 1.0 / (f * spp)
        dom = spectral_peak(x2, dt)
        fr = spectral_peak(x2, dt, exclude_harmonics_of=f)
        rho.append(r)
        locked.append(q)
        dominant.append(dom / f)
        free.append(fr / f)
        ratio.append(float(frequency_ratio(r, fr / f)))
        sections.append(section)
    longest = max(len(x) for x in sections)
    padded = np.full((len(freqs), longest, 2), np.nan)
    for i, x in enumerate(sections):
        padded[i, : len(x)] = x
    rows.update(section_rate=np.array(decay), sections=padded, rho=np.array(rho),
                locked_period=np.array(locked, dtype=int),
                dominant_ratio=np.array(dominant), free_ratio=np.array(ratio),
                free_peak_ratio=np.array(free))
    return rows


def verdict(lam1, spread, window):
    """`"chaotic"` if `lambda_1` clearly exceeds its own convergence band, else
    `"non-chaotic"`: the band is `3 * spread + 2 / window` (finite-time bias ~ 1/T)."""
    return "chaotic" if lam1 > 3 * spread + 2.0 / window else "non-chaotic"


def table(rows, beta) -> list[str]:
    """Markdown table of a sweep."""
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
            f"| {verdict(lam[0], rows['spread'][i][0], rows['window'][i])} |"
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

    `lyapunov.npz` arrays: `freqs` (F,) Hz; `periods` (F,) forcing periods averaged;
    `window` (F,) s; `exponents` (F, 4) 1/s; `running` (F, n_qr, 4) finite-time
    estimates at `ts_qr` (F, n_qr) s; `spread` (F, 4) convergence band; `mean_trace`
    (F,) 1/s; `rho` (F,) rotation number of the (X2, X2') section; `locked_period`
    (F,) (0: not locked up to 20); `free_ratio` (F,) f_free/f; `dominant_ratio` (F,)
    largest X2 spectral peak / f; `free_peak_ratio` (F,) X2 peak off the forcing
    harmonics / f; `section_rate` (F,) `f log|mu|` of the section's affine fit (1/s);
    `sections` (F, K, 2) the (X2, X2') section, NaN-padded; `num_steps` (F,).
    """
    import numpy as np

    from .._internal._validate import check_choice, check_positive
    from ..string._model import FORCINGS, StringParams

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
    rows = string_lyapunov_sweep(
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
             verdict=verdict(rows["exponents"][i][0], rows["spread"][i][0],
                             rows["window"][i]),
             num_steps=int(rows["num_steps"][i]))
        for i, f in enumerate(rows["freqs"])
    ]
    (out / "lyapunov.json").write_text(json.dumps(
        dict(settings=settings, beta=beta, results=records), indent=2))
    (out / "lyapunov.md").write_text("\n".join(lines) + "\n")
    if not args.no_figures:
        from ..plot._lyapunov import plot_lyapunov_sweep

        plot_lyapunov_sweep(rows, params, out / "lyapunov.png")
    print(f"wrote {out}/lyapunov.{{md,json,npz}}" + ("" if args.no_figures else " and .png"))
    return 0
