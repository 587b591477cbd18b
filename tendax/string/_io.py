"""Saving and loading a string-model sweep as `sweep.npz` [P14] (pure I/O).

`sweep.npz` array names (units):

| name | shape | meaning |
|---|---|---|
| `freqs` | (F,) | forcing frequencies f (Hz) |
| `ts` | (F, T) | save times (s) |
| `X1`, `X2` | (F, T) | transverse mode amplitude at z = 0, mass position (m) |
| `X1_dot`, `X2_dot` | (F, T) | their velocities (m/s) |
| `z0` | (F, T) | muscle command Z cos(2 pi f t) (m) |
| `poincare` | (F, P, 4) | state (X1, X2, X1', X2') at t_k = (n_transient + k)/f |
| `poincare_ts` | (F, P) | the section times t_k (s) |
| `num_steps` | (F,) | solver steps per frequency |
| `params_<field>` | () | the `StringParams` fields (SI units) |
| `n_transient`, `n_periods`, `samples_per_period`, `rtol`, `atol` | () | run settings |
| `solver`, `forcing`, `tendax_version` | () str | run settings |
| `low_freq`, `low_ts`, `low_X1`, `low_X2`, `low_z0` | (), (N,) | the f = 0.125 Hz case |

The `low_*` arrays hold the optional `low` sweep of `save_sweep`: `tendax string
sweep` stores there the f = 0.125 Hz case of [P14] Fig. 2, run as a second, short
solve: inside the batched sweep its long period (8 s) would set the lock-step cost
of every member (`docs/performance.md`).
"""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

from ._model import StringParams, muscle_command
from ._solve import SweepResult


def save_sweep(path, result: SweepResult, params: StringParams, *, low=None,
               **settings) -> pathlib.Path:
    """Write a (non-batched) `SweepResult` to `path` as `.npz` (names: module docstring).

    **Arguments:**

    - `path`: output file; parent folders are created.
    - `result`: an unbatched `SweepResult` (`ys` of shape `(F, T, 4)`).
    - `params`: the `StringParams` it was run with.
    - `low`: optional unbatched `SweepResult` of the 0.125 Hz case (one frequency).
    - `settings`: extra scalar settings to store (solver, rtol, ...).

    **Returns:** the path written.

    **Raises:** `ValueError` for a batched result.
    """
    ys = np.asarray(result.ys)
    if ys.ndim != 3:
        raise ValueError("save_sweep takes an unbatched SweepResult (ys of shape (F, T, 4)).")
    from .. import __version__

    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    freqs = np.asarray(result.freqs)
    ts = np.asarray(result.ts)
    start = result.n_transient * result.samples_per_period
    step = result.samples_per_period
    arrays = {
        "freqs": freqs,
        "ts": ts,
        "X1": ys[..., 0],
        "X2": ys[..., 1],
        "X1_dot": ys[..., 2],
        "X2_dot": ys[..., 3],
        "z0": np.asarray(muscle_command(params, freqs[:, None], ts)),
        "poincare": np.asarray(result.poincare),
        "poincare_ts": ts[:, start : start + result.n_periods * step : step],
        "num_steps": np.asarray(result.num_steps),
        "n_transient": result.n_transient,
        "n_periods": result.n_periods,
        "samples_per_period": result.samples_per_period,
        "tendax_version": __version__,
    }
    for field in dataclasses.fields(params):
        arrays[f"params_{field.name}"] = np.asarray(getattr(params, field.name), dtype=float)
    if low is not None:
        f_low = float(np.asarray(low.freqs)[0])
        t_low = np.asarray(low.ts)[0]
        arrays.update(
            low_freq=f_low, low_ts=t_low, low_X1=np.asarray(low.ys)[0, :, 0],
            low_X2=np.asarray(low.ys)[0, :, 1],
            low_z0=np.asarray(muscle_command(params, f_low, t_low)),
        )
    arrays.update({k: np.asarray(v) for k, v in settings.items()})
    np.savez(path, **arrays)
    return path


def load_sweep(path) -> dict[str, np.ndarray]:
    """Read a `sweep.npz` written by `save_sweep` into a dict of arrays.

    **Raises:** `ValueError` if the file lacks the documented arrays.
    """
    with np.load(path) as data:
        out = {k: data[k] for k in data.files}
    missing = {"freqs", "ts", "X1", "X2", "poincare"} - set(out)
    if missing:
        raise ValueError(f"{path} is not a tendax sweep file: missing {sorted(missing)}.")
    return out
