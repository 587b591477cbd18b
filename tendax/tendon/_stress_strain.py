"""The multiscale collagen-fiber tendon law [M12 §2] (`docs/tendon.md`).

The tendon is a 1-D Kelvin--Voigt element: an elastic spring of stiffness
`k_t(x) = E_t A_t / x_o` [M12, eq. 1] beside a dashpot `eta_t`. The tissue modulus
is the mixture `E_t = V_f E_f + (1 - V_f) E_m`, with `E_f` the apparent modulus of
a crimped collagen fiber [M12, eq. 3] (`tendax.tendon.apparent_modulus`). Under chord strain the
crimp flattens; the strain-controlled geometry update of docs/tendon.md
(reconstruction of [M12 §3.4]) is the ODE in strain, with
`lambda = (L_c / (pi r_f))^2` and `L_c = L_o (1 + eps)`,

    d sigma_f / d eps = E_f
    d ln H    / d eps = -(E_f / E_c) lambda          (dH/H = -d sigma_f (L_c/2pi)^2 (4/r_f^2)/E_c)
    d eps_c   / d eps = (E_f / E_c) <cos a>          (mean axial material strain)

from `sigma_f = 0`, `H = r_a L_o`, `eps_c = 0`. `ln H` rather than `H` makes the
straight-fiber limit non-stiff (`H` decays exponentially once bending no longer
dominates); `eps_c` feeds the collagen law `E_c(eps_c)`
(`tendax.tendon.ConstantCollagen`, `WormLikeChainCollagen`).

Compression (`eps_t < 0`): crimped fibers buckle and carry no compressive load, so
the matrix alone responds, `sigma_t = (1 - V_f) E_m eps_t`, `sigma_f = E_f = 0` and
the crimp stays at its rest amplitude. The stiffness jumps at `eps_t = 0`; the force
is continuous.
"""

from __future__ import annotations

import math
import warnings

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

from .._internal import _xarray
from .._internal._batching import as_arrays, batch_shape, map_over_batch, require
from .._internal._errors import checked_jit, host_checked, raise_if_failed
from .._internal._params import UnitWarning
from .._internal._validate import (
    check_choice,
    check_finite,
    check_positive,
    is_concrete,
    tolerance_arrays,
)
from ..solvers import integrate, make_solver
from ._fiber import compliance_factor, crimp_averages
from ._params import TendonParams

METHODS = ("ode", "increment")
_FLOOR_RA = 1e-12  # a straight fiber: ln H must stay finite


class StressStrain(eqx.Module):
    """The tendon law at the requested strains (same shape as `eps`)."""

    eps: Array
    """Tissue strain `eps_t = (x - x_o)/x_o` (-), as requested."""
    sigma_t: Array
    """Tissue stress `V_f sigma_f + (1 - V_f) E_m eps_t` (Pa) [M12, eq. 10]."""
    sigma_f: Array
    """Apparent fiber stress (Pa), 0 in compression."""
    E_f: Array
    """Apparent fiber modulus [M12, eq. 3] (Pa), 0 in compression."""
    E_t: Array
    """Tangent tissue modulus `d sigma_t / d eps_t` (Pa) (mixture rule)."""
    crimp_amplitude: Array
    """Crimp amplitude `H` (m); `H_o` in compression."""
    collagen_strain: Array
    """Mean axial material strain of the collagen `eps_c` (-)."""
    num_steps: Array
    """ODE steps (or increments) taken."""
    result: diffrax.RESULTS | None = None
    """diffrax result code of the strain ODE, one per batch member (success for method
    `"increment"`): with `throw=False`, why the stresses it did not reach are NaN
    (compare with `diffrax.RESULTS.successful`)."""

    def to_xarray(self):  # an xarray.Dataset: tendax/_internal/_xarray.py
        return _xarray.stress_strain_to_xarray(self)


def linear_modulus(params: TendonParams):
    """Linear (upper-bound, straight-fiber) tendon modulus [M12, eq. 11] (Pa).

        E_lin = V_f Ê + (1 - V_f) E_m

    The one place the linear law is written: `linear_stiffness`, `linear_force_table`
    and the grid's linear tendon use it.
    """
    p = params
    return p.V_f * p.E_hat + (1 - p.V_f) * p.E_m


def linear_stiffness(params: TendonParams):
    """Linear (upper-bound) tendon stiffness [M12, eq. 11] (N/m).

        k_t^lin = (A_t / x_o) [ V_f Ê + (1 - V_f) E_m ]

    21.84 N/mm for the cat soleus of [M12, Table 1].
    """
    return params.A_t / params.x_o * linear_modulus(params)


