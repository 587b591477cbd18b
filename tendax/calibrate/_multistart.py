"""Start designs of `tendax.calibrate.multistart`: space-filling points in a box of the
unconstrained coordinates.

A Latin hypercube (McKay, Beckman & Conover, *Technometrics* 21, 1979) puts exactly one
start in each of `n` equal slices of every coordinate; a scrambled Sobol sequence
(Owen scrambling, `scipy.stats.qmc.Sobol`) fills the box more evenly still. Either
beats independent random starts, which leave gaps and clusters for a handful of
points. The box is taken in the unconstrained coordinates `z`, so for a positive field
the starts are spread evenly in `log x`.
"""

from __future__ import annotations

import numpy as np

from ._transforms import to_unconstrained

DESIGNS = ("lhs", "sobol")


def unit_design(n: int, d: int, *, design: str = "lhs", seed: int = 0) -> np.ndarray:
    """`n` points of a space-filling design in `[0, 1)^d`.

    **Raises:** `ValueError` for an unknown design or `n < 1`; `ImportError` for
    `"sobol"` without scipy.
    """
    if int(n) != n or n < 1:
        raise ValueError(f"n_starts must be an integer >= 1, got {n!r}.")
    if design not in DESIGNS:
        raise ValueError(f"design must be one of {DESIGNS}, got {design!r}.")
    rng = np.random.default_rng(seed)
    if design == "lhs":
        strata = np.stack([rng.permutation(int(n)) for _ in range(d)], axis=1)
        return (strata + rng.uniform(size=(int(n), d))) / n
    try:
        from scipy.stats import qmc
    except ImportError as err:  # pragma: no cover - scipy is in the test extra
        raise ImportError("design='sobol' needs scipy; use design='lhs'.") from err
    import warnings

    with warnings.catch_warnings():  # n not a power of 2: balance is slightly off
        warnings.simplefilter("ignore", UserWarning)
        return qmc.Sobol(d, scramble=True, seed=rng).random(int(n))


def start_design(spec, scales, z0, n_starts: int, *, bounds=None, design: str = "lhs",
                 spread: float = 1.0, seed: int = 0) -> np.ndarray:
    """Starts `(n_starts, p)` in the unconstrained coordinates; start 0 is `z0`.

    The other `n_starts - 1` fill the box `bounds[name] = (lo, hi)` (natural units,
    mapped to `z` by the field's kind) or, for a field without bounds, `z0 +- 2 spread`.

    **Raises:** `ValueError` for bounds of an unknown or non-scalar field, bounds that
    are not increasing or outside the field's domain, a bad design or `n_starts`.
    """
    z0 = np.asarray(z0, dtype=float)
    bounds = dict(bounds or {})
    unknown = set(bounds) - set(spec.names)
    if unknown:
        raise ValueError(f"bounds name fields that are not free: {sorted(unknown)}.")
    lo, hi = z0 - 2.0 * spread, z0 + 2.0 * spread
    start = 0
    for name, kind, shape, size, s in zip(spec.names, spec.kinds, spec.shapes, spec.sizes,
                                          scales, strict=True):
        if name in bounds:
            if shape != ():
                raise ValueError(f"bounds are for scalar fields; {name!r} has shape {shape}.")
            a, b = (float(v) for v in bounds[name])
            za, zb = (float(to_unconstrained(kind, np.float64(v), s)) for v in (a, b))
            if not (np.isfinite(za) and np.isfinite(zb) and a < b):
                raise ValueError(f"bounds of {name!r} must be increasing and inside the "
                                 f"domain of kind {kind!r}, got {(a, b)!r}.")
            lo[start], hi[start] = min(za, zb), max(za, zb)
        start += size
    if int(n_starts) != n_starts or n_starts < 1:
        raise ValueError(f"n_starts must be an integer >= 1, got {n_starts!r}.")
    if design not in DESIGNS:
        raise ValueError(f"design must be one of {DESIGNS}, got {design!r}.")
    if n_starts == 1:
        return z0[None, :]
    u = unit_design(int(n_starts) - 1, z0.size, design=design, seed=seed)
    return np.concatenate([z0[None, :], lo + (hi - lo) * u], axis=0)
