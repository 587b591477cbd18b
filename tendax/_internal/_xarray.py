"""`xarray.Dataset` views of the small (in-memory) results: sweeps, steady states,
stress-strain, contractions, Lyapunov spectra.

Batched results (a batched params Module) keep their batch axes first, named
`batch0`, `batch1`, ...; coordinates carry their `units` in `attrs`. xarray is
imported only when a view is asked for.
"""

from __future__ import annotations

import numpy as np


def _batch_dims(ndim: int) -> tuple[str, ...]:
    return tuple(f"batch{i}" for i in range(ndim))


def sweep_to_xarray(result, params=None):
    """A `tendax.string.SweepResult` as a Dataset.

    Time series `X1, X2, X1_dot, X2_dot` over `(batch..., freq, sample)`, each with its
    unit; the save times `t` (s) are a coordinate over `(freq, sample)` (every frequency
    has its own times) and `cycle` (forcing periods since `t = 0`, the same for every
    frequency) a coordinate over `sample`, so `ds.sel(freq=f).swap_dims(sample="t")`
    indexes one frequency by time. `poincare` is over `(batch..., freq, section,
    state)`; the unit of each state is its `state_units` coordinate, so
    `ds.poincare.sel(state="X1_dot")` carries `state_units = "m/s"`. `params`
    (optional) go to `attrs` (SI units)."""
    import xarray as xr

    ys = np.asarray(result.ys)
    lead = _batch_dims(ys.ndim - 3)
    freqs = np.asarray(result.freqs).reshape(-1)[: ys.shape[-3]]
    series = lead + ("freq", "sample")
    ts = np.broadcast_to(np.asarray(result.ts), ys.shape[:-1])
    members = ts.reshape(-1, *ts.shape[-2:])
    time_dims = ("freq", "sample")
    if np.all(members == members[0]):  # the same save times for every batch member
        ts = members[0]
    else:
        time_dims = series
    states = (("X1", "m"), ("X2", "m"), ("X1_dot", "m/s"), ("X2_dot", "m/s"))
    data = {name: (series, ys[..., i], {"units": unit}) for i, (name, unit) in enumerate(states)}
    poincare = np.asarray(result.poincare)
    section = lead + ("freq", "section")
    data["poincare"] = (section + ("state",), poincare,
                        {"description": "state at t_k = (n_transient + k) / freq; the unit "
                                        "of each state is its state_units coordinate"})
    data["num_steps"] = (lead + ("freq",), np.asarray(result.num_steps))
    data["result"] = (lead + ("freq",), _codes(result.result))
    attrs = {"n_transient": result.n_transient, "n_periods": result.n_periods,
             "samples_per_period": result.samples_per_period}
    if params is not None:
        attrs.update(_params_attrs(params))
    n_samples = ys.shape[-2]
    coords = {
        "freq": ("freq", freqs, {"units": "Hz"}),
        "t": (time_dims, ts, {"units": "s", "long_name": "save time"}),
        "cycle": ("sample", np.arange(n_samples) / result.samples_per_period,
                  {"units": "-", "long_name": "forcing periods since t = 0"}),
        "state": ("state", [name for name, _ in states]),
        "state_units": ("state", [unit for _, unit in states]),
    }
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


def contraction_to_xarray(res, muscles=None):
    """A `tendax.mtu.ContractionResult` as a Dataset over `(batch..., time)` with `time`
    (s) the save times; `muscles` (one name per member of a 1-D batch) makes the batch
    axis `muscle`, labelled by name."""
    units = {"tendon_force": "N", "fiber_length": "m", "fiber_velocity": "m/s",
             "pennation": "rad", "tendon_length": "m", "mtu_length": "m", "activation": "-"}
    ds = _time_series(res, units, "tendon_force")
    if muscles is None:
        return ds
    names = list(muscles)
    if ds.sizes.get("batch0") != len(names) or "batch1" in ds.sizes:
        raise ValueError(f"muscles: {len(names)} names for a result of batch shape "
                         f"{tuple(v for k, v in ds.sizes.items() if k != 'time')}; give one "
                         "name per member of a 1-D batch.")
    return ds.rename({"batch0": "muscle"}).assign_coords(muscle=("muscle", names))


def steady_to_xarray(st, dims=None):
    """A `tendax.string.SteadyState` as a Dataset. `dims` names the axes of its arrays;
    default `(batch0, ..., freq)`: the last axis is a sweep's frequency axis. When every
    member has the same frequencies, `freq` (Hz) is the coordinate; otherwise `freqs`
    is a variable."""
    import xarray as xr

    freqs = np.asarray(st.freqs)
    if dims is None:
        dims = _batch_dims(freqs.ndim - 1) + ("freq",) if freqs.ndim else ()
    dims = tuple(dims)
    if len(dims) != freqs.ndim:
        raise ValueError(f"dims {dims} has {len(dims)} names; the arrays have {freqs.ndim} "
                         f"axes (shape {freqs.shape}).")
    units = {"t_start": "s", "n_periods": "-", "x1_mean": "m", "x1_amplitude": "m",
             "x1_phase": "rad", "x1_residual": "m", "x2_mean": "m", "x2_amplitude": "m",
             "x2_phase": "rad", "x2_residual": "m"}
    data = {k: (dims, np.asarray(getattr(st, k)), {"units": u}) for k, u in units.items()}
    coords = {}
    shared = "freq" in dims and freqs.ndim
    if shared:
        along = np.moveaxis(freqs, dims.index("freq"), -1).reshape(-1, freqs.shape[
            dims.index("freq")])
        shared = bool(np.all(along == along[0]))
    if shared:
        coords["freq"] = ("freq", along[0], {"units": "Hz"})
    else:
        data["freqs"] = (dims, freqs, {"units": "Hz"})
    return xr.Dataset(data, coords=coords)


def lyapunov_to_xarray(ls):
    """A `tendax.dynamics.LyapunovSpectrum` as a Dataset: `exponents` over `(batch...,
    exponent)`, the running estimates over `(batch..., qr, exponent)` with `t_qr` (s)
    a coordinate, the trajectory over `(batch..., time, state)`."""
    import xarray as xr

    running = np.asarray(ls.running)
    lead = _batch_dims(running.ndim - 2)
    t_qr = np.asarray(ls.ts_qr).reshape(-1, running.shape[-2])[0]
    ts = np.asarray(ls.ts).reshape(-1, np.shape(ls.ts)[-1])[0]
    data = {
        "exponents": (lead + ("exponent",), np.asarray(ls.exponents), {"units": "1/s"}),
        "running": (lead + ("qr", "exponent"), running,
                    {"units": "1/s", "description": "finite-time estimate after each QR"}),
        "mean_trace": (lead, np.asarray(ls.mean_trace), {"units": "1/s"}),
        "ys": (lead + ("time", "state"), np.asarray(ls.ys)),
        "num_steps": (lead, np.asarray(ls.num_steps)),
        "result": (lead, _codes(ls.result)),
    }
    coords = {"t_qr": ("qr", t_qr, {"units": "s"}), "time": ("time", ts, {"units": "s"})}
    return xr.Dataset(data, coords=coords)


def _time_series(res, units, first):
    import xarray as xr

    lead_shape = np.shape(getattr(res, first))[:-1]
    lead = _batch_dims(len(lead_shape))
    data = {k: (lead + ("time",), np.asarray(getattr(res, k)), {"units": u})
            for k, u in units.items()}
    data["num_steps"] = (lead, np.asarray(res.num_steps))
    data["result"] = (lead, _codes(res.result))
    ts = np.asarray(res.ts).reshape(-1, np.shape(getattr(res, first))[-1])[0]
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
