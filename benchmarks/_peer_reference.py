"""Tight scipy Radau references of `benchmarks/peers.py`, computed once and cached.

A reference is expensive (scipy Radau at rtol 1e-12 steps in Python: minutes per
60 s trajectory on a loaded core), so each is stored in an `.npz` whose `key_*` arrays
record what it was computed for (frequencies, E, eta, save times, tolerances); a cache
file whose key differs is recomputed. Progress is printed per trajectory.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from _peer_models import TABLE1, coefficients, radau


def cached(path: Path, key: dict, compute):
    """`compute()` (a dict of arrays), or the arrays stored at `path` for this `key`."""
    path = Path(path)
    if path.exists():
        data = np.load(path)
        same = all(
            f"key_{k}" in data.files
            and np.shape(data[f"key_{k}"]) == np.shape(v)
            and np.array_equal(data[f"key_{k}"], v)
            for k, v in key.items()
        )
        if same:
            return {k: data[k] for k in data.files if not k.startswith("key_")}, True
    out = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **out, **{f"key_{k}": np.asarray(v) for k, v in key.items()})
    return out, False


def radau_batch(freqs, Es, ts, rtol, atol, eta=None, label="reference"):
    """Radau trajectories for each `(freqs[i], Es[i])`: `(n, len(ts), 4)`."""
    ys = np.empty((len(freqs), len(ts), 4))
    start = time.perf_counter()
    for i, (f, E) in enumerate(zip(freqs, Es, strict=True)):
        c = coefficients(f, E=E) if eta is None else coefficients(f, E=E, eta=eta)
        ys[i] = radau(c, ts, rtol, atol)[0]
        print(
            f"  {label}: {i + 1}/{len(freqs)} (f = {f:g} Hz, E = {E:.3g} Pa) "
            f"{time.perf_counter() - start:.0f} s",
            flush=True,
        )
    return ys


def trajectories(path, freqs, Es, ts, rtol, atol, label="reference"):
    """Cached `radau_batch` at `path`; returns `(ys, was_cached)`."""
    key = dict(
        freqs=np.asarray(freqs, float),
        Es=np.asarray(Es, float),
        ts=np.asarray(ts, float),
        rtol=float(rtol),
        atol=float(atol),
    )
    out, hit = cached(
        path, key, lambda: dict(ys=radau_batch(freqs, Es, ts, rtol, atol, label=label))
    )
    return out["ys"], hit


def gradient(path, freq, ts, window, rtol, atol):
    """J = mean X2 over the save times in `window` and dJ/d(E, eta), cached.

    From Radau on the 12-equation forward-sensitivity system (`rhs_sens`). Returns
    `(J, grad, was_cached)`.
    """
    key = dict(
        freq=float(freq),
        ts=np.asarray(ts, float),
        window=np.asarray(window, float),
        rtol=float(rtol),
        atol=float(atol),
    )

    def compute():
        start = time.perf_counter()
        c = coefficients(freq)
        ys = radau(c, ts, rtol, atol, sens=True)[0]
        mask = (ts >= window[0]) & (ts <= window[1])
        J = ys[mask, 1].mean()
        # columns 5 and 9: dX2/dln E and dX2/dln eta
        grad = np.array([ys[mask, 5].mean() / TABLE1["E"], ys[mask, 9].mean() / TABLE1["eta"]])
        print(f"  gradient reference: {time.perf_counter() - start:.0f} s", flush=True)
        return dict(J=np.asarray(J), grad=grad)

    out, hit = cached(path, key, compute)
    return float(out["J"]), out["grad"], hit
