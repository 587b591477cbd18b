"""The verdict on a largest Lyapunov exponent (plain NumPy: the figures use it too,
without loading jax). Public as `tendax.string.lyapunov_verdict`."""

from __future__ import annotations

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
