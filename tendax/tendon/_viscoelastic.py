"""Kelvin--Voigt response of the tendon to a prescribed force [M12 §2.2, Fig. 3].

Tendon equilibrium without inertia [M12, eqs. 10, 20]:

    F(t) = F_kt(x) + eta_t x'      =>      x' = (F(t) - F_kt(x)) / eta_t

with `F_kt` from `force_table` (the multiscale law of `tendax.tendon.stress_strain`). The
state carries three work integrals so the energy balance comes with the solve:
`W = int F x' dt` (work in), `D = int eta_t x'^2 dt` (dissipated), and
`W_load = int F max(x', 0) dt` (area beneath the loading branch). Over a closed
loop the area inside the loop equals `D`, and the hysteresis of [M12, Fig. 3b] is
`D / W_load`. The equation is stiff (`k_t / eta_t` up to ~1e4 1/s), so it is
mildly stiff only: `k_t^lin t1 / eta_t` is ~1e3 for the physiological 2--6 N s/m,
so the default is the explicit Tsit5 (600 steps for the cat soleus cycle, against
~9000 for Kvaerno5 at the same tolerance); pass an implicit `solver` for
`eta_t << 0.1 N s/m`. With `eta_t = 0` the
tendon follows the elastic curve, `x = F_kt^-1(F(t))`, and the hysteresis is 0.
"""

from __future__ import annotations

import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike

from .._internal._errors import checked_jit, host_checked, raise_if_failed
from .._internal._validate import (
    check_finite,
    check_positive,
    check_ts,
    is_concrete,
    tolerance_arrays,
)
from ..solvers import integrate, make_solver
from ._force import TendonTable, force_stiffness, force_table
from ._stress_strain import TendonParams, as_arrays


def running_force(t: ArrayLike, peak: ArrayLike = 10.0, contact_time: ArrayLike = 0.15):
    """A running-like stance force pulse (N): `peak sin^2(pi t / T_c)` for `t < T_c`.

    One smooth stance phase (zero force and zero rate at touch-down and toe-off),
    after which the tendon is unloaded. Stands in for the simulated-running profile
    of De Zee et al. (2000) used in [M12, Fig. 3], which the paper does not
    tabulate. Defaults: `peak` 10 N (the top of the [M12, Fig. 2] force range, 4.2
    MPa in the cat soleus: the loop crosses toe, heel and linear regions) and
    `contact_time` 0.15 s, a running stance (0.1--0.3 s from galloping cats to
    jogging humans). The Kelvin--Voigt hysteresis depends on `eta_t / T_c` only
    (for a fixed force shape): with 0.15 s, `eta_t` = 2--6 N s/m gives 12--29 %,
    the physiological range [M12, Fig. 3b] reports for that `eta_t` span.
    """
    t = jnp.asarray(t, dtype=float)
    phase = jnp.clip(t / contact_time, 0.0, 1.0)
    return peak * jnp.sin(math.pi * phase) ** 2


class LoadCycle(eqx.Module):
    """Tendon response to a force history, at the save times."""

    ts: Array
    """Save times (s)."""
    force: Array
    """Prescribed total force `F(t)` (N)."""
    elongation: Array
    """`x - x_o` (m)."""
    strain: Array
    """`eps_t = (x - x_o) / x_o` (-)."""
    velocity: Array
    """`x'` (m/s)."""
    elastic_force: Array
    """`F_kt(x)` (N)."""
    work: Array
    """`int_0^t F x' dt` (J)."""
    dissipated: Array
    """`int_0^t eta_t x'^2 dt` (J)."""
    loading_work: Array
    """`int_0^t F max(x', 0) dt` (J), area beneath the loading branch."""
    stored: Array
    """Elastic energy `int_{x_o}^x F_kt dq` (J)."""
    result: diffrax.RESULTS | None = None
    """diffrax result code of the solve (success for an undamped tendon, which has no
    ODE): with `throw=False`, why the values it did not reach are NaN."""

    @property
    def hysteresis(self):
        """Dissipated / loading work at the last save time [M12, Fig. 3b]."""
        return self.dissipated[..., -1] / self.loading_work[..., -1]


