"""The verdict on a largest Lyapunov exponent (plain NumPy: the figures use it too,
without loading jax). Public as `tendax.string.lyapunov_verdict`."""

from __future__ import annotations

import warnings

import numpy as np

RESOLUTION = 0.05
"""The finest largest exponent a verdict trusts, as a fraction of the forcing frequency:
a band wider than `RESOLUTION * f` (1/s) could hide a chaotic exponent of one e-fold per
`1 / RESOLUTION` = 20 forcing periods."""


def lyapunov_verdict(lam1, spread, window, freq=None, resolution: float = RESOLUTION) -> str:
    """Whether a largest exponent is evidence of chaos, of its absence, or of neither.

    **Arguments:**

    - `lam1`: the largest Lyapunov exponent (1/s).
    - `spread`: its convergence band over the window's second half (1/s).
    - `window`: the averaging time (s).
    - `freq`: the forcing frequency (Hz); None: no `"undecided"` verdict.
    - `resolution`: the `RESOLUTION` fraction of `freq`.

    **Returns:** `"chaotic"` if `lam1` clearly exceeds its own band `b = 3 * spread +
    2 / window` (the finite-time bias is ~ 1/T); `"undecided"` if `|lam1| <= b` and the
    band is wider than `resolution * freq` (the window is too short to judge the sign:
    any window under `2 / (resolution f)` s, 40 forcing periods at the default); else
    `"non-chaotic"`.
    """
    band = 3 * spread + 2.0 / window
    if lam1 > band:
        return "chaotic"
    if freq is not None and abs(lam1) <= band and band > resolution * freq:
        return "undecided"
    return "non-chaotic"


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


def lyapunov_caveat(rows, resolution: float = RESOLUTION, *, figure: bool = True) -> str:
    """The caveat the figure prints (`figure=True`: naming its open markers) or the
    warning says, or `""` when every frequency's window suffices."""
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
            f"inside its band 3·spread + 2/T, which is wider than {resolution:.0%} of f"
            + (" (open markers); " if figure else "; ")
            + "there it shows neither chaos nor its absence.")


def warn_if_undecided(rows, resolution: float = RESOLUTION, stacklevel: int = 3) -> None:
    """Warn (`tendax.PlausibilityWarning`) with `lyapunov_caveat` where the window is too
    short to judge the sign of the largest exponent (`undecided_sign`)."""
    from ._errors import PlausibilityWarning

    caveat = lyapunov_caveat(rows, resolution, figure=False)
    if caveat:
        text = caveat.removeprefix("Caveat: ")
        warnings.warn(text[0].upper() + text[1:] + " Average over a longer `window`: more "
                      f"than {2 / resolution:.0f} forcing periods.", PlausibilityWarning,
                      stacklevel=stacklevel)
