"""Large parameter grids of the string model [P14]: chunked, resumable, device-sharded.

Public namespace: `sweep_grid` (also `tendax.sweep_grid`) runs the outer product of
named axes (forcing frequency and any `StringParams` field) chunk by chunk and
saves after every chunk; `GridResult` holds (and `GridResult.load` reads) the
results; `compile_chunk` compiles one chunk's solve ahead of time, e.g. to read its
memory use when choosing `chunk_size`.
"""

from .._internal import _x64 as _x64  # float64 before any array is made
from ._memory import compile_chunk as compile_chunk
from ._string_grid import GridResult as GridResult
from ._string_grid import sweep_grid as sweep_grid
