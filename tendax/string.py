"""The dissipative string model of a tendon pulling a mass [P14].

Public namespace: `tendax.string.simulate`, `tendax.string.sweep`, the vector field
and the result types. See `../shared/spec/MODELS.md` §1.
"""

from ._string import FORCINGS as FORCINGS
from ._string import StringParams as StringParams
from ._string import muscle_command as muscle_command
from ._string import vector_field as vector_field
from ._string_io import load_sweep as load_sweep
from ._string_io import save_sweep as save_sweep
from ._string_solve import StringSolution as StringSolution
from ._string_solve import SweepResult as SweepResult
from ._string_solve import simulate as simulate
from ._string_solve import sweep as sweep
