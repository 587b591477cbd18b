"""`xarray.Dataset` views of the small (in-memory) results: sweeps, stress-strain, FEC.

Batched results (a batched params Module) keep their batch axes first, named
`batch0`, `batch1`, ...; coordinates carry their `units` in `attrs`. xarray is
imported only when a view is asked for.
"""

from __future__ import annotations

import numpy as np


def _batch_dims(ndim: int) -> tuple[str, ...]:
    return tuple(f"batch{i}" for i in range(ndim))


def sweep_to_xarray(result, params=None):
    """A `tendax.string.SweepResult` as a Dataset: dims `(batch..., freq, sample)`
    for the time series `X1, X2, X1_dot, X2_dot, t` and `(batch..., freq, section,
    state)` for `poincare`; `params` (optional) go to `attrs` (SI units)."""
    import xarray as xr

    ys = np.asarray(result.ys)
    lead = _batch_dims(ys.ndim - 3)
    freqs = np.asarray(result.freqs).reshape(-1)[: ys.shape[-3]]
    ts = np.broadcast_to(np.asarray(result.ts), ys.shape[:-1])
    series = lead + ("freq", "sample")
    data = {name: (series, ys[..., i], {"units": unit})
            for i, (name, unit) in enumerate((("X1", "m"), ("X2", "m"), ("X1_dot", "m/s"),
                                              ("X2_dot", "m/s")))}
    data["t"] = (series, ts, {"units": "s"})
    data["poincare"] = (lead + ("freq", "section", "state"), np.asarray(result.poincare),
                        {"units": "m, m, m/s, m/s"})
    data["num_steps"] = (lead + ("freq",), np.asarray(result.num_steps))
    data["result"] = (lead + ("freq",), _codes(result.result))
    attrs = {"n_transient": result.n_transient, "n_periods": result.n_periods,
             "samples_per_period": result.samples_per_period}
    if params is not None:
        attrs.update(_params_attrs(params))
    coords = {"freq": ("freq", freqs, {"units": "Hz"}),
              "state": ("state", ["X1", "X2", "X1_dot", "X2_dot"])}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def stress_strain_to_xarray(ss):
    """A `tendax.tendon.StressStrain` as a Dataset over `(batch..., strain)`; for a
    1-D `eps` the strain is the coordinate (else `strain` indexes the flattened eps)."""
    import xarray as xr

    eps = np.asarray(ss.eps)
    units = {"sigma_t": "Pa", "sigma_f": "Pa", "E_f": "Pa", "E_t": "Pa",
             "crimp_amplitude": "m", "collagen_strain": "-", "num_steps": "-"}
    batch = eps.ndim - 1
    lead = _batch_dims(batch)
    data = {k: (lead + ("strain",), np.asarray(getattr(ss, k)), {"units": u})
            for k, u in units.items()}
    coords = {}
    first = eps.reshape(-1, eps.shape[-1])
    if np.all(first == first[0]):  # the same strains for every batch member
        coords["strain"] = ("strain", first[0], {"units": "-"})
    else:
        data["eps"] = (lead + ("strain",), eps, {"units": "-"})
    return xr.Dataset(data, coords=coords)


def fec_to_xarray(res):
    """A `tendax.mtu.FECResult` as a Dataset over `(batch..., time)` with `time` (s)
    the save times."""
    import xarray as xr

    force = np.asarray(res.force)
    lead = _batch_dims(force.ndim - 1)
    units = {"force": "N", "elastic_force": "N", "muscle_length": "m",
             "muscle_velocity": "m/s", "n_e": "-", "n_a": "-", "tendon_elongation": "m"}
    data = {k: (lead + ("time",), np.asarray(getattr(res, k)), {"units": u})
            for k, u in units.items()}
    data["num_steps"] = (lead, np.asarray(res.num_steps))
    data["result"] = (lead, _codes(res.result))
    ts = np.asarray(res.ts).reshape(-1, force.shape[-1])[0]
    return xr.Dataset(data, coords={"time": ("time", ts, {"units": "s"})})


def _codes(result):
    from ._errors import result_code

    try:
        return np.asarray(result_code(result))
    except Exception:  # already integer codes (e.g. read back from a file)
        return np.asarray(result, dtype=np.int64)


def _params_attrs(params) -> dict:
    import dataclasses

    out = {}
    for f in dataclasses.fields(params):
        v = np.asarray(getattr(params, f.name))
        out[f"params_{f.name}"] = float(v) if v.ndim == 0 else v.tolist()
    return out
