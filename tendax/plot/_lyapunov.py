"""Figure of `tendax string lyapunov`: exponents and X2 rotation number against f.

matplotlib is imported inside the function, so `import tendax` stays light.
"""

from __future__ import annotations

import numpy as np

from .._internal._verdict import RESOLUTION, lyapunov_verdict


def exponent_band(rows) -> np.ndarray:
    """The uncertainty `b = 3 * spread + 2 / T` (1/s) of the largest exponent, per frequency.

    The same band as `tendax.string.lyapunov_verdict`: three times the convergence
    spread (the largest change of the running estimate over the window's second
    half) plus the finite-time bias ~ 2/T of a window of `T` s (`rows["window"]`;
    no bias term when `rows` has no window).
    """
    spread = np.asarray(rows["spread"], dtype=float)[:, 0]
    window = np.asarray(rows["window"], dtype=float) if "window" in rows else np.inf
    return 3.0 * spread + 2.0 / window


def undecided_sign(rows, resolution: float = RESOLUTION) -> np.ndarray:
    """Where the window is too short to judge the sign of the largest exponent.

    Criterion (per frequency `f`): the largest exponent `lambda1` lies inside its band
    (`|lambda1| <= b`, `exponent_band`) **and** the band is wider than
    `resolution * f`. Inside its band the sign is not resolved; a band that narrow
    says "no chaos faster than one e-fold per `1/resolution` forcing periods", a wider
    one says nothing. With the default 5 % any window of fewer than 40 forcing periods
    fails (its bias `2/T` alone exceeds `0.05 f`).

    **Arguments:** `rows` the dict of `tendax.string.lyapunov_sweep` (`freqs`,
    `exponents`, `spread`, and `window` when known); `resolution` the fraction of `f`.

    **Returns:** a boolean array, one entry per frequency.
    """
    f = np.asarray(rows["freqs"], dtype=float)
    lam1 = np.asarray(rows["exponents"], dtype=float)[:, 0]
    spread = np.asarray(rows["spread"], dtype=float)[:, 0]
    window = np.broadcast_to(np.asarray(rows.get("window", np.inf), dtype=float), f.shape)
    return np.array([lyapunov_verdict(*v, resolution=resolution) == "undecided"
                     for v in zip(lam1, spread, window, f, strict=True)], dtype=bool)


def lyapunov_caveat(rows, resolution: float = RESOLUTION) -> str:
    """The caveat the figure prints, or `""` when every frequency's window suffices."""
    bad = undecided_sign(rows, resolution)
    if not bad.any():
        return ""
    f = np.asarray(rows["freqs"], dtype=float)[bad]
    where = ("every frequency" if bad.all() else "f = " + ", ".join(f"{x:g}" for x in f[:6])
             + (", ..." if f.size > 6 else "") + " Hz")
    window = "the window"
    if "window" in rows:
        T = np.asarray(rows["window"], dtype=float)[bad]
        n = T * f
        span = f"{T.min():.3g} s" + (f"-{T.max():.3g} s" if T.max() > T.min() else "")
        window = f"the window ({span}, {n.min():.0f}-{n.max():.0f} forcing periods)"
    return (f"Caveat: {window} is too short to judge the sign of λ1 at {where}: λ1 lies "
            f"inside its band 3·spread + 2/T, which is wider than {resolution:.0%} of f "
            f"(open markers); there it shows neither chaos nor its absence.")


def plot_lyapunov_sweep(rows, params, path=None, *, resolution: float = RESOLUTION):
    """The slow Lyapunov exponents and the `X2` rotation number against frequency.

    Two panels: the slow exponents with their convergence bands, and the rotation
    number of the `(X2, X2')` section with `frac(f_n / f)` for reference. Where the
    averaging window is too short to judge the sign of `λ1` (`undecided_sign`) its
    marker is open and the upper panel's title carries a caveat.

    **Arguments:**

    - `rows`: the dict of `tendax.string.lyapunov_sweep`.
    - `params`: the `StringParams` of the sweep (for `f_n`).
    - `path`: where to save the PNG (None: don't save).
    - `resolution`: the criterion of `undecided_sign`, a fraction of `f`.

    **Returns:** the matplotlib `Figure`.
    """
    from matplotlib.lines import Line2D

    from ._layout import axes_title, caption, save, subplots

    f = rows["freqs"]
    lam = rows["exponents"]
    spread = rows["spread"]
    bad = undecided_sign(rows, resolution)
    fig, (ax1, ax2) = subplots(2, 1, figsize=(7.5, 8.6), sharex=True)
    for j, (label, marker) in enumerate((("λ1", "o"), ("λ2", "s"), ("λ3", "^"))):
        line = ax1.errorbar(f, lam[:, j], yerr=spread[:, j], fmt=marker + "-", ms=4,
                            capsize=2, label=label)
        if j == 0 and bad.any():  # open markers where the sign is not judged
            colour = line[0].get_color()
            ax1.plot(f[bad], lam[bad, 0], "o", ms=8, mfc="white", mec=colour, mew=1.5,
                     zorder=5)
    ax1.axhline(0.0, color="k", lw=0.6)
    ax1.set_ylabel("Lyapunov exponent (1/s)")
    handles, _ = ax1.get_legend_handles_labels()
    handles.append(Line2D([], [], ls="", label=f"λ4 ≈ -β = {-float(params.beta):.3g} 1/s, "
                                               f"off the scale"))
    if bad.any():
        handles.append(Line2D([], [], ls="", marker="o", mfc="white", mec="C0", mew=1.5,
                              label="λ1 sign not judged"))
    ax1.legend(handles=handles, fontsize="small", loc="upper center", ncols=3,
               bbox_to_anchor=(0.5, -0.02), frameon=False)
    caveat = lyapunov_caveat(rows, resolution)
    axes_title(ax1, caveat or "slow exponents with their convergence bands",
               size="small" if caveat else "medium")
    if caveat:
        ax1.title.set_color("C3")
    fn = float(np.sqrt(params.omega_n2) / (2 * np.pi))
    fine = np.linspace(f.min(), f.max(), 600)
    ax2.plot(fine, np.mod(fn / fine, 1.0), ":", color="0.5", lw=0.8,
             label="frac(f_n / f), linear X2 oscillator")
    locked = rows["locked_period"] > 0
    ax2.plot(f[~locked], rows["rho"][~locked], "o", label="ρ, not locked (q ≤ 20)")
    ax2.plot(f[locked], rows["rho"][locked], "s", color="C3", label="ρ, locked")
    ax2.set_xlabel("forcing frequency f (Hz)")
    ax2.set_ylabel("rotation number ρ of X2 section")
    ax2.set_ylim(0, 1)
    ax2.set_title("rotation number of the (X2, X2') Poincaré section", fontsize="medium")
    ax2.legend(fontsize="small", loc="upper center", ncols=3, bbox_to_anchor=(0.5, -0.16),
               frameon=False)
    caption(fig, "Lyapunov exponents and frequency locking of the mass position X2 "
                 "against the forcing frequency [P14 model]")
    return save(fig, path)
