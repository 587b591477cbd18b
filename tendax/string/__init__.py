"""The dissipative string model of a tendon pulling a mass [P14].

Public namespace: `tendax.string.simulate`, `tendax.string.sweep`, the vector field
and the result types, `steady_state` (mean, amplitude and phase after the transient),
`save_sweep` / `load_sweep` (`sweep.npz`, its arrays `sweep_arrays`) and the
Lyapunov / frequency-locking sweep `lyapunov_sweep`. See `docs/string.md`.
"""

from .._internal import _x64 as _x64  # float64 before any array is made
from ._io import load_sweep as load_sweep
from ._io import save_sweep as save_sweep
from ._io import sweep_arrays as sweep_arrays
from ._lyapunov import lyapunov_sweep as lyapunov_sweep
from ._lyapunov import lyapunov_verdict as lyapunov_verdict
from ._model import FORCINGS as FORCINGS
from ._model import muscle_command as muscle_command
from ._model import vector_field as vector_field
from ._params import StringParams as StringParams
from ._solve import STRING_SOLVER as STRING_SOLVER
from ._solve import StringSolution as StringSolution
from ._solve import SweepResult as SweepResult
from ._solve import ToleranceWarning as ToleranceWarning
from ._solve import default_y0 as default_y0
from ._solve import simulate as simulate
from ._solve import solve as solve
from ._solve import sweep as sweep
from ._steady import SteadyState as SteadyState
from ._steady import steady_state as steady_state
