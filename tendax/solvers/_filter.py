"""`StiffErrorFilter`: the filtered error estimate of Radau5 for diffrax's ESDIRKs."""

from __future__ import annotations

import diffrax
import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np

from ._lu import SmallDenseSolver, small_lu, small_lu_solve


class StiffErrorFilter(diffrax.AbstractWrappedSolver):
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

    A `diffrax.AbstractWrappedSolver`, so diffrax's `isinstance` checks see the wrapped
    solver (`isinstance(StiffErrorFilter(Kvaerno5()), diffrax.AbstractImplicitSolver)`
    holds): diffrax fills in the root finder's controller tolerances and, under
    `diffrax.ForwardMode()`, switches the wrapped solver's stage loop to a plain
    `lax` scan (`scan_kind`), so forward-mode derivatives work through the filter.

    **Arguments:**

    - `solver`: a diffrax ESDIRK/SDIRK solver (`Kvaerno3/4/5`, `TRBDF2`).
    """

    solver: diffrax.AbstractSolver

    # Everything but `step` is the wrapped solver's. diffrax reads these attributes
    # (`root_finder` for the controller tolerances, `scan_kind` in its forward-mode and
    # direct adjoints) once its `isinstance` checks have passed through the wrapper.

    @property
    def term_structure(self):
        return self.solver.term_structure

    @property
    def interpolation_cls(self):
        return self.solver.interpolation_cls

    @property
    def term_compatible_contr_kwargs(self):
        return self.solver.term_compatible_contr_kwargs

    @property
    def root_finder(self):
        return self.solver.root_finder

    @property
    def root_find_max_steps(self):
        return self.solver.root_find_max_steps

    @property
    def scan_kind(self):
        return self.solver.scan_kind

    @property
    def tableau(self):
        return self.solver.tableau

    def order(self, terms):
        return self.solver.order(terms)

    def strong_order(self, terms):
        return self.solver.strong_order(terms)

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
        # The filter only shapes the step-size control; no derivative flows through J.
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