def _force_spec(force_fn_or_samples, t1):
    """`(fn, samples)`: a static callable, or `None` and traced `(times, forces)`.

    Samples stay traced arrays so a new force history of the same length reuses the
    compiled solve."""
    if callable(force_fn_or_samples):
        return force_fn_or_samples, None
    if isinstance(force_fn_or_samples, tuple):
        times, values = (jnp.asarray(v, dtype=float) for v in force_fn_or_samples)
    else:
        values = jnp.asarray(force_fn_or_samples, dtype=float)
        if values.ndim != 1 or values.shape[0] < 2:
            raise ValueError("force samples must be a 1-D array of at least 2 values.")
        times = jnp.linspace(0.0, 1.0, values.shape[0]) * t1
    if times.shape != values.shape or times.ndim != 1:
        raise ValueError("force samples: times and forces must be 1-D of equal length.")
    values = check_finite("force samples", values)
    return None, (times, values)


def _applied(fn, samples, t):
    if fn is None:
        return jnp.interp(t, samples[0], samples[1])
    return fn(t)


def _rhs(t, y, args):
    table, eta, fn, samples = args
    f = _applied(fn, samples, t)
    v = (f - table.force(table.x_o + y[0])) / eta
    return jnp.stack([v, f * v, eta * v**2, f * jnp.maximum(v, 0.0)])


# filter_jit: the force function `fn`, the tolerances and `max_steps` are static (not
# arrays); the solver and the adjoint pass as arguments.
@checked_jit
def _viscous(table, eta, t1, ts, samples, *, fn, solver, rtol, atol, max_steps,
             adjoint=None, throw=False):
    eta = eqx.error_if(eta, eta <= 0, "eta_t = 0 under jit/vmap: call load_cycle eagerly.")
    ys, _, result = integrate(
        _rhs, jnp.zeros(4), t1, ts, (table, eta, fn, samples), solver=solver, rtol=rtol,
        atol=atol, max_steps=max_steps, dt0=1e-5 * t1, adjoint=adjoint, throw=throw,
    )
    f = jax.vmap(lambda t: _applied(fn, samples, t))(ts)
    x = table.x_o + ys[:, 0]
    fk = table.force(x)
    return ys, f, fk, (f - fk) / eta, table.strain_energy(x), result


