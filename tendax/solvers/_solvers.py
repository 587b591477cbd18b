"""Implicit Runge--Kutta solvers and the solver defaults used by every model.

The string model is stiff (`beta ~ 1.3e7 1/s` against forcing at a few Hz), so
every model is integrated with an L-stable implicit method: Kvaerno's ESDIRK
family from diffrax, or TR-BDF2, the method of MATLAB's `ode23tb` that [P14]
used, written here as a diffrax ESDIRK tableau.

Performance (see `../shared/spec/PERFORMANCE.md` and `benchmarks/string_sweep.py`):
the states are small (4 for the string model), so a step is dominated by per-op
overhead rather than arithmetic. Two defaults set here matter most:

- the Newton systems `(I - gamma h J) dx = r` are solved by `SmallDenseSolver`, an
  unrolled LU with partial pivoting, instead of lineax's LU: LAPACK's `getrf` and
  the pivot/triangular-solve ops cost far more than a 4x4 elimination, worst of all
  under `jax.vmap` (2.8x per lock-step step for a 12-member batch);
- the step-size controller is a PI controller (`pcoeff = icoeff = 0.3`) rather than
  diffrax's default I controller, which on the string model rejects about every
  second step (2x fewer steps at the same accuracy).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import ClassVar

import diffrax
import equinox as eqx
import equinox.internal as eqxi
import jax
import jax.flatten_util
import jax.numpy as jnp
import lineax as lx
import lineax.internal as lxi
import numpy as np
import optimistix as optx
from diffrax._root_finder import VeryChord, use_stepsize_tol, with_stepsize_controller_tols
from diffrax._solver.runge_kutta import AbstractESDIRK, ButcherTableau

#: Default PI coefficients of the step-size controller (Hairer & Wanner II, IV.2;
#: diffrax's suggestion for stiff problems). Measured on the string model at rtol
#: 1e-8: 2x fewer steps than the I controller (`pcoeff = 0, icoeff = 1`), 15x fewer
#: rejections, similar accuracy.
PCOEFF = 0.3
ICOEFF = 0.3


def small_lu(matrix):
    """LU factorisation with partial pivoting of a small matrix, fully unrolled.

    Row swaps are written as `jnp.where`, so the factorisation is a few dozen fused
    elementwise ops (no LAPACK call, no loop): cheap under `jax.vmap`, where lineax's
    LU (LAPACK `getrf` + pivot permutation + two triangular solves) costs more than
    the rest of an implicit step. A singular matrix gives non-finite solutions,
    which the Newton iteration reports as divergence (the step is then retried
    smaller).

    **Arguments:** `matrix`, shape `(n, n)`, `n` small (the code is unrolled `n^3`).

    **Returns:** `(lu, perm)`: `lu` holds the unit-lower `L` below the diagonal and
    `U` on and above it, and `perm` is the permutation matrix with
    `perm @ matrix = L @ U`.
    """
    n = matrix.shape[-1]
    # Carry the permutation as extra columns so every swap moves it too.
    aug = jnp.concatenate([matrix, jnp.eye(n, dtype=matrix.dtype)], axis=-1)
    rows = [aug[i] for i in range(n)]
    for k in range(n):
        for i in range(k + 1, n):
            swap = jnp.abs(rows[i][k]) > jnp.abs(rows[k][k])
            rows[k], rows[i] = (jnp.where(swap, rows[i], rows[k]),
                                jnp.where(swap, rows[k], rows[i]))
        # Eliminate only in the U part right of column k; the L multipliers to the
        # left and the permutation columns are only ever swapped.
        active = np.arange(2 * n) > k
        active[n:] = False
        for i in range(k + 1, n):
            factor = rows[i][k] / rows[k][k]
            rows[i] = jnp.where(active, rows[i] - factor * rows[k], rows[i]).at[k].set(factor)
    aug = jnp.stack(rows)
    return aug[:, :n], aug[:, n:]


def small_lu_solve(lu, perm, vector, transpose=False):
    """Solve `A x = b` (or `A^T x = b`) from `small_lu(A)`; unrolled substitution."""
    n = vector.shape[-1]
    x = [None] * n
    if not transpose:
        # P A = L U:  L y = P b,  U x = y.
        y = list(jnp.sum(perm * vector[None, :], axis=1))
        for i in range(n):
            for j in range(i):
                y[i] = y[i] - lu[i, j] * y[j]
        for i in reversed(range(n)):
            acc = y[i]
            for j in range(i + 1, n):
                acc = acc - lu[i, j] * x[j]
            x[i] = acc / lu[i, i]
        return jnp.stack(x)
    # A^T = U^T L^T P:  U^T z = b,  L^T w = z,  x = P^T w.
    z = [None] * n
    for i in range(n):
        acc = vector[i]
        for j in range(i):
            acc = acc - lu[j, i] * z[j]
        z[i] = acc / lu[i, i]
    for i in reversed(range(n)):
        acc = z[i]
        for j in range(i + 1, n):
            acc = acc - lu[j, i] * x[j]
        x[i] = acc
    w = jnp.stack(x)
    return jnp.sum(perm * w[:, None], axis=0)


class SmallDenseSolver(lx.AbstractLinearSolver):
    """Linear solver for the small dense Newton systems of the implicit stages.

    For `n <= max_size` unknowns, `init` factorises by `small_lu` (once per step:
    diffrax's `VeryChord` reuses one Jacobian for all stages) and every Newton
    iteration is an unrolled forward/back substitution. Larger systems fall back
    to `lineax.LU`.

    **Arguments:**

    - `max_size`: largest system solved unrolled (compile time grows like
      `max_size^3`).
    """

    max_size: int = eqx.field(static=True, default=8)

    def init(self, operator, options):
        if operator.in_size() != operator.out_size():
            raise ValueError("SmallDenseSolver needs a square operator.")
        if operator.in_size() > self.max_size:
            return eqxi.Static("lu"), lx.LU().init(operator, options)
        packed = lxi.pack_structures(operator)
        factors = small_lu(operator.as_matrix())
        return eqxi.Static("small"), (factors, packed, eqxi.Static(False))

    def compute(self, state, vector, options):
        kind, inner = state
        if kind.value == "lu":
            return lx.LU().compute(inner, vector, options)
        (lu, perm), packed, transposed = inner
        vec = lxi.ravel_vector(vector, packed)
        solution = small_lu_solve(lu, perm, vec, transpose=transposed.value)
        return lxi.unravel_solution(solution, packed), lx.RESULTS.successful, {}

    def transpose(self, state, options):
        kind, inner = state
        if kind.value == "lu":
            inner, options = lx.LU().transpose(inner, options)
            return (kind, inner), options
        factors, packed, transposed = inner
        packed = lxi.transpose_packed_structures(packed)
        return (kind, (factors, packed, eqxi.Static(not transposed.value))), {}

    def conj(self, state, options):
        kind, inner = state
        if kind.value == "lu":
            inner, options = lx.LU().conj(inner, options)
            return (kind, inner), options
        (lu, perm), packed, transposed = inner
        return (kind, ((lu.conj(), perm), packed, transposed)), {}

    def assume_full_rank(self):
        return True


#: Newton stopping constant of `default_root_finder` (diffrax's default is 0.01).
#: Measured on the string sweep (12 frequencies x 10 s, rtol 1e-8): 0.1 halves the
#: lock-step steps (6.8k vs 12.3k) -- at 0.01 the chord iteration often runs out of
#: iterations and the step is rejected -- at an error of 1.1e-6 vs 5e-7 of the
#: amplitude (Radau at rtol 1e-11).
NEWTON_KAPPA = 0.1


def default_root_finder(kappa: float = NEWTON_KAPPA) -> optx.AbstractRootFinder:
    """diffrax's `VeryChord` (one Jacobian per step) with `SmallDenseSolver`.

    Its tolerances are those of the step-size controller; `kappa` is the
    convergence constant (`NEWTON_KAPPA`).
    """
    return with_stepsize_controller_tols(VeryChord)(
        kappa=kappa, linear_solver=SmallDenseSolver()
    )


class StiffErrorFilter(diffrax.AbstractImplicitSolver):
    """An ESDIRK whose error estimate is filtered by `(I - gamma h J)^-1`.

    The embedded solutions of the Kvaerno and TR-BDF2 pairs are not L-stable, so on
    stiff components (`h |lambda| >> 1`) their error estimate does not vanish: it
    passes on Newton and round-off noise of the stiff, slaved variables at the size
    of the tolerance whatever the step. On the string model ([P14], `beta ~ 1.3e7
    1/s`) that can pin the step near `1/beta` in the start-up layer for 1e5+ steps
    (seen with the PI controller at 0.75 Hz). Multiplying the estimate by
    `(I - gamma h J(t0, y0))^-1` damps those components by `1/(1 + gamma h |lambda|)`
    and leaves non-stiff ones unchanged to `O(h)` -- the filter of Hairer & Wanner,
    *Solving ODEs II*, IV.8 (eq. 8.19) and Shampine (1980), used by Radau5.

    Costs one Jacobian and one unrolled LU per step (~10%).

    **Arguments:**

    - `solver`: a diffrax ESDIRK/SDIRK solver (`Kvaerno3/4/5`, `TRBDF2`).
    """

    solver: diffrax.AbstractImplicitSolver

    @property
    def term_structure(self):
        return self.solver.term_structure

    @property
    def interpolation_cls(self):
        return self.solver.interpolation_cls

    @property
    def root_finder(self):
        return self.solver.root_finder

    @property
    def root_find_max_steps(self):
        return self.solver.root_find_max_steps

    def order(self, terms):
        return self.solver.order(terms)

    def error_order(self, terms):
        return self.solver.error_order(terms)

    def init(self, terms, t0, t1, y0, args):
        return self.solver.init(terms, t0, t1, y0, args)

    def func(self, terms, t0, y0, args):
        return self.solver.func(terms, t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        y1, y_error, dense_info, solver_state, result = self.solver.step(
            terms, t0, t1, y0, args, solver_state, made_jump
        )
        gamma = float(np.max(self.solver.tableau.a_diagonal))
        flat, unflatten = jax.flatten_util.ravel_pytree(y0)
        jac = jax.jacfwd(lambda y: jax.flatten_util.ravel_pytree(
            terms.vf(t0, unflatten(y), args))[0])(flat)
        jac = jax.lax.stop_gradient(jac)
        matrix = jnp.eye(flat.size, dtype=flat.dtype) - gamma * (t1 - t0) * jac
        err_flat = jax.flatten_util.ravel_pytree(y_error)[0]
        if flat.size <= SmallDenseSolver().max_size:
            filtered = small_lu_solve(*small_lu(matrix), err_flat)
        else:
            filtered = jnp.linalg.solve(matrix, err_flat)
        # A failed step keeps its infinite error (diffrax then rejects it).
        filtered = jnp.where(jnp.isfinite(err_flat), filtered, err_flat)
        return y1, unflatten(filtered), dense_info, solver_state, result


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
    root_finder: optx.AbstractRootFinder = eqx.field(default_factory=default_root_finder)
    root_find_max_steps: int = 10

    def order(self, terms):
        del terms
        return 2


SOLVERS: dict[str, Callable[..., diffrax.AbstractSolver]] = {
    "kvaerno3": diffrax.Kvaerno3,
    "kvaerno4": diffrax.Kvaerno4,
    "kvaerno5": diffrax.Kvaerno5,
    "trbdf2": TRBDF2,
}

#: The solver `make_solver(None)` returns.
DEFAULT_SOLVER = "kvaerno5"


def make_solver(solver) -> diffrax.AbstractSolver:
    """Return a diffrax solver from a name in `SOLVERS`, an instance, or None.

    `None` gives `DEFAULT_SOLVER` (Kvaerno5: 5th-order, A-L stable ESDIRK). Solvers
    made from a name (or None) use `default_root_finder()`; an instance is returned
    as it is.

    **Raises:** `ValueError` for an unknown name or an explicit (non-implicit) solver.
    """
    if solver is None:
        solver = DEFAULT_SOLVER
    if isinstance(solver, str):
        key = solver.lower().replace("-", "").replace("_", "")
        if key not in SOLVERS:
            raise ValueError(
                f"unknown solver {solver!r}; choose one of {sorted(SOLVERS)} or pass a "
                "diffrax implicit solver instance."
            )
        return SOLVERS[key](root_finder=default_root_finder())
    if not isinstance(solver, diffrax.AbstractImplicitSolver):
        raise ValueError(
            f"{type(solver).__name__} is not an implicit solver; the models are stiff, "
            "pass e.g. diffrax.Kvaerno5() or tendax.TRBDF2()."
        )
    return solver


#: Floors of the Newton (stage-equation) tolerances. By default the root finder takes
#: the step-size controller's tolerances, but below ~1e-8 relative the residual of the
#: stiff stage equations ([P14]: `beta h ~ 1e4`) sits at round-off and Newton never
#: converges: on the string model (2 s at 1.75 Hz) at rtol 1e-10 with atol 1e-12 or
#: 1e-13 every step was rejected until `max_steps`; floors of 1e-9/1e-11 still failed
#: at atol 1e-12. With these floors it takes 1275-2037 steps and lands 5e-9 of the
#: amplitude from Radau at rtol 1e-11; at rtol >= 1e-8, atol >= 1e-10 nothing
#: changes. (Hairer & Wanner's RADAU5 bounds its Newton tolerance the same way.)
NEWTON_RTOL_MIN = 1e-8
NEWTON_ATOL_MIN = 1e-10


def _with_newton_floors(solver, rtol: float, atol: float, norm):
    """Give a controller-tolerance root finder concrete, floored tolerances."""
    finder = getattr(solver, "root_finder", None)
    if finder is None or getattr(finder, "rtol", None) is not use_stepsize_tol:
        return solver
    return eqx.tree_at(
        lambda s: (s.root_finder.rtol, s.root_finder.atol, s.root_finder.norm),
        solver,
        (max(rtol, NEWTON_RTOL_MIN), max(atol, NEWTON_ATOL_MIN), norm),
    )


def _is_diagonally_implicit(solver) -> bool:
    tableau = getattr(solver, "tableau", None)
    return (isinstance(solver, diffrax.AbstractImplicitSolver)
            and not isinstance(solver, StiffErrorFilter)
            and tableau is not None and hasattr(tableau, "a_diagonal")
            and tableau.a_diagonal is not None and float(np.max(tableau.a_diagonal)) > 0)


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
    pcoeff: float = PCOEFF,
    icoeff: float = ICOEFF,
    dcoeff: float = 0.0,
    norm=None,
    filter_error: bool = True,
    adjoint=None,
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
    - `pcoeff`, `icoeff`, `dcoeff`: PID coefficients of the step-size controller
      (default PI 0.3/0.3, see `PCOEFF`; `0, 1, 0` is diffrax's I controller).
    - `norm`: norm of the scaled error estimate (default diffrax's RMS norm).
    - `filter_error`: wrap a diagonally implicit RK solver in `StiffErrorFilter`
      (filtered error estimate on stiff components).
    - `adjoint`: a diffrax adjoint; default `RecursiveCheckpointAdjoint` (reverse
      mode). `diffrax.ForwardMode()` makes forward-mode Jacobians (calibration) cheap.

    **Returns:** `(ys, num_steps, result)`.
    """
    controller = diffrax.PIDController(
        rtol=rtol, atol=atol, jump_ts=jump_ts, pcoeff=pcoeff, icoeff=icoeff,
        dcoeff=dcoeff, **({} if norm is None else {"norm": norm}),
    )
    solver = _with_newton_floors(solver, rtol, atol, norm or optx.rms_norm)
    if filter_error and _is_diagonally_implicit(solver):
        solver = StiffErrorFilter(solver)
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
        **({} if adjoint is None else {"adjoint": adjoint}),
        progress_meter=(
            diffrax.TqdmProgressMeter() if progress else diffrax.NoProgressMeter()
        ),
    )
    return sol.ys, sol.stats["num_steps"], sol.result
