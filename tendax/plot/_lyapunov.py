"""Figure of `tendax string lyapunov`: exponents and X2 rotation number against f.

matplotlib is imported inside the function, so `import tendax` stays light.
"""

from __future__ import annotations


def plot_lyapunov_sweep(rows, params, path=None):
    """The slow Lyapunov exponents and the `X2` rotation number against frequency.

    Two panels: the slow exponents with their convergence bands, and the rotation
    number of the `(X2, X2')` section with `frac(f_n / f)` for reference.

    **Arguments:**

    - `rows`: the dict of `tendax.string.lyapunov_sweep`.
    - `params`: the `StringParams` of the sweep (for `f_n`).
    - `path`: where to save the PNG (None: don't save).

    **Returns:** the matplotlib `Figure`.
    """
    import numpy as np

    from ._layout import caption, save, subplots

    f = rows["freqs"]
    lam = rows["exponents"]
    spread = rows["spread"]
    fig, (ax1, ax2) = subplots(2, 1, figsize=(7.5, 7), sharex=True)
    for j, (label, marker) in enumerate((("λ1", "o"), ("λ2", "s"), ("λ3", "^"))):
        ax1.errorbar(f, lam[:, j], yerr=spread[:, j], fmt=marker + "-", ms=4, capsize=2,
                     label=label)
    ax1.axhline(0.0, color="k", lw=0.6)
    ax1.set_ylabel("Lyapunov exponent (1/s)")
    ax1.set_title("slow exponents with their convergence bands", fontsize="medium")
    ax1.legend(fontsize="small")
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
    ax2.legend(fontsize="small", loc="best")
    caption(fig, f"String model [P14]: Lyapunov exponents and X2 frequency locking against "
                 f"the forcing frequency (the fourth exponent λ4 ≈ -β = "
                 f"{-float(params.beta):.3g} 1/s is off the scale)")
    return save(fig, path)
