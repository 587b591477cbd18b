"""Fibril damage, yield and rupture in the multiscale tendon law (`docs/tendon.md`).

The [M12] law (`tendax.tendon.stress_strain`) homogenises identical crimped fibers: at
tissue strain `eps` every fiber has the same geometry and carries the apparent stress
`sigma_f(eps)`, the solution of the geometry-update ODE, whose third state is the
collagen material strain `eps_c(eps)` (increasing in `eps`: `d eps_c / d eps = (E_f/E_c)
<cos a> > 0`). Fibrils fail, as in the recruitment-plus-failure models of Hurschler,
Loitz-Ramage & Vanderby (1997, J Biomech Eng 119:392), Hamedzadeh, Gasser & Federico
(2018, Eur J Mech A/Solids 72:483) and Gregory, Hazel & Shearer (2021, J Mech Behav
Biomed Mater 122:104665):

- a fibril of failure strain `u` carries `sigma_f(eps)` while its collagen strain has
  never exceeded `u`, and nothing once it has (it is broken; broken ends do not heal);
- `u` is the fibril's own material strain, measured from its stress-free length: it stays
  near 0 while the crimp is pulled out and grows like `eps - eps*_f` once the fibril is
  straight, the "fibril strain after straightening" of the models above, without a sharp
  straightening point;
- the failure strains are spread with a density `p(u)` (`WeibullFailure`,
  `GaussianFailure`; `tendax/tendon/_failure.py`), the fibrils share the tissue strain
  (parallel fibrils, equal strain: Daniels' fibre bundle).

With `eps_max(t) = max_{t' <= t} max(eps(t'), 0)` the largest strain reached so far (the
history state), the fibril integral and the damaged tissue stress are

    sigma_fib(eps; eps_max) = int_0^inf p(u) H(u - eps_c(eps_max)) sigma_f(eps) du
                            = S(eps_c(eps_max)) sigma_f(eps)
    sigma_t = V_f S(eps_c(eps_max)) sigma_f(eps) + (1 - V_f) E_m eps

with `S = 1 - D` the surviving fraction and `D(eps_c(eps_max))` the **damage**, the
fraction of fibrils broken (the crimp is one value in [M12], so the integral over the
crimp distribution of the models above is a single term here). `D` depends on `eps_max`
only: it never decreases, and unloading or reloading below `eps_max` adds none; the
tendon then follows the softer elastic path `V_f S sigma_f(eps) + (1 - V_f) E_m eps`.
On the virgin loading path (`eps = eps_max`) the tangent is

    E_t = V_f [ S E_f - p(eps_c) (d eps_c / d eps) sigma_f ] + (1 - V_f) E_m

which falls to 0 at the peak (ultimate) stress and is negative beyond it, down to the
matrix alone at complete rupture (`D -> 1`). A failure strain `u -> inf` gives `D = 0`
and today's law exactly. The rupture point, where `D` reaches a fraction `f`, is at the
collagen strain `u_f = D^-1(f)` (`quantile`); `rupture_strain` integrates the same ODE
with `eps_c` as the independent variable from 0 to `u_f` (no root solve), so it is
differentiable with respect to every tendon and failure parameter.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

from .._internal._batching import as_arrays, batch_shape, map_over_batch, require
from .._internal._errors import checked_jit, host_checked, raise_if_failed
from .._internal._validate import check_finite, check_ts, is_concrete, tolerance_arrays
from ._failure import AbstractFibrilFailure, require_failure
from ._params import TendonParams
from ._stress_strain import (
    StressStrain,
    _adjoint,
    _solve,
    initial_state,
    strain_rates,
    stress_strain,
)
from ._yield import YieldingFailure, yield_rate


class DamageCurve(eqx.Module):
    """The damaged tendon law on its virgin loading path (`eps_max = eps`)."""

    eps: Array
    """Tissue strain `eps_t` (-), as requested."""
    sigma_t: Array
    """Tissue stress `V_f S sigma_f + (1 - V_f) E_m eps_t` (Pa)."""
    sigma_f: Array
    """Stress of an intact fibril (Pa), the undamaged `StressStrain.sigma_f`."""
    damage: Array
    """Damage `D` (-): the fraction of fibrils broken, `D(eps_c)`."""
    E_t: Array
    """Tangent `d sigma_t / d eps_t` (Pa) along the loading path (negative past the peak)."""
    collagen_strain: Array
    """Collagen material strain `eps_c` (-), the failure variable."""
    result: diffrax.RESULTS | None = None
    """diffrax result code of the strain ODE (see `StressStrain.result`)."""
    yielded: Array | None = None
    """Fraction of fibrils yielded `Y(eps_c)` (-), broken or not (`YieldingFailure`;
    0 for brittle fibrils)."""


class DamageCycle(eqx.Module):
    """The damaged Kelvin--Voigt tendon along a prescribed strain history."""

    ts: Array
    """Times (s)."""
    eps: Array
    """Tissue strain `eps_t(t)` (-)."""
    eps_max: Array
    """History state: the running maximum `max_{t' <= t} max(eps_t(t'), 0)` (-)."""
    damage: Array
    """Damage `D(eps_c(eps_max))` (-), non-decreasing in time."""
    sigma_t: Array
    """Elastic tissue stress `V_f (1 - D) sigma_f(eps_t) + (1 - V_f) E_m eps_t` (Pa)."""
    sigma_eta: Array
    """Kelvin--Voigt viscous stress `eta_t x_o eps_t' / A_t` (Pa) [M12, eq. 20]."""
    stress: Array
    """Total stress `sigma_t + sigma_eta` (Pa)."""
    force: Array
    """Total force `A_t stress` (N)."""
    E_t: Array
    """Modulus of the damaged elastic path `V_f (1 - D) E_f + (1 - V_f) E_m` (Pa): the
    slope of unloading and reloading below `eps_max`."""
    result: diffrax.RESULTS | None = None
    """diffrax result code of the strain ODE (see `StressStrain.result`)."""


class _Tendon(eqx.Module):
    """A tendon and its failure distribution, batched together (`map_over_batch`)."""

    params: TendonParams
    failure: AbstractFibrilFailure


def _prepare(params, failure):
    require(params, TendonParams, "params")
    return _Tendon(as_arrays(params.check()), as_arrays(require_failure(failure)))


def _collagen_strain_rate(eps, ss: StressStrain, p: TendonParams):
    """`d eps_c / d eps = (E_f/E_c) <cos a>` at the points of a `StressStrain` (0 in
    compression, where the fibers are slack)."""
    y = jnp.stack(
        [ss.sigma_f / p.E_hat, jnp.log(ss.crimp_amplitude / p.L_o), ss.collagen_strain], axis=-1
    )
    rates = jax.vmap(strain_rates, in_axes=(0, 0, None))(jnp.maximum(eps, 0.0), y, p)
    return jnp.where(eps >= 0, rates[:, 2], 0.0)


@eqx.filter_jit
def _on_loading_path(p: TendonParams, fail, eps, ss: StressStrain, J=None) -> DamageCurve:
    """The damaged law at strains `eps` of the virgin path, from the undamaged `ss` (and,
    for a `YieldingFailure`, the yield integral `J` (Pa) at the same strains)."""
    eps_c = ss.collagen_strain
    S = fail.surviving(eps_c)
    if isinstance(fail, YieldingFailure):
        carried = fail.carried(ss.sigma_f, J, eps_c)
        E_carried = ss.E_f * fail.tangent_factor(eps_c)
        yielded = jnp.where(eps >= 0, fail.yielded(eps_c), 0.0)
    else:
        carried, E_carried, yielded = ss.sigma_f, ss.E_f, jnp.zeros_like(eps)
    loss = fail.density(eps_c) * _collagen_strain_rate(eps, ss, p) * carried
    matrix = (1 - p.V_f) * p.E_m
    return DamageCurve(
        eps=eps,
        sigma_t=p.V_f * S * carried + matrix * eps,
        sigma_f=ss.sigma_f,
        damage=fail.broken(eps_c),
        E_t=p.V_f * (S * E_carried - loss) + matrix,
        collagen_strain=eps_c,
        result=ss.result,
        yielded=yielded,
    )


def _yield_vector_field(eps, y, args):
    """The strain ODE with the yield integral `J/Ê` as a fourth state (`_yield.py`)."""
    p, fail = args
    r = strain_rates(eps, y[:3], p)
    return jnp.concatenate([r, yield_rate(fail, y[0], y[2], r[2])[None]])


@eqx.filter_jit
def _yield_integral(p: TendonParams, fail, eps, rtol, atol, max_steps, adjoint, throw):
    """`J(eps_c(eps))` (Pa) at strains `eps` (any order; 0 in compression): one solve."""
    order = jnp.argsort(eps)
    ts = jnp.maximum(eps[order], 0.0)
    y0 = jnp.concatenate([initial_state(p), jnp.zeros(1)])
    ys, _, _ = _solve(_yield_vector_field, y0, jnp.maximum(ts[-1], 1e-12), ts, (p, fail),
                      rtol=rtol, atol=atol, max_steps=max_steps, adjoint=adjoint, throw=throw)
    J = jnp.where(eps[order] > 0, ys[:, 3] * p.E_hat, 0.0)
    return jnp.take(J, jnp.argsort(order))


@host_checked
def damage_curve(
    params: TendonParams,
    failure: AbstractFibrilFailure,
    eps: ArrayLike,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 16_384,
    adjoint="reverse",
    throw: bool = True,
) -> DamageCurve:
    """Stress, damage and tangent of the damaged tendon on its loading path.

    Each strain is a point of a monotone ramp (the history maximum is the strain itself):
    `sigma_t = V_f (1 - D) sigma_f + (1 - V_f) E_m eps_t` with `D = D(eps_c(eps_t))`
    (module docstring), up to complete rupture (`D -> 1`, the matrix alone). One
    `stress_strain` solve for all strains; jittable, vmappable and differentiable with
    respect to every field of `params` and `failure` (batched fields of either are mapped
    over and add their common batch shape in front).

    **Arguments:**

    - `params`: a `TendonParams`.
    - `failure`: a fibril failure distribution (`WeibullFailure`, `GaussianFailure`), or
      a `YieldingFailure` (fibrils that yield before they rupture; one more solve, for
      the yield integral).
    - `eps`: tissue strains (-), any shape and order.
    - `rtol`, `atol`, `max_steps`, `adjoint`, `throw`: as for `stress_strain`.

    **Returns:** a `DamageCurve` with arrays of the shape of `eps`.

    **Raises:** `ValueError` as `stress_strain`, or for a bad failure field (a failure
    strain outside (0, 1), e.g. given in percent; a non-positive Weibull shape or
    Gaussian std); `TypeError` for a `failure` that is no distribution.
    """
    tendon = _prepare(params, failure)
    e = jnp.asarray(check_finite("eps", eps), dtype=float)
    shape = e.shape
    kwargs = dict(rtol=rtol, atol=atol, max_steps=max_steps, adjoint=adjoint, throw=throw)

    def one(t: _Tendon, flat):
        ss = stress_strain(t.params, flat, **kwargs)
        J = None
        if isinstance(t.failure, YieldingFailure):
            J = _yield_integral(t.params, t.failure, flat, rtol, atol, max_steps,
                                _adjoint(adjoint), throw)
        return _on_loading_path(t.params, t.failure, flat, ss, J)

    out = map_over_batch(one, tendon, e.reshape(-1))
    lead = batch_shape(tendon)
    return jax.tree.map(lambda v: v.reshape(lead + shape) if v.ndim > len(lead) else v, out)


def _refuse_yield(failure, what):
    if isinstance(failure, YieldingFailure):
        raise ValueError(
            f"{what} takes brittle fibrils only (WeibullFailure, GaussianFailure): a "
            "YieldingFailure's yielded fibrils unload along paths the [M12] law does not "
            "carry; use damage_curve for its loading path, or pass its .rupture."
        )


def _strain_history(strain, ts):
    """`(eps, rate)` at `ts`: a callable `eps(t)` (exact rate, `jax.jvp`) or samples at
    `ts` (rate by second-order differences, `jnp.gradient`)."""
    if callable(strain):

        def at(t):
            return jax.jvp(lambda s: jnp.asarray(strain(s), dtype=float), (t,), (jnp.ones(()),))

        return jax.vmap(at)(ts)
    e = jnp.asarray(check_finite("strain samples", strain), dtype=float)
    if e.shape != ts.shape:
        raise ValueError(
            f"strain samples must have the shape of ts {ts.shape}, got {e.shape}; or pass a "
            "function eps(t)."
        )
    rate = jnp.gradient(e, ts) if ts.shape[0] > 1 else jnp.zeros_like(e)
    return e, rate


@eqx.filter_jit
def _along_history(p: TendonParams, fail, ts, eps, eps_max, rate, ss: StressStrain):
    """The damaged Kelvin--Voigt stress along a history, from the undamaged `ss` at the
    strains and then at the running maxima (`ss` of length `2 n`)."""
    n = eps.shape[0]
    eps_c_max = ss.collagen_strain[n:]
    S = fail.surviving(eps_c_max)
    matrix = (1 - p.V_f) * p.E_m
    sigma_t = p.V_f * S * ss.sigma_f[:n] + matrix * eps
    sigma_eta = p.eta_t * p.x_o * rate / p.A_t
    return DamageCycle(
        ts=ts,
        eps=eps,
        eps_max=eps_max,
        damage=fail.broken(eps_c_max),
        sigma_t=sigma_t,
        sigma_eta=sigma_eta,
        stress=sigma_t + sigma_eta,
        force=p.A_t * (sigma_t + sigma_eta),
        E_t=p.V_f * S * ss.E_f[:n] + matrix,
        result=ss.result,
    )


@host_checked
def damage_cycle(
    params: TendonParams,
    failure: AbstractFibrilFailure,
    strain,
    ts: ArrayLike,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 16_384,
    adjoint="reverse",
    throw: bool = True,
) -> DamageCycle:
    """The damaged Kelvin--Voigt tendon under a prescribed strain history.

    The history state is the running maximum `eps_max(t_i) = max_{j <= i} max(eps_j, 0)`
    over the samples (exact for a path monotone between them: put the turning points
    in `ts`); the damage `D(eps_c(eps_max))` follows it and never decreases, and the
    stress is `V_f (1 - D) sigma_f(eps) + (1 - V_f) E_m eps + eta_t x_o eps' / A_t`
    (module docstring; [M12, eq. 20] for the dashpot). A load--unload--reload path
    shows the damaged tendon's softer reloading branch. One `stress_strain` solve for
    all strains and maxima; jittable and differentiable as `damage_curve`.

    **Arguments:**

    - `params`: a `TendonParams` (`eta_t = 0` for the elastic response).
    - `failure`: a fibril failure distribution.
    - `strain`: a jax-traceable `eps_t(t)` (its rate exact, by `jax.jvp`) or a 1-D array
      of strains at `ts` (rate by second-order differences).
    - `ts`: times (s), 1-D, strictly increasing.
    - `rtol`, `atol`, `max_steps`, `adjoint`, `throw`: as for `stress_strain`.

    **Returns:** a `DamageCycle` at `ts`.

    **Raises:** `ValueError` as `damage_curve`, for `ts` not 1-D and strictly
    increasing, for samples not of the shape of `ts`, or for a `YieldingFailure` (the
    unloading path of yielded fibrils is not modelled).
    """
    tendon = _prepare(params, failure)
    _refuse_yield(tendon.failure, "damage_cycle")
    check_ts(ts, strict=True)
    ts = jnp.asarray(check_finite("ts", ts), dtype=float)
    eps, rate = _strain_history(strain, ts)
    kwargs = dict(rtol=rtol, atol=atol, max_steps=max_steps, adjoint=adjoint, throw=throw)

    def one(t: _Tendon, eps, rate):
        eps_max = jax.lax.cummax(jnp.maximum(eps, 0.0))  # the monotone history state
        ss = stress_strain(t.params, jnp.concatenate([eps, eps_max]), **kwargs)
        return _along_history(t.params, t.failure, ts, eps, eps_max, rate, ss)

    return map_over_batch(one, tendon, eps, rate)


def _collagen_rates(u, z, p: TendonParams):
    """`dz/du` with the collagen strain `u = eps_c` as the independent variable,
    `z = (eps, sigma_f/Ê, ln(H/L_o))`: the strain ODE divided by `d eps_c / d eps`."""
    r = strain_rates(z[0], jnp.stack([z[1], z[2], u]), p)
    return jnp.stack([jnp.ones_like(u), r[0], r[1]]) / r[2]


# filter_jit: the tolerances and `max_steps` are static; `fraction` is traced.
@checked_jit
def _rupture_point(t: _Tendon, fraction, *, rtol, atol, max_steps, adjoint, throw=False):
    fraction = eqx.error_if(
        fraction,
        (fraction <= 0) | (fraction >= 1),
        "fraction (of fibrils broken) must lie in (0, 1).",
    )
    eps, force, _, result = rupture_solve(t.params, t.failure, fraction, rtol=rtol, atol=atol,
                                          max_steps=max_steps, adjoint=adjoint, throw=throw)
    return eps, force, result


def rupture_solve(p, fail, fraction, *, rtol, atol, max_steps, adjoint="reverse", throw=False):
    """The one rupture solve (unchecked, unbatched; `rupture_strain`, `rupture_force` and
    `tendax.grid.rupture_model` call it): the strain ODE with the collagen strain `eps_c`
    as the independent variable, from 0 to `D^-1(fraction)`.

    **Returns:** `(strain (-), elastic force (N), solver steps, diffrax result)`.
    """
    u1 = fail.quantile(fraction)
    y0 = initial_state(p)
    z0 = jnp.stack([jnp.zeros_like(y0[0]), y0[0], y0[1]])
    yielding = isinstance(fail, YieldingFailure)
    if yielding:  # the yield integral J/Ê as a fourth state (brittle: the 3-state solve)
        z0 = jnp.concatenate([z0, jnp.zeros(1)])

    def rates(u, z, args):
        q, f = args
        dz = _collagen_rates(u, z[:3], q)
        if not yielding:
            return dz
        return jnp.concatenate([dz, yield_rate(f, z[1], u, jnp.ones_like(u))[None]])

    zs, steps, result = _solve(
        rates,
        z0,
        u1,
        u1[None],
        (p, fail),
        rtol=rtol,
        atol=atol,
        max_steps=max_steps,
        adjoint=adjoint,
        throw=throw,
    )
    eps, sigma_f = zs[0, 0], zs[0, 1] * p.E_hat
    if yielding:
        sigma_f = fail.carried(sigma_f, zs[0, 3] * p.E_hat, u1)
    stress = p.V_f * (1 - fraction) * sigma_f + (1 - p.V_f) * p.E_m * eps
    return eps, p.A_t * stress, steps, result


def _rupture(params, failure, fraction, rtol, atol, max_steps, adjoint, throw, what):
    tendon = _prepare(params, failure)
    f = jnp.asarray(check_finite("fraction", fraction), dtype=float)
    if is_concrete(f) and np.any((np.asarray(f) <= 0) | (np.asarray(f) >= 1)):
        raise ValueError(
            f"fraction (of fibrils broken) must lie in (0, 1), got {np.asarray(f).tolist()!r}; "
            "e.g. 0.5 for half the fibrils (a fraction, not percent)."
        )
    eager = all(is_concrete(x) for x in jax.tree.leaves((tendon, f)))
    rtol_a, atol_a = tolerance_arrays(rtol, atol)
    eps, force, result = map_over_batch(
        lambda t, fr: _rupture_point(
            t,
            fr,
            rtol=rtol_a,
            atol=atol_a,
            max_steps=max_steps,
            adjoint=_adjoint(adjoint),
            throw=throw and not eager,
        ),
        tendon,
        f,
    )
    if throw and eager:
        raise_if_failed(result, what=what, max_steps=max_steps)
    return eps, force


@host_checked
def rupture_strain(
    params: TendonParams,
    failure: AbstractFibrilFailure,
    fraction: ArrayLike = 0.5,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 16_384,
    adjoint="reverse",
    throw: bool = True,
):
    """Tissue strain (-) at which the damage `D` reaches `fraction` on the loading path.

    `D(eps_c) = fraction` at the collagen strain `u_f = failure.quantile(fraction)`; the
    strain ODE is integrated with `eps_c` as the independent variable from 0 to `u_f`
    (module docstring), so `jax.grad` with respect to every field of `params` (`V_f`,
    the crimp `r_a`, `L_o`, the fibril radius `r_f`, the collagen/cross-link modulus
    `E_hat`, ...) and of `failure` is exact differentiation of that solve.

    **Arguments:** `params`, `failure` as for `damage_curve`; `fraction` in (0, 1) (a
    scalar: map over an array with `jax.vmap`); `rtol`, `atol`, `max_steps`,
    `adjoint`, `throw` as for `stress_strain`.

    **Returns:** the strain (-), batch shape of `params` and `failure`.

    **Raises:** `ValueError` as `damage_curve`, or for `fraction` outside (0, 1);
    `SolverError` if the solve fails.
    """
    return _rupture(
        params,
        failure,
        fraction,
        rtol,
        atol,
        max_steps,
        adjoint,
        throw,
        "tendax.tendon.rupture_strain",
    )[0]


@host_checked
def rupture_force(
    params: TendonParams,
    failure: AbstractFibrilFailure,
    fraction: ArrayLike = 0.5,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 16_384,
    adjoint="reverse",
    throw: bool = True,
):
    """Elastic tendon force (N) at which the damage `D` reaches `fraction`.

    `F = A_t [V_f (1 - fraction) sigma_f + (1 - V_f) E_m eps]` at `rupture_strain`
    (same solve, same arguments; differentiable likewise).

    **Returns:** the force (N), batch shape of `params` and `failure`.
    """
    return _rupture(
        params,
        failure,
        fraction,
        rtol,
        atol,
        max_steps,
        adjoint,
        throw,
        "tendax.tendon.rupture_force",
    )[1]