def fiber_state(eps, y, p: TendonParams):
    """Geometry and moduli at chord strain `eps` and state `y = (sigma_f/Ê, ln(H/L_o),
    eps_c)`: returns `(E_f, E_c, <cos a>, H)`."""
    L_c = p.L_o * (1 + eps)
    H = p.L_o * jnp.exp(y[1])
    E_c = p.collagen.modulus(y[2], p.E_hat)
    av = crimp_averages(H, L_c)
    E_f = E_c * av.mean_cos / compliance_factor(av, p.r_f)
    return E_f, E_c, av.mean_cos, H


def strain_rates(eps, y, p: TendonParams):
    """`dy/d eps` of the geometry update (module docstring; docs/tendon.md#geometry-update)."""
    E_f, E_c, mean_cos, _ = fiber_state(eps, y, p)
    ratio = E_f / E_c
    lam = (p.L_o * (1 + eps) / (math.pi * p.r_f)) ** 2
    return jnp.stack([E_f / p.E_hat, -ratio * lam, ratio * mean_cos])


def initial_state(p: TendonParams):
    """`y(0) = (0, ln r_a, 0)` (a floor keeps a straight fiber's `ln H` finite)."""
    log_ra = jnp.log(jnp.maximum(jnp.asarray(p.r_a, dtype=float), _FLOOR_RA))
    return jnp.stack([jnp.zeros_like(log_ra), log_ra, jnp.zeros_like(log_ra)])


def _adjoint(adjoint):
    """A diffrax adjoint from `"reverse"`, `"forward"`, None or a diffrax adjoint."""
    if adjoint is None or isinstance(adjoint, diffrax.AbstractAdjoint):
        return adjoint
    check_choice("adjoint", adjoint, ("reverse", "forward"))
    return diffrax.ForwardMode() if adjoint == "forward" else diffrax.RecursiveCheckpointAdjoint()


#: The strain ODE is not stiff in `ln H` (module docstring), so it takes the explicit
#: Tsit5 by name (the `"nonstiff"` preset accepts it).
_SOLVER = make_solver("tsit5", preset="nonstiff")


def _solve(vf, y0, t1, ts, args, *, rtol, atol, max_steps, adjoint, throw=False):
    """Adaptive explicit solve (Tsit5) of the strain ODE through `solvers.integrate`."""
    # diffrax's I controller (pcoeff 0, icoeff 1) and its automatic first step: the
    # settings this explicit solve was tuned with (the PI default suits the stiff ones).
    return integrate(
        vf, y0, t1, ts, args, solver=_SOLVER, rtol=rtol, atol=atol, max_steps=max_steps,
        dt0=None, pcoeff=0, icoeff=1, throw=throw, adjoint=_adjoint(adjoint),
    )


def _observables(eps, y, p: TendonParams, num_steps):
    """Stress, moduli and geometry at sorted, clipped strains; compression branch."""
    E_f, _, _, H = jax.vmap(fiber_state, in_axes=(0, 0, None))(jnp.maximum(eps, 0.0), y, p)
    tension = eps >= 0
    sigma_f = jnp.where(tension, y[:, 0] * p.E_hat, 0.0)
    E_f = jnp.where(tension, E_f, 0.0)
    matrix = (1 - p.V_f) * p.E_m
    return StressStrain(
        eps=eps, sigma_t=p.V_f * sigma_f + matrix * eps, sigma_f=sigma_f, E_f=E_f,
        E_t=p.V_f * E_f + matrix, crimp_amplitude=jnp.where(tension, H, p.crimp_amplitude_o),
        collagen_strain=jnp.where(tension, y[:, 2], 0.0),
        num_steps=num_steps * jnp.ones_like(eps, dtype=int),
    )


def _increments(p: TendonParams, eps_sorted, d_eps, n_steps):
    """The paper's fixed-increment scheme [M12 §3.4]: forward Euler steps of `d_eps`,
    `H <- H (1 + d_eps d ln H / d eps)`, then linear interpolation to `eps`."""

    def step(y, i):
        e = i * d_eps
        r = strain_rates(e, y, p)
        h_factor = jnp.maximum(1 + d_eps * r[1], 1e-300)
        y_new = jnp.stack([y[0] + d_eps * r[0], y[1] + jnp.log(h_factor), y[2] + d_eps * r[2]])
        return y_new, y_new

    y0 = initial_state(p)
    _, ys = jax.lax.scan(step, y0, jnp.arange(n_steps, dtype=float))
    grid = d_eps * jnp.arange(n_steps + 1, dtype=float)
    ys = jnp.concatenate([y0[None], ys])
    return jax.vmap(lambda col: jnp.interp(eps_sorted, grid, col), in_axes=1, out_axes=1)(ys)


