"""TR-BDF2, the method of MATLAB's `ode23tb` that [P14] used, as a diffrax ESDIRK.

TR-BDF2 (Bank et al. 1985; Hosea & Shampine, Appl. Numer. Math. 20 (1996) 21-37) is
written as a three-stage ESDIRK: a trapezoidal stage to `t0 + gamma h`, then a BDF2
stage to `t0 + h`. `gamma = 2 - sqrt(2)` makes both stages share the diagonal `d` and
the method L-stable and stiffly accurate. The embedded third-order solution of Hosea &
Shampine gives the error estimate (`error = b_sol - b_embedded`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import ClassVar

import diffrax
import equinox as eqx
import numpy as np
import optimistix as optx

from ._root_finders import default_root_finder

_gamma = 2.0 - math.sqrt(2.0)
_d = _gamma / 2.0
_w = math.sqrt(2.0) / 4.0
_b_sol = np.array([_w, _w, _d])
_b_embedded = np.array([(1.0 - _w) / 3.0, (3.0 * _w + 1.0) / 3.0, _d / 3.0])

_trbdf2_tableau = diffrax.ButcherTableau(
    a_lower=(np.array([_d]), np.array([_w, _w])),
    a_diagonal=np.array([0.0, _d, _d]),
    # Predictors for the Newton initial guesses: linear extrapolation of the first
    # stage's slope for stage 2; the trapezoidal stages for stage 3.
    a_predictor=(np.array([1.0]), np.array([1.0 - 1.0 / _gamma, 1.0 / _gamma])),
    b_sol=_b_sol,
    b_error=_b_sol - _b_embedded,
    c=np.array([_gamma, 1.0]),
)


def _chord_root_finder() -> optx.AbstractRootFinder:
    return default_root_finder()


class TRBDF2(diffrax.AbstractESDIRK):
    r"""TR-BDF2: the 2nd-order L-stable ESDIRK method of MATLAB's `ode23tb`.

    Three stages (explicit first stage, FSAL, stiffly accurate), a trapezoidal stage
    to `t0 + gamma h` and a BDF2 stage to `t0 + h`, `gamma = 2 - sqrt(2)`; embedded
    3rd-order error estimate of Hosea & Shampine (1996). 3rd-order Hermite dense
    output. This is the integrator [P14] used.

    **Arguments:**

    - `root_finder`: an optimistix root finder for the stage equations (default
      `tendax.solvers.default_root_finder()`, the `"chord"` preset).
    - `root_find_max_steps`: Newton iterations before the step is rejected.
    """

    tableau: ClassVar[diffrax.ButcherTableau] = _trbdf2_tableau
    interpolation_cls: ClassVar[
        Callable[..., diffrax.ThirdOrderHermitePolynomialInterpolation]
    ] = diffrax.ThirdOrderHermitePolynomialInterpolation.from_k
    root_finder: optx.AbstractRootFinder = eqx.field(default_factory=_chord_root_finder)
    root_find_max_steps: int = 10

    def order(self, terms):
        del terms
        return 2
