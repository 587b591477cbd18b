"""`integrate`: the one place where tendax calls `diffrax.diffeqsolve`.

Solver settings shared by all models live here: the PI step-size controller, the
floors of the Newton tolerances, the stiff error filter, and the input checks of the
tolerances and the step budget.
"""

from __future__ import annotations

import numbers

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .._internal._errors import runtime_checks, warn_if_below_atol
from .._internal._progress import progress_meter
from .._internal._validate import check_count, check_tolerances
from ._filter import StiffErrorFilter
from ._sensitivity import ForwardSensitivity, solve_with_sensitivities

#: Default PI coefficients of the step-size controller (Hairer & Wanner II, IV.2;
#: diffrax's suggestion for stiff problems). Measured on the string model at rtol
#: 1e-8: 2x fewer steps than the I controller (`pcoeff = 0, icoeff = 1`), 15x fewer
#: rejections, similar accuracy.
PCOEFF = 0.3
ICOEFF = 0.3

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


def _takes_controller_tols(finder) -> bool:
    # `diffrax.with_stepsize_controller_tols` marks rtol/atol/norm with a sentinel that
    # diffeqsolve swaps for the controller's. The sentinel itself is private
    # (diffrax._root_finder.use_stepsize_tol), so test what it is not: a root finder
    # with its own tolerances holds a number (or an array) there.
    rtol = getattr(finder, "rtol", None)
    return rtol is not None and not isinstance(rtol, (numbers.Number, np.ndarray, jax.Array))


def _with_newton_floors(solver, rtol: float, atol: float, norm):
    """Give a controller-tolerance root finder concrete, floored tolerances."""
    finder = getattr(solver, "root_finder", None)
    if finder is None or not _takes_controller_tols(finder):
        return solver
    return eqx.tree_at(
        lambda s: (s.root_finder.rtol, s.root_finder.atol, s.root_finder.norm),
        solver,
        # jnp.maximum: the tolerances may be traced (a new tolerance is not a new program).
        (jnp.maximum(rtol, NEWTON_RTOL_MIN), jnp.maximum(atol, NEWTON_ATOL_MIN), norm),
    )


def _is_diagonally_implicit(solver) -> bool:
    tableau = getattr(solver, "tableau", None)
    return (isinstance(solver, diffrax.AbstractImplicitSolver)
            and not isinstance(solver, StiffErrorFilter)
            and isinstance(tableau, diffrax.ButcherTableau)
            and tableau.a_diagonal is not None and float(np.max(tableau.a_diagonal)) > 0)


def _barrier(tree):
    arrays, rest = eqx.partition(tree, eqx.is_array)
    return eqx.combine(jax.lax.optimization_barrier(arrays), rest)


def _solve(inputs, *, adjoint, max_steps, throw, progress):
    vector_field, y0, t0, t1, ts, args, dt0, solver, controller = inputs
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field), solver, t0=t0, t1=t1, dt0=dt0, y0=y0, args=args,
        saveat=diffrax.SaveAt(ts=ts), stepsize_controller=controller,
        max_steps=max_steps, throw=throw, adjoint=adjoint,
        progress_meter=progress_meter(progress),
    )
    return sol.ys, sol.stats["num_steps"], sol.result


# The default adjoint: the value from diffrax's plain (non-checkpointed) forward loop,
# a reverse-mode gradient from its checkpointed loop. `ForwardMode`'s `lax.while_loop`
# costs 1.4-1.7x less per step than `RecursiveCheckpointAdjoint`'s checkpointed loop
# (measured on the 12-frequency string sweep, `benchmarks/levers.py`) but cannot be
# reverse-differentiated; under `jax.grad`/`jax.vjp` the forward rule below runs the
# checkpointed solve instead and keeps its VJP, so a gradient costs what it did with
# `RecursiveCheckpointAdjoint` and a plain solve gets the fast loop. (Forward-mode
# `jax.jvp` needs `adjoint=diffrax.ForwardMode()`, as with the checkpointed default.)
@eqx.filter_custom_vjp
def _solve_auto(inputs, **settings):
    return _solve(inputs, adjoint=diffrax.ForwardMode(), **settings)


