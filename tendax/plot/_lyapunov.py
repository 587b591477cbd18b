"""Figure of `tendax string lyapunov`: exponents and X2 rotation number against f.

matplotlib is imported inside the function, so `import tendax` stays light.
"""

from __future__ import annotations

import numpy as np

from .._internal._verdict import RESOLUTION as RESOLUTION
from .._internal._verdict import exponent_band as exponent_band
from .._internal._verdict import lyapunov_caveat as lyapunov_caveat
from .._internal._verdict import undecided_sign as undecided_sign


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
