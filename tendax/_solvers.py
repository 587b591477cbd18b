"""Implicit Runge--Kutta solvers and the solver defaults used by every model.

The string model is stiff (`beta ~ 1.3e7 1/s` against forcing at a few Hz), so
every model is integrated with an L-stable implicit method: Kvaerno's ESDIRK
family from diffrax, or TR-BDF2, the method of MATLAB's `ode23tb` that [P14]
used, written here as a diffrax ESDIRK tableau.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import ClassVar

import diffrax
import numpy as np
import optimistix as optx
from diffrax._root_finder import VeryChord, with_stepsize_controller_tols
from diffrax._solver.runge_kutta import AbstractESDIRK, ButcherTableau

# TR-BDF2 (Bank et al. 1985; Hosea & Shampine, Appl. Numer. Math. 20 (1996) 21-37),
# written as a three-stage ESDIRK: a trapezoidal stage to t0 + gamma h, then a BDF2
# stage to t0 + h. gamma = 2 - sqrt(2) makes both stages share the diagonal d and
# the method L-stable and stiffly accurate. The embedded third-order solution of
# Hosea & Shampine gives the error estimate (error = b_sol - b_embedded).
_gamma = 2.0 - math.sqrt(2.0)
_d = _gamma / 2.0
_w = math.sqrt(2.0) / 4.0
_b_sol = np.array([_w, _w, _d])
_b_embedded = np.array([(1.0 - _w) / 3.0, (3.0 * _w + 1.0) / 3.0, _d / 3.0])

_trbdf2_tableau = ButcherTableau(
    a_lower=(np.array([_d]), np.array([_w, _w])),
    a_diagonal=np.array([0.0, _d, _d]),
    # Predictors for the Newton initial guesses: linear extrapolation of the first
    # stage's slope for stage 2; the trapezoidal stages for stage 3.
    a_predictor=(np.array([1.0]), np.array([1.0 - 1.0 / _gamma, 1.0 / _gamma])),
    b_sol=_b_sol,
    b_error=_b_sol - _b_embedded,
    c=np.array([_gamma, 1.0]),
)


class TRBDF2(AbstractESDIRK):
    r"""TR-BDF2: the 2nd-order L-stable ESDIRK method of MATLAB's `ode23tb`.

    Three stages (explicit first stage, FSAL, stiffly accurate), a trapezoidal stage
    to `t0 + gamma h` and a BDF2 stage to `t0 + h`, `gamma = 2 - sqrt(2)`; embedded
    3rd-order error estimate of Hosea & Shampine (1996). 3rd-order Hermite dense
    output. This is the integrator [P14] used.

    **Arguments:**

    - `root_finder`: an optimistix root finder for the stage equations.
    - `root_find_max_steps`: Newton iterations before the step is rejected.
    """

    tableau: ClassVar[ButcherTableau] = _trbdf2_tableau
    interpolation_cls: ClassVar[
        Callable[..., diffrax.ThirdOrderHermitePolynomialInterpolation]
    ] = diffrax.ThirdOrderHermitePolynomialInterpolation.from_k
    root_finder: optx.AbstractRootFinder = with_stepsize_controller_tols(VeryChord)()
    root_find_max_steps: int = 10

    def order(self, terms):
        del terms
        return 2


SOLVERS: dict[str, Callable[[], diffrax.AbstractSolver]] = {
    "kvaerno3": diffrax.Kvaerno3,
    "kvaerno4": diffrax.Kvaerno4,
    "kvaerno5": diffrax.Kvaerno5,
    "trbdf2": TRBDF2,
}


def make_solver(solver) -> diffrax.AbstractSolver:
    """Return a diffrax solver from a name in `SOLVERS`, an instance, or None.

    `None` gives Kvaerno5 (5th-order, A-L stable ESDIRK).

    **Raises:** `ValueError` for an unknown name or an explicit (non-implicit) solver.
    """
    if solver is None:
        return diffrax.Kvaerno5()
    if isinstance(solver, str):
        key = solver.lower().replace("-", "").replace("_", "")
        if key not in SOLVERS:
            raise ValueError(
                f"unknown solver {solver!r}; choose one of {sorted(SOLVERS)} or pass a "
                "diffrax implicit solver instance."
            )
        return SOLVERS[key]()
    if not isinstance(solver, diffrax.AbstractImplicitSolver):
        raise ValueError(
            f"{type(solver).__name__} is not an implicit solver; the models are stiff, "
            "pass e.g. diffrax.Kvaerno5() or tendax.TRBDF2()."
        )
    return solver


def integrate(
    vector_field,
    y0,
    t1,
    ts,
    args,
    *,
    solver: diffrax.AbstractSolver,
    rtol: float,
    atol: float,
    max_steps: int,
    dt0,
    t0=0.0,
    throw: bool = False,
    progress: bool = False,
    jump_ts=None,
):
    """Integrate `y' = vector_field(t, y, args)` from `t0` to `t1`, saving at `ts`.

    The one place where every tendax model calls diffrax, so solver settings (step
    controller, Newton settings) are tuned once for all models. Jittable and
    vmappable (`t1`, `ts`, `args` may be batched).

    **Arguments:**

    - `vector_field`: `f(t, y, args)`.
    - `y0`: initial state; `t0`, `t1`: time span (s); `ts`: save times (s).
    - `solver`: a diffrax implicit solver; `rtol`, `atol`: PID tolerances.
    - `max_steps`: step budget; `dt0`: initial step (s).
    - `throw`: raise inside jit (diffrax runtime error) on failure.
    - `progress`: show a tqdm progress bar.
    - `jump_ts`: times of discontinuities of the right-hand side, handed to the
      step-size controller so no step straddles them.

    **Returns:** `(ys, num_steps, result)`.
    """
    controller = diffrax.PIDController(rtol=rtol, atol=atol, jump_ts=jump_ts)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        solver,
        t0=t0,
        t1=t1,
        dt0=dt0,
        y0=y0,
        args=args,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=controller,
        max_steps=max_steps,
        throw=throw,
        progress_meter=(
            diffrax.TqdmProgressMeter() if progress else diffrax.NoProgressMeter()
        ),
    )
    return sol.ys, sol.stats["num_steps"], sol.result