@_solve_auto.def_fwd
def _solve_auto_fwd(perturbed, inputs, **settings):
    # Differentiate exactly the perturbed leaves (as arrays: eagerly, a perturbed
    # Python float closed over by the vector field arrives here as a float).
    diff, rest = eqx.partition(inputs, perturbed)
    diff = jax.tree_util.tree_map(jnp.asarray, diff)
    out, vjp = eqx.filter_vjp(
        lambda d: _solve(eqx.combine(d, rest), adjoint=diffrax.RecursiveCheckpointAdjoint(),
                         **settings),
        diff,
    )
    return out, (vjp, out)


@_solve_auto.def_bwd
def _solve_auto_bwd(residuals, grad_out, perturbed, inputs, **settings):
    del perturbed, inputs, settings
    vjp, (ys, num_steps, result) = residuals
    # Only the states carry a cotangent (the step count and result code are integers);
    # a state nobody differentiated gets a zero one.
    ys_bar = grad_out[0]
    if ys_bar is None:
        ys_bar = jax.tree_util.tree_map(jnp.zeros_like, ys)
    else:
        ys_bar = jax.tree_util.tree_map(
            lambda g, y: jnp.zeros_like(y) if g is None else g, ys_bar, ys,
            is_leaf=lambda x: x is None)
    no_cotangent = jax.tree_util.tree_map(lambda _: None, (num_steps, result))
    return vjp((ys_bar, *no_cotangent))[0]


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
    stepsize_controller=None,
):
    """Integrate `y' = vector_field(t, y, args)` from `t0` to `t1`, saving at `ts`.

    The one place where every tendax model calls diffrax, so solver settings (step
    controller, Newton settings) are tuned once for all models. Jittable and
    vmappable (`t1`, `ts`, `args` may be batched).

    **Arguments:**

    - `vector_field`: `f(t, y, args)`.
    - `y0`: initial state; `t0`, `t1`: time span; `ts`: save times.
    - `solver`: a diffrax solver (`make_solver`); `rtol`, `atol`: PID tolerances,
      finite and > 0.
    - `max_steps`: step budget, an integer >= 1.
    - `dt0`: initial step, or None for diffrax's automatic choice.
    - `throw`: raise inside jit (diffrax runtime error) on failure. With `throw=False`
      the result code says it, and diffrax's checks of its inputs (save times, `dt0`)
      give NaN instead of raising, so the program holds no host callback
      (`tendax._internal._errors.runtime_checks`; the entry points check those inputs
      on the host first).
    - `progress`: show a tqdm progress bar (`tendax._internal._progress`: refreshed at
      most every 30 s when stderr is not a terminal; None: only on a terminal).
    - `jump_ts`: times of discontinuities of the right-hand side, handed to the
      step-size controller so no step straddles them.
    - `pcoeff`, `icoeff`, `dcoeff`: PID coefficients of the step-size controller
      (default PI 0.3/0.3, see `PCOEFF`; `0, 1, 0` is diffrax's I controller).
    - `norm`: norm of the scaled error estimate (default diffrax's RMS norm).
    - `filter_error`: wrap a diagonally implicit RK solver in `StiffErrorFilter`
      (filtered error estimate on stiff components).
    - `adjoint`: None (the value from the plain forward loop; under `jax.grad` the
      gradient of `RecursiveCheckpointAdjoint`), `ForwardSensitivity()` (`jax.jvp`/
      `jacfwd` from the sensitivity equations: the cheapest forward-mode Jacobian for a
      few parameters) or a diffrax adjoint (`diffrax.ForwardMode()`: `jax.jvp`/`jacfwd`
      through the solver's arithmetic).
    - `stepsize_controller`: a diffrax step-size controller used instead of tendax's
      PID controller (whose `rtol`, `atol`, `pcoeff`, ... are then not used for the
      step size; `rtol`, `atol` still set the Newton tolerances of implicit stages).
      Pass `jump_ts` to your controller, not here.

    **Returns:** `(ys, num_steps, result)`: the states at `ts` (NaN at the save times
    a failed solve did not reach), the number of steps, the diffrax result. Called
    eagerly it warns (`tendax.ToleranceWarning`) when the whole solution stays below
    `1e3 atol` (then atol, not rtol, sets its accuracy).

    **Raises:** `ValueError` (at trace time) for a tolerance that is not finite and
    > 0, a `max_steps` that is not a positive integer, or an `adjoint` that is not a
    diffrax adjoint, or a `stepsize_controller` that is not a diffrax step-size
    controller (or comes with `jump_ts`).
    """
    check_tolerances(rtol, atol)
    max_steps = check_count("max_steps", max_steps, 1)
    if adjoint is not None and not isinstance(
            adjoint, (diffrax.AbstractAdjoint, ForwardSensitivity)):
        raise ValueError(
            "adjoint must be None, tendax.solvers.ForwardSensitivity() or a diffrax adjoint "
            f"(e.g. diffrax.ForwardMode()), got {adjoint!r}."
        )
    if stepsize_controller is not None and not isinstance(
            stepsize_controller, diffrax.AbstractStepSizeController):
        raise ValueError(
            "stepsize_controller must be None or a diffrax step-size controller (e.g. "
            f"diffrax.PIDController(rtol=1e-8, atol=1e-10)), got {stepsize_controller!r}."
        )
    if stepsize_controller is not None and jump_ts is not None:
        raise ValueError("with a stepsize_controller, give the jump times to it "
                         "(e.g. diffrax.PIDController(..., jump_ts=...)).")
    # Under the caller's jax.jit the inputs it closes over are constants, which XLA
    # folds into the vector field: other round-off, which the adaptive steps carry up
    # to the tolerance (measured: 1e-7 relative on the string model at rtol 1e-8 with a
    # traced y0). Behind the barrier the solve compiles to the same arithmetic traced or
    # eager (measured: identical), so tracing an input does not change the numbers.
    # Two barriers: a tangent of the state or the parameters must not spread (as
    # instantiated zeros) to the times, which `ForwardSensitivity` does not differentiate.
    y0, args = _barrier((y0, args))
    t0, t1, ts, dt0, jump_ts = _barrier((t0, t1, ts, dt0, jump_ts))
    if stepsize_controller is None:
        controller = diffrax.PIDController(
            rtol=rtol, atol=atol, jump_ts=jump_ts, pcoeff=pcoeff, icoeff=icoeff,
            dcoeff=dcoeff, **({} if norm is None else {"norm": norm}),
        )
    else:
        controller = stepsize_controller
    solver = _with_newton_floors(solver, rtol, atol, norm or optx.rms_norm)
    if filter_error and _is_diagonally_implicit(solver):
        solver = StiffErrorFilter(solver)
    inputs = (vector_field, y0, t0, t1, ts, args, dt0, solver, controller)
    settings = dict(max_steps=max_steps, throw=throw, progress=progress)
    # With throw=False the result code is read after the call, so diffrax's own input
    # checks become NaN outputs: the program holds no host callback and JAX's
    # persistent compilation cache can store it (`runtime_checks`).
    with runtime_checks(throw):
        ys, num_steps, result = _dispatch(vector_field, y0, args, inputs, adjoint, settings)
    # A failed solve leaves inf at the save times it did not reach; NaN says "no value"
    # (and a finite value saved before the failure stays).
    ok = result == diffrax.RESULTS.successful
    ys = jax.tree_util.tree_map(lambda y: jnp.where(ok | jnp.isfinite(y), y, jnp.nan), ys)
    # Called eagerly (concrete states) every model gets the check here; the jitted
    # entry points call `warn_if_below_atol` on their concrete result instead.
    warn_if_below_atol(ys, atol, "tendax.solvers.integrate")
    return ys, num_steps, result


