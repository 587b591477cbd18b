"""Large parameter grids of any tendax model: chunked, resumable, streamed to zarr.

Public namespace (`docs/grid.md`): `run_grid` runs the outer product of named axes
(model arguments and any field of a params Module) over a `GridModel`'s core solve
and reducer (`string_model`, `tendon_model`, `mtu_model`, `lyapunov_model`,
`rupture_model`), in this process or on a
dask cluster (`executor=`), writing a zarr store chunk by chunk; `GridResult` reads
it back (`.to_xarray()`), `open(path)` gives the `xarray.Dataset` directly.
`sweep_grid` (also `tendax.sweep_grid`) is the string model's grid;
`compile_chunk` compiles one chunk ahead of time (memory use, to choose
`chunk_size`); `local_client(n)` starts a `LocalCluster` of `n` one-thread workers.
"""

from .._internal import _x64 as _x64  # float64 before any array is made
from ._memory import compile_chunk as compile_chunk
from ._result import GridResult as GridResult
from ._result import open as open  # noqa: A004
from ._run import GridInterrupted as GridInterrupted
from ._run import local_client as local_client
from ._run import run_chunk as run_chunk
from ._run import run_grid as run_grid
from ._spec import GridModel as GridModel
from ._spec import Output as Output
from ._spec import lyapunov_model as lyapunov_model
from ._spec import mtu_model as mtu_model
from ._spec import rupture_model as rupture_model
from ._spec import string_model as string_model
from ._spec import tendon_model as tendon_model
from ._string_grid import sweep_grid as sweep_grid
