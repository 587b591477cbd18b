"""tendax: a differentiable, vectorised JAX simulator of tendons and muscle-tendon units.

Models (see `docs/index.md`):

- `tendax.string`: the dissipative string model of a tendon pulling a mass [P14].
- `tendax.tendon`, `tendax.muscle`, `tendax.mtu`: the multiscale tendon law, the Hill
  muscle and the muscle-tendon unit in fixed-end contraction [M12].
- `tendax.dynamics`: Poincaré sections, Lyapunov spectra, rotation numbers (any
  vector field).
- `tendax.calibrate`, `tendax.grid` (`tendax.sweep_grid`): fitting to measured curves,
  large resumable parameter grids.
- `tendax.plot`: the figures (matplotlib); `tendax.cli`: the `tendax` command line.

float64 is enabled by `import tendax` itself (and again by each model subpackage, through
`tendax._internal._x64`): the models are stiff and the tests use rtol <= 1e-8.

`import tendax` is light: the subpackages (and jax, equinox, diffrax) load on first
use of `tendax.<name>` (PEP 562 module `__getattr__`), so that the command line
parses its arguments, and `tendax --help` answers, without loading the models.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os as _os
import sys as _sys
from typing import TYPE_CHECKING

# float64 from `import tendax` on, before any model loads: jax reads JAX_ENABLE_X64 when it
# is first imported; a jax imported already is switched now. (The model subpackages switch
# it again through `_internal._x64`, in case a user turned it off in between.)
if "jax" in _sys.modules:
    _sys.modules["jax"].config.update("jax_enable_x64", True)
else:
    _os.environ["JAX_ENABLE_X64"] = "1"

try:
    __version__ = importlib.metadata.version("tendax")
except importlib.metadata.PackageNotFoundError:  # pragma: no cover - not installed
    __version__ = "0.0.0+unknown"

_SUBPACKAGES = ("calibrate", "cli", "dynamics", "grid", "mtu", "muscle", "plot", "solvers",
                "string", "tendon")
# Re-exported name -> the module (relative to tendax) that defines it.
_NAMES = {
    "GridResult": "grid",
    "MuscleParams": "muscle._params",
    "PlausibilityWarning": "_internal._errors",
    "SolverError": "_internal._errors",
    "StringParams": "string._params",
    "TRBDF2": "solvers",
    "TendonParams": "tendon._params",
    "ToleranceWarning": "string._solve",
    "UnitWarning": "_internal._params",
    "check_units": "_internal._params",
    "sweep_grid": "grid",
}
__all__ = sorted(set(_SUBPACKAGES) - {"cli"} | set(_NAMES) | {"__version__"})


def _load(module: str):
    """Import `tendax.<module>` (each model subpackage switches on float64 first)."""
    return importlib.import_module(f".{module}", __name__)


def __getattr__(name: str):
    if name in _SUBPACKAGES:
        return _load(name)  # the import also sets tendax.<name>
    if name in _NAMES:
        value = getattr(_load(_NAMES[name]), name)
        globals()[name] = value  # later lookups skip __getattr__
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # the same names, eagerly, for type checkers and IDEs
    from . import calibrate as calibrate
    from . import cli as cli
    from . import dynamics as dynamics
    from . import grid as grid
    from . import mtu as mtu
    from . import muscle as muscle
    from . import plot as plot
    from . import solvers as solvers
    from . import string as string
    from . import tendon as tendon
    from ._internal._errors import PlausibilityWarning as PlausibilityWarning
    from ._internal._errors import SolverError as SolverError
    from ._internal._params import UnitWarning as UnitWarning
    from ._internal._params import check_units as check_units
    from .grid import GridResult as GridResult
    from .grid import sweep_grid as sweep_grid
    from .muscle._params import MuscleParams as MuscleParams
    from .solvers import TRBDF2 as TRBDF2
    from .string._params import StringParams as StringParams
    from .string._solve import ToleranceWarning as ToleranceWarning
    from .tendon._params import TendonParams as TendonParams