def _dispatch(vector_field, y0, args, inputs, adjoint, settings):
    """`_solve` through the adjoint `integrate` was given."""
    _, _, t0, t1, ts, _, dt0, solver, controller = inputs
    if adjoint is None or isinstance(adjoint, ForwardSensitivity):
        # The custom VJP (JVP) may not close over arrays being differentiated: hoist the ones
        # the vector field closes over into its arguments (`jax.closure_convert`).
        # diffrax calls the field with a float64 time, as here.
        dyn_args, static_args = eqx.partition(args, eqx.is_array)

        def plain(t, y, dyn):
            return vector_field(t, y, eqx.combine(dyn, static_args))

        t_example = jnp.asarray(t0, dtype=jnp.result_type(float))
        converted, consts = jax.closure_convert(plain, t_example, y0, dyn_args)

        def field(t, y, a):
            return converted(t, y, a[0], *a[1])

        inputs = (field, y0, t0, t1, ts, (dyn_args, consts), dt0, solver, controller)
        if adjoint is None:
            ys, num_steps, result = _solve_auto(inputs, **settings)
        else:
            ys, num_steps, result = solve_with_sensitivities(_solve, inputs, settings)
    else:
        ys, num_steps, result = _solve(inputs, adjoint=adjoint, **settings)
    return ys, num_steps, result
