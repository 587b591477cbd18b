"""Solver presets: the Newton (stage-equation) recipes of the models, chosen by name.

Every model picks its solver through `make_solver(solver, preset=...)`: `solver` names
the Runge--Kutta method (`SOLVERS`; None is `DEFAULT_METHOD`, Kvaerno5) and `preset`
the root finder its stages use (`PRESETS`). The recipes differ because the models do,
and each was measured on its model (see the functions below):

- `"chord"`: diffrax's `VeryChord` (one Jacobian per step), `kappa = 0.1`; the string
  model, the dynamics helpers and every default not listed below;
- `"newton"`: full Newton; the muscle--tendon unit, whose Jacobian changes fast when
  the activation switches;
- `"lyapunov"`: full Newton stopping on the size of its update only; the tangent
  systems of `tendax.dynamics.lyapunov_spectrum`;
- `"fit"`: the chord iteration with diffrax's `kappa = 0.01`; the calibration fits,
  whose line search needs a loss smooth in the parameters;
- `"nonstiff"`: the chord recipe for implicit methods, and in addition the explicit
  methods of `EXPLICIT_SOLVERS` (`"tsit5"`) by name or instance, for the models that
  are not stiff (the tendon strain ODE, the Kelvin--Voigt cycle).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import diffrax
import optimistix as optx

from ._root_finders import (
    FIT_KAPPA,
    default_root_finder,
    lyapunov_root_finder,
    newton_root_finder,
)
from ._rosenbrock import AbstractRosenbrock, Rodas4, Rodas5P
from ._trbdf2 import TRBDF2


@dataclasses.dataclass(frozen=True)
class Preset:
    """A named solver recipe (see `PRESETS`).

    **Arguments:**

    - `root_finder`: makes the stage-equation root finder of an implicit method.
    - `explicit`: also accept the explicit methods of `EXPLICIT_SOLVERS` (for a model
      that is not stiff).
    """

    root_finder: Callable[[], optx.AbstractRootFinder]
    explicit: bool = False


PRESETS: dict[str, Preset] = {
    "chord": Preset(default_root_finder),
    "newton": Preset(newton_root_finder),
    "lyapunov": Preset(lyapunov_root_finder),
    "fit": Preset(functools.partial(default_root_finder, kappa=FIT_KAPPA)),
    "nonstiff": Preset(default_root_finder, explicit=True),
}

#: Implicit methods by name (`make_solver` normalises case, `-` and `_`).
SOLVERS: dict[str, Callable[..., diffrax.AbstractSolver]] = {
    "kvaerno3": diffrax.Kvaerno3,
    "kvaerno4": diffrax.Kvaerno4,
    "kvaerno5": diffrax.Kvaerno5,
    "trbdf2": TRBDF2,
}

#: Linearly implicit (Rosenbrock) methods by name: no root finder, so every preset
#: accepts them (the preset's recipe only concerns the Newton iterations they do not
#: make). One Jacobian and one LU per step; see `tendax.solvers.Rodas5P`.
ROSENBROCK_SOLVERS: dict[str, Callable[..., diffrax.AbstractSolver]] = {
    "rodas4": Rodas4,
    "rodas5p": Rodas5P,
}

#: Explicit methods by name, accepted only by a preset with `explicit=True`. Tsit5 for
#: the non-stiff models: the tendon strain ODE is non-stiff in `ln H`, and the
#: Kelvin--Voigt cycle is mildly stiff only (600 Tsit5 steps for the cat soleus cycle
#: against ~9000 for Kvaerno5 at the same tolerance).
EXPLICIT_SOLVERS: dict[str, Callable[..., diffrax.AbstractSolver]] = {
    "tsit5": diffrax.Tsit5,
}

#: The method `make_solver(None)` returns.
DEFAULT_METHOD = "kvaerno5"


def _normalise(name: str) -> str:
    return name.lower().replace("-", "").replace("_", "")


def get_preset(preset: str) -> Preset:
    """The `Preset` named `preset`.

    **Raises:** `ValueError` for an unknown name, listing the choices.
    """
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ValueError(f"unknown solver preset {preset!r}; choose one of {sorted(PRESETS)}.")
    return PRESETS[preset]


def make_solver(solver=None, preset: str = "chord") -> diffrax.AbstractSolver:
    """Return a diffrax solver from a method name, an instance, or None.

    **Arguments:**

    - `solver`: None (`DEFAULT_METHOD`, Kvaerno5: 5th-order, L-stable ESDIRK), a name
      in `SOLVERS` or `ROSENBROCK_SOLVERS` (or in `EXPLICIT_SOLVERS` for an `explicit`
      preset), or a diffrax implicit solver or a `Rodas4`/`Rodas5P` instance,
      returned as it is.
    - `preset`: a name in `PRESETS`: the root finder of a solver made from a name (or
      None), e.g. `make_solver(None, preset="newton")`.

    **Returns:** a diffrax solver (implicit unless the preset accepts explicit ones).

    **Raises:** `ValueError` for an unknown preset or method name, or an explicit
    solver where the preset needs an implicit one.
    """
    spec = get_preset(preset)
    if solver is None:
        solver = DEFAULT_METHOD
    if isinstance(solver, str):
        key = _normalise(solver)
        if key in SOLVERS:
            return SOLVERS[key](root_finder=spec.root_finder())
        if key in ROSENBROCK_SOLVERS:
            return ROSENBROCK_SOLVERS[key]()
        if spec.explicit and key in EXPLICIT_SOLVERS:
            return EXPLICIT_SOLVERS[key]()
        names = sorted(SOLVERS) + sorted(ROSENBROCK_SOLVERS)
        names += sorted(EXPLICIT_SOLVERS) if spec.explicit else []
        raise ValueError(
            f"unknown solver {solver!r}; choose one of {names} or pass a diffrax "
            "implicit solver instance."
        )
    if spec.explicit and isinstance(solver, diffrax.AbstractSolver):
        return solver
    if isinstance(solver, AbstractRosenbrock):
        return solver
    if not isinstance(solver, diffrax.AbstractImplicitSolver):
        raise ValueError(
            f"{type(solver).__name__} is not an implicit solver; the models are stiff, "
            "pass e.g. diffrax.Kvaerno5() or tendax.TRBDF2()."
        )
    return solver
