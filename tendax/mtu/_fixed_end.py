"""The muscle-tendon unit in fixed-end contraction [M12 §3.3, eqs. 19-22].

With the total length `l_o + x_o` held fixed, the tendon length is
`x = l_o + x_o - l` [M12, eq. 21] and, inertia neglected, the unit obeys the
implicit equation [M12, eq. 22]

    e(l, l', t) = F_max n_a f_l(l) f_v(l') + F_km(l) + (eta_m + eta_t) l' - F_kt(x) = 0

(`docs/mtu.md#implicit-equation`). `e` is strictly increasing in `l'`, so the vector
field solves it for `l'` with a bracketed Newton iteration, differentiated by the
implicit-function theorem (`solve_velocity`), and diffrax integrates the state
`(eps_t, n_e, n_a)` with the tendon strain `eps_t = (x - x_o)/x_o` in place of
`l`, so that every state component is O(0.01-1) and one `(rtol, atol)` pair suits
all three.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._internal import _xarray
from .._internal._batching import as_arrays, floats_as_arrays, map_over_batch, require
from .._internal._errors import (
    checked_jit,
    host_checked,
    raise_if_failed,
    warn_if_implausible,
)
from .._internal._validate import (
    check_choice,
    check_positive,
    check_ts,
    is_concrete,
    tolerance_arrays,
)
from ..muscle._activation import Command, Samples, activation_rate, tetanus
from ..muscle._hill import force_length, passive_force, solve_velocity
from ..muscle._params import MuscleParams
from ..solvers import integrate, make_solver
from ..tendon._force import TendonTable, force_table, linear_force_table
from ..tendon._params import TendonParams
from ._params import MTUParams

TENDON_MODELS = ("multiscale", "linear")

N_TABLE = 961
"""Nodes of the tendon force table (uniform in strain, step 2.5e-4): the Hermite
table is then within 1e-7 N of the cat-soleus law (4th order: 2.5e-5 N at 241 nodes)."""
EPS_TABLE_MAX = 0.24
"""Largest tabulated tendon strain; beyond it the table continues linearly, which is
exact once the fibers are straight (`eps > pi^2 r_a^2`, [M12, eq. 2]) for the default
constant collagen modulus."""


SOLVER_PRESET = "newton"
"""The solver preset of the FEC (`tendax.solvers.PRESETS`): full Newton stages, since
the Jacobian of this vector field changes fast when the activation switches (see
`tendax.solvers.newton_root_finder` for the measurements)."""

DEFAULT_SOLVER = make_solver(None, preset=SOLVER_PRESET)
"""The solver `solver=None` gives: Kvaerno5 with full Newton stages."""


def muscle_velocity(muscle, table, x_o, eta_t, n_a, eps):
    """`l'` (m/s) at tendon strain `eps` and activation `n_a` [M12, eqs. 21-22]."""
    l = muscle.l_o - x_o * eps
    F_kt = elastic_force(table, eps)
    A = muscle.F_max * n_a * force_length(muscle, l)
    G = passive_force(muscle, l) - F_kt
    return solve_velocity(A, G, muscle.eta_m + eta_t, muscle)


def fec_vector_field(t, y, args):
    """Vector field of the fixed-end contraction, state `(eps_t, n_e, n_a)`.

    `eps_t' = -l'/x_o` with `l'` from [M12, eq. 22]; `n_e'`, `n_a'` from
    [M12, eqs. 13-14]. `args = (muscle, table, x_o, eta_t, u_fn)`.
    """
    muscle, table, x_o, eta_t, u_fn = args
    v = muscle_velocity(muscle, table, x_o, eta_t, y[2], y[0])
    dn_e, dn_a = activation_rate(muscle, u_fn(t), y[1], y[2])
    return jnp.stack([-v / x_o, dn_e, dn_a])


class FECResult(eqx.Module):
    """A fixed-end contraction: time series at the save times `ts`."""

    ts: Array
    """Save times (s)."""
    force: Array
    """MTU force `F = F_kt(x) + eta_t x'` (N), the reaction of the fixed ends [M12, eq. 20]."""
    elastic_force: Array
    """Elastic tendon force `F_kt(x)` (N) [M12, eq. 10]."""
    muscle_length: Array
    """`l` (m)."""
    muscle_velocity: Array
    """`l'` (m/s), negative when shortening."""
    n_e: Array
    """Neural excitation (-)."""
    n_a: Array
    """Activation (-)."""
    tendon_elongation: Array
    """`x - x_o = l_o - l` (m)."""
    num_steps: Array
    """Solver steps."""
    result: diffrax.RESULTS
    """diffrax result code."""

    def to_xarray(self):  # an xarray.Dataset: tendax/_internal/_xarray.py
        return _xarray.fec_to_xarray(self)

    def peak_force(self):
        """Largest saved `force` (N)."""
        return jnp.max(self.force, axis=-1)

    def time_to_fraction(self, fraction=0.5):
        """First time (s) the force reaches `fraction` of its peak, linearly interpolated
        between save times (differentiable through the interpolation). For one
        trajectory; map over a batch with `jax.vmap`."""
        F, ts = self.force, self.ts
        target = fraction * jnp.max(F)
        i = jnp.clip(jnp.argmax(F >= target), 1, F.shape[-1] - 1)
        w = (target - F[i - 1]) / (F[i] - F[i - 1])
        return ts[i - 1] + w * (ts[i] - ts[i - 1])


def _fec_core(muscle, table, x_o, eta_t, u_fn, ts, t1, jump_ts, *, solver, rtol, atol,
              max_steps, throw, adjoint=None, y0=None, t0=0.0):
    y0 = jnp.zeros(3) if y0 is None else y0
    ys, num_steps, result = integrate(
        fec_vector_field, y0, t1, ts, (muscle, table, x_o, eta_t, u_fn),
        solver=solver, rtol=rtol, atol=atol, max_steps=max_steps, dt0=1e-4,
        throw=throw, jump_ts=jump_ts, adjoint=adjoint, t0=t0,
    )
    eps, n_e, n_a = ys[:, 0], ys[:, 1], ys[:, 2]
    v = jax.vmap(lambda a, e: muscle_velocity(muscle, table, x_o, eta_t, a, e))(n_a, eps)
    F_kt = elastic_force(table, eps)
    return FECResult(
        ts=ts, force=F_kt - eta_t * v, elastic_force=F_kt,
        muscle_length=muscle.l_o - x_o * eps, muscle_velocity=v, n_e=n_e, n_a=n_a,
        tendon_elongation=x_o * eps, num_steps=num_steps, result=result,
    )




@checked_jit
def _multiscale_table_jit(tendon, n, adjoint, *, throw):
    return force_table(tendon, EPS_TABLE_MAX, n, adjoint=adjoint, throw=throw)


def tendon_table(tendon, tendon_model: str = "multiscale", *, n: int = N_TABLE,
                 adjoint="reverse", throw: bool = True) -> TendonTable:
    """The tendon force table of the FEC for `tendon_model` (`"multiscale"` or `"linear"`).

    A `tendax.tendon.TendonTable` on `[0, EPS_TABLE_MAX]` with `n` nodes: the multiscale
    law [M12 §2, eqs. 1-3, 10] from `tendax.tendon.force_table`, or the linear bound
    [M12, eq. 11] from `tendax.tendon.linear_force_table` (exact with any `n`; built
    with the same `n` so that both models share one compiled FEC solve). In
    compression it is the matrix-only branch; the FEC reaches `eps_t < 0` only by a
    rounding-sized overshoot after relaxation. Differentiable with respect to the
    tendon parameters; `adjoint` (as for `tendax.tendon.stress_strain`: `"reverse"`,
    `"forward"` or a diffrax adjoint) is that of the strain ODE of the multiscale law;
    `throw=False` gives a NaN table instead of raising when that solve fails.

    **Raises:** `ValueError` for an unknown `tendon_model`; `SolverError` when the
    multiscale table's solve fails (with `throw=True`).
    """
    check_choice("tendon_model", tendon_model, TENDON_MODELS)
    if tendon_model == "linear":
        return linear_force_table(tendon, EPS_TABLE_MAX, n)
    # n fixes array shapes: an int, static under filter_jit like the adjoint.
    return _multiscale_table_jit(floats_as_arrays(tendon), int(n), adjoint, throw=throw)


def elastic_force(table: TendonTable, eps):
    """`F_kt = A_t sigma_t(eps_t)` (N) from a `TendonTable` [M12, eq. 10].

    At the strain itself rather than `table.force(x)`, which would recompute it
    from `x = x_o (1 + eps_t)` with a rounding error.
    """
    return table.A_t * table.stress(eps)


def _as_command(u):
    if u is None:
        return tetanus()
    if isinstance(u, Samples) and u.n_records is not None:
        raise ValueError("u: Samples of several records (one per muscle) are for "
                         "tendax.mtu.simulate_contraction; the fixed-end contraction takes one "
                         "command (1-D values), shared by a batch.")
    if isinstance(u, Command) or callable(u):
        return u
    if isinstance(u, tuple) and len(u) == 2:
        return Samples(*u)
    raise ValueError(
        "u must be None (the tetanus h(t) - h(t - 0.5)), a tendax.muscle command "
        f"(tetanus, twitch, Ramp, Samples), a callable t -> u or (times, values); got {u!r}."
    )


def solve(
    params: MTUParams,
    ts,
    t1,
    *,
    tendon_model: str = "multiscale",
    u=None,
    solver=None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 100_000,
    throw: bool = False,
    adjoint=None,
    table_throw: bool = True,
    y0=None,
    t0=0.0,
) -> FECResult:
    """The core solve of one fixed-end contraction [M12 §3.3, eqs. 19-22].

    The one solve of the MTU that `fixed_end_contraction`, the calibration residuals
    (`tendax.calibrate.MTUResiduals`), the CLI and the benchmarks call: builds the
    tendon table, then integrates `(eps_t, n_e, n_a)` from rest through
    `tendax.solvers.integrate`. Pure and jittable; no input checks (those are
    `fixed_end_contraction`'s) and no batching (`jax.vmap` it, or use
    `fixed_end_contraction`).

    **Arguments:**

    - `params`: an unbatched `MTUParams` (its float fields as arrays).
    - `ts`: save times (s) in `[0, t1]`; `t1`: final time (s).
    - `tendon_model`, `u`, `solver`, `rtol`, `atol`, `max_steps`, `adjoint`: as
      `fixed_end_contraction`.
    - `throw`: raise inside jit (diffrax's runtime error) when the solve fails.
    - `table_throw`: let a failed tendon-table solve raise (False: NaN table).
    - `y0`, `t0`: start from the state `(eps_t, n_e, n_a)` `y0` at time `t0` instead of
      rest at 0 (a segment of a multiple-shooting fit, `tendax.calibrate.fit_mtu`).

    **Returns:** an `FECResult`.
    """
    muscle, tendon = params.muscle, params.tendon
    u_fn = _as_command(u)
    jump_ts = u_fn.jump_ts() if isinstance(u_fn, Command) else None
    table = tendon_table(tendon, tendon_model,
                         adjoint="reverse" if adjoint is None else adjoint, throw=table_throw)
    return _fec_core(
        muscle, table, jnp.asarray(tendon.x_o, float), jnp.asarray(tendon.eta_t, float),
        u_fn, ts, t1, jump_ts, solver=make_solver(solver, preset=SOLVER_PRESET),
        rtol=rtol, atol=atol, max_steps=max_steps, throw=throw, adjoint=adjoint,
        y0=y0, t0=t0,
    )


def _solve_batch(params, ts, t1, u, **settings):
    return map_over_batch(lambda q: solve(q, ts, t1, u=u, **settings), params)


# filter_jit: the solver, the adjoint and a plain-callable command are arguments like
# the rest; what is not an array (tolerances, max_steps, throw, names) is static.
_solve_batch_jit = checked_jit(_solve_batch)


def check_dampers(eta_m, eta_t):
    """`ValueError` unless `eta_m + eta_t > 0` (N s/m), when both are concrete: the
    dampers make the [M12] velocity equation strictly increasing even at zero activation."""
    if is_concrete(eta_m) and is_concrete(eta_t):
        check_positive("eta_m + eta_t", np.asarray(eta_m) + np.asarray(eta_t), unit="N s/m")


def check_save_times(t1, ts, n: int):
    """`(t1, ts)`: `t1 > 0` (s) and the save times `ts` in `[0, t1]` (default `n`
    equispaced points) as a float array; `ValueError` otherwise.

    A traced `t1` comes back guarded: the solve must use the returned one, so that
    its check runs before diffrax's own checks of the save times against it."""
    t1 = check_positive("t1", t1, unit="s")
    if ts is None:
        ts = jnp.linspace(0.0, t1, n)
    ts = jnp.asarray(ts, dtype=float)
    check_ts(ts, t1)
    return t1, ts


def all_concrete(*trees) -> bool:
    """Whether every leaf of every input is concrete (then the solve runs eagerly and its
    failure is raised after it; a traced input alone, e.g. the caller's jit, makes the
    result traced)."""
    return all(is_concrete(x) for x in jax.tree_util.tree_leaves(trees))


@host_checked
def fixed_end_contraction(
    muscle: MuscleParams,
    tendon: TendonParams,
    *,
    t1=1.0,
    ts=None,
    tendon_model: str = "multiscale",
    u=None,
    solver=None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 100_000,
    throw: bool = True,
    adjoint=None,
) -> FECResult:
    """Fixed-end contraction of the muscle-tendon unit [M12 §3.3, eqs. 19-22].

    Starts from rest (`l = l_o`, `n_e = n_a = 0`), holds `l + x = l_o + x_o`, and
    integrates `(eps_t, n_e, n_a)` with an adaptive implicit diffrax solver; `l'`
    solves [M12, eq. 22] inside the vector field. The jumps of a `Command` go to
    the step-size controller. Jittable and differentiable (implicit-function
    theorem for `l'`). Batched fields of `muscle` and `tendon` (one common batch
    shape `S`, scalars shared) are mapped over: every array of the result gains `S`
    in front (see CONTRIBUTING.md, "Call flow").

    **Arguments:**

    - `muscle`: a `MuscleParams`.
    - `tendon`: a `tendax.TendonParams` (uses `x_o`, `A_t`, `eta_t`, and the
      multiscale fields or eq. 11's `V_f, E_hat, E_m`).
    - `t1`: final time (s), > 0.
    - `ts`: save times (s) in `[0, t1]`; default 1001 equispaced points.
    - `tendon_model`: `"multiscale"` (the tabulated law of [M12 §2]) or `"linear"`
      (`k_t^lin`, [M12, eq. 11]).
    - `u`: neural command: None (tetanus `h(t) - h(t - 0.5)`), a `Command`
      (`tetanus`, `twitch`, `Ramp`, `Samples`), `(times, values)` samples, or a
      callable `t -> u` (no jump times then).
    - `solver`: None (`DEFAULT_SOLVER`, Kvaerno5 with full Newton stages), a method
      name (`"kvaerno3"`, `"trbdf2"`, ..., with the same Newton stages: the
      `"newton"` preset) or a diffrax implicit solver; `rtol`, `atol` (on
      `(eps_t, n_e, n_a)`), `max_steps`, `throw`: as `tendax.string.simulate`.
    - `adjoint`: a diffrax adjoint; None = `RecursiveCheckpointAdjoint` (reverse
      mode, `jax.grad`); pass `diffrax.ForwardMode()` for `jax.jvp`/`jacfwd`.

    **Returns:** an `FECResult` (`ts`, `force`, `muscle_length`, `muscle_velocity`,
    `n_e`, `n_a`, `tendon_elongation`, ...), each with the batch shape in front.

    **Raises:** `TypeError` when `muscle` is not a `MuscleParams` or `tendon` not a
    `TendonParams` (e.g. swapped); `ValueError` for `t1 <= 0`, bad `ts`, bad muscle
    or tendon parameters (non-positive `F_max`, lengths, time constants,
    `v_m >= 0`, `eta_m + eta_t <= 0`), an unknown tendon model or solver,
    `rtol`/`atol` not finite and > 0, `max_steps` not a positive integer;
    `SolverError` on failure.
    """
    require(muscle, MuscleParams, "muscle")
    require(tendon, TendonParams, "tendon")
    check_choice("tendon_model", tendon_model, TENDON_MODELS)
    muscle = muscle.check()
    tendon = tendon.check()
    check_dampers(muscle.eta_m, tendon.eta_t)
    t1, ts = check_save_times(t1, ts, 1001)
    u_fn = floats_as_arrays(_as_command(u))
    solver = make_solver(solver, preset=SOLVER_PRESET)
    params = as_arrays(MTUParams(muscle, tendon))
    eager = all_concrete(params, t1, ts, u_fn, solver, adjoint)
    rtol_, atol_ = tolerance_arrays(rtol, atol)  # traced: a new tolerance, same program
    res = _solve_batch_jit(
        params, ts, jnp.asarray(t1, float), u_fn, tendon_model=tendon_model, solver=solver,
        rtol=rtol_, atol=atol_, max_steps=max_steps, throw=throw and not eager,
        adjoint=adjoint,
    )
    if throw and eager:
        raise_if_failed(res.result, what="tendax.mtu.fixed_end_contraction",
                        max_steps=max_steps)
    warn_if_implausible(
        "tendax.mtu.fixed_end_contraction", force=res.force, F_max=params.muscle.F_max,
        tendon_elongation=res.tendon_elongation, rest_length=params.tendon.x_o,
        hint="the muscle's F_max and the tendon's rest length x_o, area A_t and law "
             "parameters, and their units")
    return res