# filter_jit: `method`, the tolerances, `max_steps`, `n_steps` are static (not arrays);
# `d_eps` comes in as an array, so a new increment reuses the compiled solve.
@checked_jit
def _stress_strain_sorted(p, eps_sorted, *, method, rtol, atol, max_steps, d_eps, n_steps,
                          adjoint, throw=False):
    ts = jnp.maximum(eps_sorted, 0.0)
    if method == "ode":
        t1 = jnp.maximum(ts[-1], 1e-12)
        ys, num_steps, result = _solve(
            lambda e, y, args: strain_rates(e, y, args), initial_state(p), t1, ts, p,
            rtol=rtol, atol=atol, max_steps=max_steps, adjoint=adjoint, throw=throw,
        )
    else:
        ys = _increments(p, ts, d_eps, n_steps)
        num_steps, result = jnp.asarray(n_steps), diffrax.RESULTS.successful
    return _observables(eps_sorted, ys, p, num_steps), result


def _prepare(params, values, what):
    require(params, TendonParams, "params")
    params = params.check()
    values = check_finite(what, values)
    values = jnp.asarray(values, dtype=float)
    if values.size == 0:
        raise ValueError(f"{what} must contain at least one value, got an empty array.")
    if what == "eps":
        values = check_strain(values)
    return as_arrays(params), values


def check_strain(eps, name: str = "eps"):
    """Check tissue strains: `eps > -1` (a length stays positive), a warning above 1.

    Strains are fractions (0.05 is 5 %); `eps >= 1` is read as a doubled length,
    which usually means percent were passed. Traced strains get an `eqx.error_if`.

    **Raises:** `ValueError` for `eps <= -1`.
    """
    if not is_concrete(eps):
        return eqx.error_if(eps, jnp.any(eps <= -1),
                            f"{name} must be > -1 (a strain of -100 % is zero length). "
                            "Strains are fractions: 0.05 is 5 %.")
    e = np.asarray(eps)
    if np.any(e <= -1):
        raise ValueError(
            f"{name} must be > -1 (a strain of -100 % is zero length); got min "
            f"{float(e.min())!r}. Strains are fractions: 0.05 is 5 %."
        )
    if np.any(np.abs(e) >= 1):
        warnings.warn(
            f"{name} has |strain| >= 1 (max {float(np.abs(e).max())!r}): strains are "
            "fractions (0.05 is 5 %), not percent; tendons fail below ~0.2.",
            UnitWarning, stacklevel=4,
        )
    return eps


