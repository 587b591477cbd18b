"""The dissipative string model of a tendon pulling a mass [P14].

Public namespace: `tendax.string.simulate`, `tendax.string.sweep`, the vector field
and the result types. See `../shared/spec/MODELS.md` §1.
"""

from ._io import load_sweep as load_sweep
from ._io import save_sweep as save_sweep
from ._model import FORCINGS as FORCINGS
from ._model import StringParams as StringParams
from ._model import muscle_command as muscle_command
from ._model import vector_field as vector_field
from ._solve import StringSolution as StringSolution
from ._solve import SweepResult as SweepResult
from ._solve import simulate as simulate
from ._solve import sweep as sweep
