"""Linearly implicit Rosenbrock methods (Rodas4, Rodas5P) as diffrax solvers.

A Rosenbrock method replaces the Newton iterations of an implicit Runge--Kutta
method by one linear solve per stage with the matrix `I / (gamma h) - J`, `J` the
Jacobian at the start of the step: one Jacobian and one LU per step, no iteration
that can fail to converge, and an error estimate that is itself damped on stiff
components (the embedded solution is stiffly accurate). For the small stiff models
of tendax (4 states) a step is a few dozen fused elementwise ops.

The stages are written in the transformed variables of Hairer & Wanner, *Solving
ODEs II* (1996), IV.7 (eq. 7.25): with `W = I / (gamma h) - J`,

    W k_i = f(t0 + c_i h, y0 + sum_j a_ij k_j) + sum_j (C_ij / h) k_j + d_i h df/dt,

`y1 = y0 + sum_j m_j k_j`. Both methods here are stiffly accurate in the form
where the last two (Rodas5P: three) stage arguments are the previous one plus the
previous stage, `y1` is the last argument plus the last stage, and that last stage
is the error estimate.

- `Rodas4`: Hairer & Wanner (1996), IV.7, Table 7.2 (the RODAS code), order 4(3),
  6 stages, 3rd-order dense output.
- `Rodas5P`: G. Steinebach, *Construction of Rosenbrock--Wanner method Rodas5P and
  numerical benchmarks within the Julia Differential Equations package*, BIT Numer.
  Math. 63 (2023) 27, order 5(4), 8 stages, 4th-order dense output.

Coefficients as published (Hairer's RODAS code, Steinebach 2023 Table 1).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax
import equinox as eqx
import jax
import jax.flatten_util
import jax.numpy as jnp
import jax.tree_util as jtu

from ._lu import SmallDenseSolver, small_lu, small_lu_solve


class _Tableau(eqx.Module):
    """Rosenbrock coefficients in Hairer--Wanner's transformed form (see module).

    `a[i]` (stage arguments) are given for the first `len(a) + 1` stages; every later
    stage argument is the previous argument plus the previous stage, at `t0 + h`.
    `C[i]` couples stage `i + 1` to the earlier stages, `c`, `d` are the time nodes
    and time-derivative weights of the stages with their own `a` row (0 after).
    `h[r]` are the dense-output weights:
    `y(t0 + theta h) = (1 - theta) y0 + theta (y1 + (1 - theta)(q0 + theta (q1 + ...)))`,
    `q_r = sum_j h[r][j] k_j`.
    """

    gamma: float = eqx.field(static=True)
    a: tuple = eqx.field(static=True)
    C: tuple = eqx.field(static=True)
    c: tuple = eqx.field(static=True)
    d: tuple = eqx.field(static=True)
    h: tuple = eqx.field(static=True)

    @property
    def stages(self) -> int:
        return len(self.C) + 1


# Hairer & Wanner (1996) IV.7, RODAS (the coefficients of their code `rodas.f`, with the
# dense output of its `CONTRO`).
_RODAS4 = _Tableau(
    gamma=0.25,
    a=((1.544,),
       (0.9466785280815826, 0.2557011698983284),
       (3.314825187068521, 2.896124015972201, 0.9986419139977817),
       (1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950)),
    C=((-5.6688,),
       (-2.430093356833875, -0.2063599157091915),
       (-0.1073529058151375, -9.594562251023355, -20.47028614809616),
       (7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160),
       (8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136,
        -6.058818238834054)),
    c=(0.0, 0.386, 0.21, 0.63, 1.0),
    d=(0.25, -0.1043, 0.1035, -0.0362, 0.0),
    h=((10.12623508344586, -7.487995877610167, -34.80091861555747, -7.992771707568823,
        1.025137723295662, 0.0),
       (-0.6762803392801253, 6.087714651680015, 16.43084320892478, 24.76722511418386,
        -6.594389125716872, 0.0)),
)

# Steinebach (2023), Table 1 (Rodas5P).
_RODAS5P = _Tableau(
    gamma=0.21193756319429014,
    a=((3.0,),
       (2.849394379747939, 0.45842242204463923),
       (-6.954028509809101, 2.489845061869568, -10.358996098473584),
       (2.8029986275628964, 0.5072464736228206, -0.3988312541770524, -0.04721187230404641),
       (-7.502846399306121, 2.561846144803919, -11.627539656261098, -0.18268767659942256,
        0.030198172008377946)),
    C=((-14.155112264123755,),
       (-17.97296035885952, -2.859693295451294),
       (147.12150275711716, -1.41221402718213, 71.68940251302358),
       (165.43517024871676, -0.4592823456491126, 42.90938336958603, -5.961986721573306),
       (24.854864614690072, -3.0009227002832186, 47.4931110020768, 5.5814197821558125,
        -0.6610691825249471),
       (30.91273214028599, -3.1208243349937974, 77.79954646070892, 34.28646028294783,
        -19.097331116725623, -28.087943162872662),
       (37.80277123390563, -3.2571969029072276, 112.26918849496327, 66.9347231244047,
        -40.06618937091002, -54.66780262877968, -9.48861652309627)),
    c=(0.0, 0.6358126895828704, 0.4095798393397535, 0.9769306725060716,
       0.4288403609558664, 1.0),
    d=(0.21193756319429014, -0.42387512638858027, -0.3384627126235924,
       1.8046452872882734, 2.325825639765069, 0.0),
    h=((25.948786856663858, -2.5579724845846235, 10.433815404888879, -2.3679251022685204,
        0.524948541321073, 1.1241088310450404, 0.4272876194431874, -0.17202221070155493),
       (-9.91568850695171, -0.9689944594115154, 3.0438037242978453, -24.495224566215796,
        20.176138334709044, 15.98066361424651, -6.789040303419874, -6.710236069923372),
       (11.419903575922262, 2.8879645146136994, 72.92137995996029, 80.12511834622643,
        -52.072871366152654, -59.78993625266729, -0.15582684282751913, 4.883087185713722)),
)


class RosenbrockInterpolation(diffrax.AbstractLocalInterpolation):
    """Dense output of a Rodas step: `(1 - s) y0 + s (y1 + (1 - s)(q0 + s (q1 + ...)))`,
    `s = (t - t0) / (t1 - t0)` (Hairer & Wanner 1996, IV.7; Steinebach 2023)."""

    t0: jax.Array
    t1: jax.Array
    y0: object
    y1: object
    q: object  # the dense vectors, stacked on a leading axis (pytree like y0)

    def evaluate(self, t0, t1=None, left=True):
        del left
        if t1 is not None:
            return jtu.tree_map(lambda a, b: a - b, self.evaluate(t1), self.evaluate(t0))
        s = jnp.where(self.t1 == self.t0, 0.0, (t0 - self.t0)
                      / jnp.where(self.t1 == self.t0, 1.0, self.t1 - self.t0))

        def one(y0, y1, q):
            poly = q[-1]
            for r in range(q.shape[0] - 2, -1, -1):
                poly = q[r] + s * poly
            return (1 - s) * y0 + s * (y1 + (1 - s) * poly)

        return jtu.tree_map(one, self.y0, self.y1, self.q)


class AbstractRosenbrock(diffrax.AbstractAdaptiveSolver):
    """A linearly implicit Rosenbrock (Rodas-type) method; see the module docstring.

    One Jacobian `J = df/dy` and `df/dt` (forward-mode autodiff), one LU of
    `I / (gamma h) - J` (`small_lu`, unrolled, for up to `SmallDenseSolver().max_size`
    states; `jnp.linalg.solve` otherwise) and `s` right-hand-side evaluations per
    step. Differentiable in every mode (the derivative of the discrete scheme,
    second derivatives of `f` included).
    """

    term_structure: ClassVar = diffrax.AbstractTerm
    interpolation_cls: ClassVar[Callable[..., RosenbrockInterpolation]] = (
        RosenbrockInterpolation
    )
    rosenbrock_tableau: ClassVar[_Tableau]

    def init(self, terms, t0, t1, y0, args):
        del terms, t0, t1, y0, args
        return None

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        del solver_state, made_jump
        tab = self.rosenbrock_tableau
        flat0, unflatten = jax.flatten_util.ravel_pytree(y0)
        n = flat0.size
        h = t1 - t0

        def f(t, y):
            return jax.flatten_util.ravel_pytree(terms.vf(t, unflatten(y), args))[0]

        def f_ty(z):
            out = f(z[0], z[1:])
            return out, out

        z0 = jnp.concatenate([jnp.reshape(jnp.asarray(t0, flat0.dtype), (1,)), flat0])
        jac_ty, f0 = jax.jacfwd(f_ty, has_aux=True)(z0)
        dfdt, jac = jac_ty[:, 0], jac_ty[:, 1:]
        matrix = jnp.eye(n, dtype=flat0.dtype) / (tab.gamma * h) - jac
        if n <= SmallDenseSolver().max_size:
            factors = small_lu(matrix)

            def solve(rhs):
                return small_lu_solve(*factors, rhs)
        else:

            def solve(rhs):
                return jnp.linalg.solve(matrix, rhs)

        ks = []
        u = flat0
        n_rows = len(tab.a) + 1  # stages with their own argument row
        for i in range(tab.stages):
            if i == 0:
                fi = f0
            elif i < n_rows:
                u = flat0 + sum(a * k for a, k in zip(tab.a[i - 1], ks, strict=True))
                fi = f(t0 + tab.c[i] * h, u)
            else:
                u = u + ks[-1]
                fi = f(t1, u)
            rhs = fi
            if i > 0:
                rhs = rhs + sum(c * k for c, k in zip(tab.C[i - 1], ks, strict=True)) / h
            if i < len(tab.d) and tab.d[i] != 0.0:
                rhs = rhs + (tab.d[i] * h) * dfdt
            ks.append(solve(rhs))
        y1 = u + ks[-1]
        y_error = ks[-1]
        stacked = jnp.stack(ks)
        q = jnp.stack([jnp.asarray(row, flat0.dtype) @ stacked for row in tab.h])
        # A non-finite step (e.g. a singular matrix) is left as it is: diffrax's error
        # norm is then infinite and the step is rejected.
        unflatten_q = jax.vmap(unflatten)
        dense_info = dict(y0=y0, y1=unflatten(y1), q=unflatten_q(q))
        return (unflatten(y1), unflatten(y_error), dense_info, None,
                diffrax.RESULTS.successful)


class Rodas4(AbstractRosenbrock):
    """Rodas4: the 4th-order, 6-stage, L-stable, stiffly accurate Rosenbrock method
    of Hairer & Wanner, *Solving ODEs II* (1996), IV.7 (their code RODAS), with an
    embedded 3rd-order error estimate and 3rd-order dense output."""

    rosenbrock_tableau: ClassVar[_Tableau] = _RODAS4

    def order(self, terms):
        del terms
        return 4


class Rodas5P(AbstractRosenbrock):
    """Rodas5P: the 5th-order, 8-stage, L-stable, stiffly accurate Rosenbrock method
    of Steinebach (BIT Numer. Math. 63, 2023), with an embedded 4th-order error
    estimate and 4th-order dense output; the Rosenbrock method of choice of
    OrdinaryDiffEq.jl for tight tolerances."""

    rosenbrock_tableau: ClassVar[_Tableau] = _RODAS5P

    def order(self, terms):
        del terms
        return 5
