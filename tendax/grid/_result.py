"""`GridResult`: a grid store read back in flat grid order, and its xarray view."""

from __future__ import annotations

import math
import os

import numpy as np

from . import _store


class GridResult:
    """The results of a grid run, read from its zarr store on first access.

    Member `i` (flat grid order) sits at grid index `np.unravel_index(i, shape)`
    (C order over the axes in the order given); every output, `done` and `chunk` is
    an `(n, ...)` array in that order (`reshape(x)` gives the grid). Members not
    run yet have NaN outputs, `result = -1` and `done` False. `to_xarray()` gives
    a Dataset with one dimension per axis.
    """

    def __init__(self, group, path=None):
        self._group = group
        self.path = None if path is None else os.fspath(path)
        self.meta = dict(group.attrs[_store.ATTR])
        """The grid definition: model, settings, axes, base params, chunk size."""
        self.axes = {k: np.asarray(v, dtype=np.float64) for k, v in self.meta["axes"].items()}
        """Axis name -> its 1-D values, in grid order."""
        self._cache = {}

    @classmethod
    def load(cls, path) -> GridResult:
        """Open the grid store at `path` (read only).

        **Raises:** `ValueError` naming `path` for a missing, foreign or damaged store.
        """
        return cls(_store.open_checked(path, mode="r"), path)

    @property
    def outputs(self) -> tuple[str, ...]:
        """Names of the stored outputs."""
        return tuple(self.meta["outputs"])

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape, one entry per axis."""
        return tuple(len(v) for v in self.axes.values())

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def settings(self) -> dict:
        return dict(self.meta["settings"])

    @property
    def params(self):
        """The base parameters (the fields named in `axes` are replaced by the grid)."""
        if "params" not in self._cache:
            self._cache["params"] = _base_params(self.meta)
        return self._cache["params"]

    def _flat(self, name):
        if name not in self._cache:
            order = self._order()
            run = np.asarray(self._group[name][:])
            flat = np.empty_like(run)
            flat[order] = run
            self._cache[name] = flat
        return self._cache[name]

    def _order(self):
        if "order" not in self._cache:
            self._cache["order"] = np.asarray(self._group["order"][:])
        return self._cache["order"]

    @property
    def done(self) -> np.ndarray:
        """Whether each member has been run, `(n,)` bool."""
        return self._flat("done")

    @property
    def chunk(self) -> np.ndarray:
        """Index of the chunk that ran each member, `(n,)` (-1 if not run)."""
        cs = self.meta["chunk_size"]
        ch = np.empty(self.size, dtype=np.int64)
        ch[self._order()] = np.arange(self.size) // cs
        return np.where(self.done, ch, -1)

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        if name in self.meta["outputs"]:
            return self._flat(name)
        raise AttributeError(f"{type(self).__name__} has no attribute or output {name!r}; "
                             f"outputs: {tuple(self.meta['outputs'])}.")

    def reshape(self, x):
        """Reshape a per-member array `(n, ...)` to the grid `(*shape, ...)`."""
        x = np.asarray(x)
        return x.reshape(self.shape + x.shape[1:])

    def point(self, name: str) -> np.ndarray:
        """The value of axis `name` for every member, `(n,)`."""
        i = list(self.axes).index(name)
        sub = np.unravel_index(np.arange(self.size), self.shape)[i]
        return self.axes[name][sub]

    def to_xarray(self):
        """The grid as an `xarray.Dataset`: one dimension per axis (coordinates with
        their `units` in `attrs`), every output a variable (per-member dimensions
        after the axes), `done` a boolean variable; the definition in `ds.attrs`."""
        import json

        import xarray as xr

        dims = tuple(self.axes)
        units = self.meta.get("units", {})
        coords = {k: (k, v, {"units": units.get(k, "")}) for k, v in self.axes.items()}
        data = {}
        info = self.meta.get("output_info", {})
        for name in self.meta["outputs"]:
            extra = tuple(info.get(name, {}).get("dims", ())) or tuple(
                f"{name}_dim{i}" for i in range(len(self.meta["outputs"][name])))
            attrs = {k: v for k, v in info.get(name, {}).items() if k in ("units",
                                                                           "description")}
            data[name] = (dims + extra, self.reshape(self._flat(name)), attrs)
            coord_units = info.get(name, {}).get("coord_units", {})
            for dim, values in info.get(name, {}).get("coords", {}).items():
                unit = coord_units.get(dim)
                if isinstance(unit, str):
                    coords.setdefault(dim, (dim, np.asarray(values), {"units": unit}))
                else:
                    coords.setdefault(dim, (dim, np.asarray(values)))
                    if unit is not None:  # one unit per entry of the dimension
                        coords.setdefault(f"{dim}_units", (dim, list(unit)))
        data["done"] = (dims, self.reshape(self.done))
        attrs = {"tendax_model": self.meta["model"],
                 "tendax_grid": json.dumps(self.meta)}
        return xr.Dataset(data, coords=coords, attrs=attrs)


    def to_dataframe(self, output: str | None = None):
        """A tidy `pandas.DataFrame`, indexed by the grid axes.

        `output=None`: one row per member, a column per scalar output (and `done`);
        outputs with per-member dimensions (e.g. `poincare`, `stress`) are left out
        rather than repeating each member's scalars over them. `output="stress"`:
        that output alone in long form, its own dimensions added to the index.

        **Raises:** `ValueError` for an unknown output name.
        """
        ds = self.to_xarray()
        if output is None:
            scalars = [k for k, shape in self.meta["outputs"].items() if not shape]
            return ds[scalars + ["done"]].to_dataframe()
        if output not in self.meta["outputs"]:
            raise ValueError(f"unknown output {output!r}; outputs: "
                             f"{tuple(self.meta['outputs'])}.")
        return ds[[output]].to_dataframe()


def open(path):  # noqa: A001  (tendax.grid.open, as xarray.open_dataset)
    """The grid store at `path` as an `xarray.Dataset` (see `GridResult.to_xarray`).

    **Raises:** `ValueError` naming `path` for a missing, foreign or damaged store.
    """
    return GridResult.load(path).to_xarray()


def _base_params(meta):
    from ._spec import param_axes, set_fields

    model = meta["model"]
    if model in ("string", "lyapunov"):
        from ..string import StringParams

        base = StringParams()
    elif model == "tendon":
        from ..tendon import TendonParams

        base = TendonParams.cat_soleus()
    elif model == "mtu":
        from ..mtu import MTUParams

        base = MTUParams.cat_soleus()
    else:
        return None
    record = meta["params"]
    if set(param_axes(base)) != set(record):
        return None  # another structure (e.g. another collagen law): not rebuilt
    import jax.numpy as jnp

    return set_fields(base, {k: jnp.asarray(v) for k, v in record.items()})
