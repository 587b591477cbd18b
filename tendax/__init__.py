"""tendax: a differentiable, vectorised JAX simulator of tendons and muscle-tendon units.

Models (see `../shared/spec/MODELS.md`):

- `tendax.string`: the dissipative string model of a tendon pulling a mass [P14].
- `tendax.dynamics`: Poincaré sections, phase portraits (any vector field).

float64 is enabled on import: the models are stiff and the tests use rtol <= 1e-8.
"""

import importlib.metadata

import jax

jax.config.update("jax_enable_x64", True)

from . import calibrate as calibrate  # noqa: E402
from . import dynamics as dynamics  # noqa: E402
from . import mtu as mtu  # noqa: E402
from . import muscle as muscle  # noqa: E402
from . import string as string  # noqa: E402
from . import tendon as tendon  # noqa: E402
from ._internal._errors import SolverError as SolverError  # noqa: E402
from .grid._string_grid import GridResult as GridResult  # noqa: E402
from .grid._string_grid import sweep_grid as sweep_grid  # noqa: E402
from .muscle._hill import MuscleParams as MuscleParams  # noqa: E402
from .solvers._solvers import TRBDF2 as TRBDF2  # noqa: E402
from .string._model import StringParams as StringParams  # noqa: E402
from .tendon._stress_strain import TendonParams as TendonParams  # noqa: E402

try:
    __version__ = importlib.metadata.version("tendax")
except importlib.metadata.PackageNotFoundError:  # pragma: no cover - not installed
    __version__ = "0.0.0+unknown"