@host_checked
def stress_strain(
    params: TendonParams,
    eps: ArrayLike,
    *,
    method: str = "ode",
    d_eps: float = 1e-4,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 16_384,
    adjoint="reverse",
    throw: bool = True,
) -> StressStrain:
    """Tissue stress--strain law of the multiscale tendon [M12 §2, eqs. 1--3, 10].

    The geometry-update ODE (module docstring) is integrated **once** from 0 to
    `max(eps)` with diffrax (Tsit5, PID controller), saving at the requested
    strains. `eps` may have any shape and order: it is flattened and sorted, and
    the results are put back in the caller's order. Negative strains use the
    compression branch (matrix only). Jittable, vmappable, and differentiable with
    respect to every field of `params` (and `eps`); a batched `params` (array
    fields) is mapped over and adds its batch shape in front.

    **Arguments:**

    - `params`: a `TendonParams`.
    - `eps`: tissue strains `eps_t` (-).
    - `method`: `"ode"` (adaptive, default) or `"increment"`, the paper's
      fixed-increment scheme with steps `d_eps` (first order in `d_eps`).
    - `rtol`, `atol`: tolerances on `(sigma_f/Ê, ln(H/L_o), eps_c)`.
    - `max_steps`: step budget of the ODE solve.
    - `adjoint`: `"reverse"` or None (`diffrax.RecursiveCheckpointAdjoint`, for
      `jax.grad`), `"forward"` (`diffrax.ForwardMode()`, for `jax.jvp`/`jacfwd`), or
      any diffrax adjoint.
    - `throw`: raise `SolverError` if the solve fails (diffrax's runtime error under
      the caller's `jax.jit`); otherwise the stresses it did not reach are NaN.

    **Returns:** a `StressStrain` with arrays of the shape of `eps`.

    **Raises:** `ValueError` for `V_f` outside [0, 1]; a non-positive length
    (`L_o`, `x_o`), radius `r_f`, modulus (`E_hat`, `E_m`) or area `A_t`; negative
    `r_a` or `eta_t`; a NaN anywhere (parameters or `eps`); an unknown method or
    adjoint; `rtol`/`atol` not finite and > 0 or `max_steps` not a positive integer
    (method `"ode"`).
    `SolverError` when the ODE runs out of steps.
    """
    check_choice("method", method, METHODS)
    p, e = _prepare(params, eps, "eps")
    shape = e.shape
    flat = e.reshape(-1)
    if flat.size == 0:
        raise ValueError("eps must contain at least one strain.")
    n_steps = 0
    if method == "increment":
        if not is_concrete(flat):
            raise ValueError("method='increment' needs concrete strains (its step count).")
        if not (isinstance(d_eps, int | float) and np.isfinite(d_eps) and d_eps > 0):
            raise ValueError(
                f"d_eps (the strain increment of method='increment') must be a finite "
                f"number > 0, got {d_eps!r}; e.g. 1e-4."
            )
        n_steps = max(int(np.ceil(float(np.max(flat)) / d_eps)), 1)
    order = jnp.argsort(flat)
    inverse = jnp.argsort(order)
    # Eagerly our readable error after the solve; under the caller's jit (a traced
    # parameter or strain) diffrax's runtime error, since the result cannot be read.
    eager = all(is_concrete(x) for x in jax.tree.leaves((p, flat)))
    rtol, atol = tolerance_arrays(rtol, atol)  # traced: a new tolerance, same program

    def one(q, eps_sorted):
        out, result = _stress_strain_sorted(
            q, eps_sorted, method=method, rtol=rtol, atol=atol, max_steps=max_steps,
            # An array, so a new increment reuses the compiled solve (unused by "ode").
            d_eps=jnp.asarray(d_eps, dtype=float) if method == "increment" else None,
            n_steps=n_steps, adjoint=_adjoint(adjoint), throw=throw and not eager,
        )
        return out, result

    out, result = map_over_batch(one, p, flat[order])
    if throw and eager:
        raise_if_failed(result, what="tendax.tendon.stress_strain", max_steps=max_steps)
    lead = batch_shape(p)
    out = jax.tree.map(lambda v: jnp.take(v, inverse, axis=-1).reshape(lead + shape), out)
    return eqx.tree_at(lambda s: s.result, out, result, is_leaf=lambda x: x is None)


def _at_lengths(params: TendonParams, x: ArrayLike, kwargs, value):
    """`value(q, StressStrain)` at tendon lengths `x`, per parameter set."""
    require(params, TendonParams, "params")
    params = params.check()
    x = check_positive("x (tendon length)", x, unit="m")
    x = jnp.asarray(x, dtype=float)

    def one(q):
        return value(q, stress_strain(q, x / q.x_o - 1, **kwargs))

    return map_over_batch(one, as_arrays(params))


def force(params: TendonParams, x: ArrayLike, **kwargs):
    """Elastic tendon force `F_kt(x) = A_t sigma_t(eps_t)` (N) [M12, eq. 10].

    One ODE solve per call (all `x` at once). Inside another ODE's right-hand side
    use `force_table(params)`, whose `force` is a cheap interpolant.

    **Arguments:** `params`; `x` tendon length (m); `kwargs` as for `stress_strain`.

    **Returns:** `F_kt` (N), shape of `x` (batch shape in front).

    **Raises:** `ValueError` as `stress_strain`, or for a NaN length.
    """
    return _at_lengths(params, x, kwargs, lambda q, ss: ss.sigma_t * q.A_t)


def stiffness(params: TendonParams, x: ArrayLike, **kwargs):
    """Tendon stiffness `k_t(x) = E_t(eps_t) A_t / x_o` (N/m) [M12, eq. 1].

    **Arguments:** `params`; `x` tendon length (m); `kwargs` as for `stress_strain`.

    **Returns:** `k_t` (N/m), shape of `x` (batch shape in front).

    **Raises:** `ValueError` as `stress_strain`, or for a NaN length.
    """
    return _at_lengths(params, x, kwargs, lambda q, ss: ss.E_t * q.A_t / q.x_o)
