"""Implicit Runge--Kutta solvers, solver presets and the one door to diffrax.

The string model is stiff (`beta ~ 1.3e7 1/s` against forcing at a few Hz), so
every model is integrated with an L-stable implicit method: Kvaerno's ESDIRK
family from diffrax, or TR-BDF2 (`TRBDF2`), the method of MATLAB's `ode23tb` that
[P14] used, written here as a diffrax ESDIRK tableau; or a linearly implicit
Rosenbrock method (`Rodas4`, `Rodas5P`: one Jacobian and one LU per step, no Newton
iterations), the string model's default. Every model integrates through
`integrate`, and picks its solver with `make_solver(solver, preset=...)`: a method
name from `SOLVERS` and a root-finder recipe from `PRESETS`.

Performance (see `docs/performance.md` and `benchmarks/string_sweep.py`):
the states are small (4 for the string model), so a step is dominated by per-op
overhead rather than arithmetic. Two defaults set here matter most:

- the Newton systems `(I - gamma h J) dx = r` are solved by `SmallDenseSolver`, an
  unrolled LU with partial pivoting, instead of lineax's LU (2.8x per lock-step step
  for a 12-member `jax.vmap` batch);
- the step-size controller is a PI controller (`pcoeff = icoeff = 0.3`) rather than
  diffrax's default I controller, which on the string model rejects about every
  second step (2x fewer steps at the same accuracy).
"""

from .._internal import _x64 as _x64  # float64 before any array is made
from ._filter import StiffErrorFilter as StiffErrorFilter
from ._integrate import ICOEFF as ICOEFF
from ._integrate import NEWTON_ATOL_MIN as NEWTON_ATOL_MIN
from ._integrate import NEWTON_RTOL_MIN as NEWTON_RTOL_MIN
from ._integrate import PCOEFF as PCOEFF
from ._integrate import integrate as integrate
from ._lu import SmallDenseSolver as SmallDenseSolver
from ._lu import small_lu as small_lu
from ._lu import small_lu_solve as small_lu_solve
from ._presets import DEFAULT_METHOD as DEFAULT_METHOD
from ._presets import EXPLICIT_SOLVERS as EXPLICIT_SOLVERS
from ._presets import PRESETS as PRESETS
from ._presets import ROSENBROCK_SOLVERS as ROSENBROCK_SOLVERS
from ._presets import SOLVERS as SOLVERS
from ._presets import Preset as Preset
from ._presets import get_preset as get_preset
from ._presets import make_solver as make_solver
from ._root_finders import FIT_KAPPA as FIT_KAPPA
from ._root_finders import NEWTON_KAPPA as NEWTON_KAPPA
from ._root_finders import default_root_finder as default_root_finder
from ._root_finders import lyapunov_root_finder as lyapunov_root_finder
from ._root_finders import newton_root_finder as newton_root_finder
from ._rosenbrock import AbstractRosenbrock as AbstractRosenbrock
from ._rosenbrock import Rodas4 as Rodas4
from ._rosenbrock import Rodas5P as Rodas5P
from ._rosenbrock import RosenbrockInterpolation as RosenbrockInterpolation
from ._sensitivity import ForwardSensitivity as ForwardSensitivity
from ._trbdf2 import TRBDF2 as TRBDF2


def __getattr__(name):
    if name == "DEFAULT_SOLVER":
        # Renamed: it is a method name, and `tendax.mtu.DEFAULT_SOLVER` is a solver.
        raise AttributeError("tendax.solvers.DEFAULT_SOLVER is now tendax.solvers."
                             "DEFAULT_METHOD (the method name make_solver(None) uses).")
    raise AttributeError(f"module 'tendax.solvers' has no attribute {name!r}")
