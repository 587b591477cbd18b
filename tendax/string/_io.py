"""Saving and loading a string-model sweep as `sweep.npz` [P14] (pure I/O).

A batched sweep (batch shape `S`, from a batched `StringParams`) is saved with `S`
in front of every per-frequency array below and in `batch_shape`; `load_sweep`
returns a `SavedSweep` (its `.result` is the `SweepResult` again).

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
| `result` | (F,) | result codes, 0 success (`tendax._internal._errors.result_code`) |
| `batch_shape` | (len S,) | batch shape `S` of a batched sweep (empty: unbatched) |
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
from collections.abc import Mapping

import numpy as np

from ._model import StringParams, muscle_command
from ._solve import SweepResult

_SETTINGS = ("n_transient", "n_periods", "samples_per_period")


def save_sweep(path, result: SweepResult, params: StringParams, *, low=None,
               **settings) -> pathlib.Path:
    """Write a `SweepResult` (batched or not) to `path` as `.npz` (names: module docstring).

    **Arguments:**

    - `path`: output file; parent folders are created.
    - `result`, `params`, `low`, `settings`: as `sweep_arrays`.

    **Returns:** the path written.

    **Raises:** `ValueError` for a result whose `ys` is not `(S..., F, T, 4)`.
    """
    arrays = sweep_arrays(result, params, low=low, **settings)
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **arrays)
    return path


def sweep_arrays(result: SweepResult, params: StringParams, *, low=None, **settings) -> dict:
    """The arrays of `sweep.npz` (names: module docstring) of a `SweepResult`: what
    `save_sweep` writes and the plots take (`tendax.plot.sweep_data`), in one place.

    **Arguments:**

    - `result`: a `SweepResult` (`ys` of shape `(S..., F, T, 4)`).
    - `params`: the `StringParams` it was run with (batch shape `S` or scalars).
    - `low`: optional unbatched `SweepResult` of the 0.125 Hz case (one frequency).
    - `settings`: extra scalar settings to store (solver, rtol, ...).

    **Returns:** a dict of NumPy arrays.

    **Raises:** `ValueError` for a result whose `ys` is not `(S..., F, T, 4)`.
    """
    import jax

    from .. import __version__
    from .._internal._errors import result_code

    ys = np.asarray(result.ys)
    if ys.ndim < 3 or ys.shape[-1] != 4:
        raise ValueError(f"a sweep's arrays need a SweepResult with ys of shape (..., F, T, 4), "
                         f"got {ys.shape}.")
    batch = ys.shape[:-3]
    freqs = np.asarray(result.freqs).reshape(-1)[: ys.shape[-3]]
    ts = np.broadcast_to(np.asarray(result.ts), ys.shape[:-1])
    start = result.n_transient * result.samples_per_period
    step = result.samples_per_period
    # [P14, eq. 16] with batched fields put in front of (F, T).
    p_ft = jax.tree.map(lambda v: np.broadcast_to(np.asarray(v, dtype=float), batch)[
        ..., None, None], params)
    arrays = {
        "freqs": freqs,
        "ts": ts,
        "X1": ys[..., 0],
        "X2": ys[..., 1],
        "X1_dot": ys[..., 2],
        "X2_dot": ys[..., 3],
        "z0": np.asarray(muscle_command(p_ft, np.broadcast_to(freqs[:, None], ts.shape), ts)),
        "poincare": np.asarray(result.poincare),
        "poincare_ts": ts[..., start : start + result.n_periods * step : step],
        "num_steps": np.asarray(result.num_steps),
        "result": np.asarray(result_code(result.result)),
        "batch_shape": np.asarray(batch, dtype=np.int64),
        "n_transient": np.asarray(result.n_transient),
        "n_periods": np.asarray(result.n_periods),
        "samples_per_period": np.asarray(result.samples_per_period),
        "tendax_version": __version__,
    }
    for field in dataclasses.fields(params):
        arrays[f"params_{field.name}"] = np.asarray(getattr(params, field.name), dtype=float)
    if low is not None:
        f_low = float(np.asarray(low.freqs).reshape(-1)[0])
        t_low = np.asarray(low.ts)[0]
        arrays.update(
            low_freq=f_low, low_ts=t_low, low_X1=np.asarray(low.ys)[0, :, 0],
            low_X2=np.asarray(low.ys)[0, :, 1],
            low_z0=np.asarray(muscle_command(params, f_low, t_low)),
        )
    arrays.update({k: np.asarray(v) for k, v in settings.items()})
    return arrays


class SavedSweep(Mapping):
    """A `sweep.npz` read back: the arrays by name (`data["X1"]`, as the plots take
    them) and the objects they form (`result`, `params`, `low`, `settings`)."""

    def __init__(self, arrays: dict, path):
        self._arrays = arrays
        self.path = pathlib.Path(path)

    def __getitem__(self, name):
        return self._arrays[name]

    def __iter__(self):
        return iter(self._arrays)

    def __len__(self):
        return len(self._arrays)

    def __repr__(self):
        return f"SavedSweep({str(self.path)!r}, {sorted(self._arrays)})"

    @property
    def result(self) -> SweepResult:
        """The saved `SweepResult` (batch shape in front, as it was run). Its
        `.result` holds integer codes (0 success, 1 out of steps, 2 other failure)."""
        a = self._arrays
        ys = np.stack([a["X1"], a["X2"], a["X1_dot"], a["X2_dot"]], axis=-1)
        batch = tuple(int(v) for v in np.atleast_1d(a.get("batch_shape", np.zeros(0, int))))
        codes = a["result"] if "result" in a else np.zeros(ys.shape[:-2], dtype=np.int64)
        return SweepResult(
            freqs=np.broadcast_to(a["freqs"], batch + a["freqs"].shape), ts=a["ts"], ys=ys,
            poincare=a["poincare"], num_steps=a["num_steps"], result=codes,
            **{k: int(a[k]) for k in _SETTINGS},
        )

    @property
    def params(self) -> StringParams:
        """The `StringParams` of the run (batched fields as saved)."""
        fields = {f.name: self._arrays[f"params_{f.name}"]
                  for f in dataclasses.fields(StringParams)
                  if f"params_{f.name}" in self._arrays}
        return StringParams(**{k: float(v) if np.ndim(v) == 0 else np.asarray(v)
                               for k, v in fields.items()})

    @property
    def low(self) -> dict | None:
        """The 0.125 Hz case (`freq`, `ts`, `X1`, `X2`, `z0`), or None."""
        if "low_freq" not in self._arrays:
            return None
        return {k[4:]: self._arrays[k] for k in self._arrays if k.startswith("low_")}

    @property
    def settings(self) -> dict:
        """The scalar settings stored beside the arrays (solver, rtol, version, ...)."""
        skip = {"freqs", "ts", "X1", "X2", "X1_dot", "X2_dot", "z0", "poincare",
                "poincare_ts", "num_steps", "result", "batch_shape"}
        return {k: v.item() for k, v in self._arrays.items()
                if k not in skip and not k.startswith(("params_", "low_"))
                and np.ndim(v) == 0}

    def to_xarray(self):
        """The sweep as an `xarray.Dataset` (see `SweepResult.to_xarray`)."""
        from .._internal._xarray import sweep_to_xarray

        return sweep_to_xarray(self.result, self.params)


def load_sweep(path) -> SavedSweep:
    """Read a `sweep.npz` written by `save_sweep`.

    **Returns:** a `SavedSweep`: a read-only mapping of the arrays (names in the
    module docstring) with `.result` (the `SweepResult`), `.params`, `.low`,
    `.settings` and `.to_xarray()`.

    **Raises:** `ValueError` naming `path` if it is not a readable sweep file (missing,
    truncated or foreign, or without the documented arrays).
    """
    import zipfile

    try:
        with np.load(path, allow_pickle=False) as data:
            out = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, AttributeError) as err:
        raise ValueError(f"{path} is not a readable tendax sweep file ({type(err).__name__}: "
                         f"{err}); rerun `tendax string sweep` to write it.") from err
    missing = {"freqs", "ts", "X1", "X2", "X1_dot", "X2_dot", "poincare", "num_steps",
               *_SETTINGS} - set(out)
    if missing:
        raise ValueError(f"{path} is not a tendax sweep file: missing {sorted(missing)}.")
    return SavedSweep(out, path)
