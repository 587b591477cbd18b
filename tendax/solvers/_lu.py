"""Unrolled LU factorisation for the small dense Newton systems of the implicit stages.

The models' states are small (4 for the string model), so a Newton solve of
`(I - gamma h J) dx = r` is dominated by per-op overhead: LAPACK's `getrf`, the pivot
permutation and the two triangular solves of `lineax.LU` cost far more than a 4x4
elimination, worst of all under `jax.vmap` (2.8x per lock-step step for a 12-member
batch; see `docs/performance.md#solver-defaults`). `small_lu` unrolls the elimination into
a few dozen fused elementwise ops instead.
"""

from __future__ import annotations

import equinox as eqx
import equinox.internal as eqxi
import jax.numpy as jnp
import lineax as lx
import lineax.internal as lxi
import numpy as np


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
    """Solve `A x = b` (or `A^T x = b`) from `small_lu(A)`; unrolled substitution.

    **Arguments:**

    - `lu`, `perm`: the factors `small_lu(A)` returns.
    - `vector`: the right-hand side `b`, shape `(n,)`.
    - `transpose`: solve with `A^T` instead of `A` (same factors).

    **Returns:** `x`, shape `(n,)`; non-finite for a singular `A`.
    """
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