@host_checked
def load_cycle(
    params: TendonParams,
    force_fn_or_samples,
    t1: ArrayLike,
    *,
    ts: ArrayLike,
    table: TendonTable | None = None,
    solver="tsit5",
    rtol: float = 1e-9,
    atol: float = 1e-13,
    max_steps: int = 100_000,
    throw: bool = True,
    adjoint=None,
) -> LoadCycle:
    """Elongation and force of the Kelvin--Voigt tendon under a force history.

    Solves `F(t) = F_kt(x) + eta_t x'` [M12, eqs. 10, 20] from `x(0) = x_o` (module
    docstring). Jittable in `params` (as a closed-over or traced pytree) and
    differentiable with respect to every field; `eta_t` must be > 0 under jit.

    **Arguments:**

    - `params`: a `TendonParams` (not batched; vmap over `load_cycle` for a batch).
    - `force_fn_or_samples`: a jax-traceable `F(t)` (N) such as `running_force`, a
      1-D array of forces at equispaced times on `[0, t1]`, or a tuple
      `(times, forces)`; samples are linearly interpolated.
    - `t1`: end time (s), > 0; `ts`: save times (s) in `[0, t1]`, non-decreasing.
    - `table`: a precomputed `force_table(params)` (default: built here).
    - `solver`: `"tsit5"` (explicit, default: this equation is only mildly stiff, see
      the module docstring), None (Kvaerno5), an implicit solver name (`"kvaerno3"`,
      `"trbdf2"`, ...) or a diffrax solver instance (the `"nonstiff"` preset).
    - `rtol`, `atol` (m and J), `max_steps`, `throw`: solver settings.
    - `adjoint`: a diffrax adjoint; None = `RecursiveCheckpointAdjoint` (reverse
      mode, `jax.grad`); pass `diffrax.ForwardMode()` for `jax.jvp`/`jacfwd`. Also
      used for the tendon table built here.

    **Returns:** a `LoadCycle`.

    **Raises:** `ValueError` for bad parameters, `t1 <= 0`, bad `ts` or samples, an
    unknown solver, `rtol`/`atol` not finite and > 0, `max_steps` not a positive
    integer; `SolverError` if the solve fails.
    """
    params = params.check()
    t1 = check_positive("t1", t1, unit="s")
    ts = check_finite("ts", ts)
    p = as_arrays(params)
    ts = jnp.asarray(ts, dtype=float)
    t1 = jnp.asarray(t1, dtype=float)
    check_ts(ts, t1)
    fn, samples = _force_spec(force_fn_or_samples, t1)
    # The tendon-law solves take the same adjoint (forward mode must reach them too).
    law_kwargs = {} if adjoint is None else {"adjoint": adjoint}
    if table is None:
        table = force_table(p, **law_kwargs)
    if is_concrete(p.eta_t) and float(p.eta_t) == 0.0:
        forces = jax.vmap(lambda t: _applied(fn, samples, t))(ts)
        return _elastic(p, table, forces, ts, law_kwargs)
    solver = make_solver(solver, preset="nonstiff")
    # Eagerly our readable error after the solve; under the caller's jit diffrax's.
    inputs = (table, p.eta_t, t1, ts, samples, solver, adjoint)
    eager = all(is_concrete(x) for x in jax.tree_util.tree_leaves(inputs))
    rtol, atol = tolerance_arrays(rtol, atol)  # traced: a new tolerance, same program
    ys, f, fk, v, stored, result = _viscous(
        table, p.eta_t, t1, ts, samples, fn=fn, solver=solver, rtol=rtol, atol=atol,
        max_steps=max_steps, adjoint=adjoint, throw=throw and not eager,
    )
    if throw and eager:
        raise_if_failed(result, what="tendax.tendon.load_cycle", max_steps=max_steps)
    return LoadCycle(
        ts=ts, force=f, elongation=ys[:, 0], strain=ys[:, 0] / p.x_o, velocity=v,
        elastic_force=fk, work=ys[:, 1], dissipated=ys[:, 2], loading_work=ys[:, 3],
        stored=stored, result=result,
    )


def _elastic(p, table, f, ts, law_kwargs):
    """`eta_t = 0`: `x` on the elastic curve, no dissipation (`f` the forces at `ts`)."""
    _, eps = force_stiffness(p, f, return_strain=True, **law_kwargs)
    x = p.x_o * (1 + eps)
    stored = table.strain_energy(x)
    # Work in equals the stored energy; the loading work is its running maximum
    # while the tendon lengthens (unloading returns it all).
    return LoadCycle(
        ts=ts, force=f, elongation=x - p.x_o, strain=eps,
        velocity=jnp.gradient(x, ts), elastic_force=f, work=stored,
        dissipated=jnp.zeros_like(ts), loading_work=jax.lax.cummax(stored),
        stored=stored, result=diffrax.RESULTS.successful,
    )


def hysteresis(
    params: TendonParams,
    force_fn_or_samples=running_force,
    t1: ArrayLike = 0.35,
    *,
    ts: ArrayLike | None = None,
    **kwargs,
):
    """Hysteresis of the force cycle: loop area / area beneath loading [M12, Fig. 3b].

    `D / W_load` at `t1` (`LoadCycle`): for a closed loop (the tendon back at rest
    by `t1`) the loop area equals the dissipated energy `int eta_t x'^2 dt`.

    **Arguments:** as for `load_cycle`; defaults: `running_force` (0.15 s stance,
    then 0.2 s of unloaded recovery, 40 relaxation times `eta_t / k_t(x_o)`) and
    `ts = (0, t1)`.

    **Returns:** the hysteresis (-), 0 for `eta_t = 0`.
    """
    if ts is None:
        ts = jnp.stack([jnp.zeros_like(jnp.asarray(t1, dtype=float)), t1])
    cycle = load_cycle(params, force_fn_or_samples, t1, ts=ts, **kwargs)
    return jnp.where(cycle.loading_work[-1] > 0, cycle.hysteresis, 0.0)
