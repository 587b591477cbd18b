"""Force-side views of the tendon law: force--stiffness curves and force tables.

`force_stiffness` integrates the geometry-update ODE of `tendax.tendon.stress_strain` with the
tissue stress as the independent variable (`d/d sigma_t = (1/E_t) d/d eps`), so
stiffness at given forces [M12, Fig. 2] needs no root finding. `force_table`
tabulates `sigma_t(eps)` and `E_t(eps)` once and returns a cubic-Hermite
interpolant (`TendonTable`; `linear_force_table` gives the same type for the
linear bound [M12, eq. 11]), cheap enough for another ODE's right-hand side (the
Kelvin--Voigt cycle here, the muscle--tendon unit of docs/mtu.md).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike

from .._internal._errors import checked_jit, host_checked, raise_if_failed
from .._internal._spline import cubic_hermite
from .._internal._validate import check_positive, is_concrete, tolerance_arrays
from ._stress_strain import (
    TendonParams,
    _prepare,
    _solve,
    as_arrays,
    batch_shape,
    initial_state,
    linear_modulus,
    map_over_batch,
    strain_rates,
    stress_strain,
)


def _stress_rates(tau, z, p: TendonParams):
    """`dz/d tau`, `tau = sigma_t / Ê`, `z = (eps, sigma_f/Ê, ln(H/L_o), eps_c)`."""
    eps, y = z[0], z[1:]
    r = strain_rates(eps, y, p)
    E_t_hat = p.V_f * r[0] + (1 - p.V_f) * p.E_m / p.E_hat
    return jnp.concatenate([jnp.ones(1), r]) / E_t_hat


# filter_jit: the tolerances, `max_steps` and the adjoint are static (not arrays).
@checked_jit
def _force_stiffness_sorted(p, f_sorted, *, rtol, atol, max_steps, adjoint, throw=False):
    tau = jnp.maximum(f_sorted, 0.0) / (p.A_t * p.E_hat)
    z0 = jnp.concatenate([jnp.zeros(1), initial_state(p)])
    zs, num_steps, result = _solve(
        lambda t, z, args: _stress_rates(t, z, args), z0, jnp.maximum(tau[-1], 1e-14), tau,
        p, rtol=rtol, atol=atol, max_steps=max_steps, adjoint=adjoint, throw=throw,
    )
    r = jax.vmap(strain_rates, in_axes=(0, 0, None))(zs[:, 0], zs[:, 1:], p)
    E_t = p.V_f * r[:, 0] * p.E_hat + (1 - p.V_f) * p.E_m
    matrix = (1 - p.V_f) * p.E_m
    tension = f_sorted >= 0
    E_t = jnp.where(tension, E_t, matrix)
    eps = jnp.where(tension, zs[:, 0], f_sorted / (p.A_t * matrix))
    return E_t * p.A_t / p.x_o, eps, result


@host_checked
def force_stiffness(
    params: TendonParams,
    forces: ArrayLike,
    *,
    return_strain: bool = False,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 16_384,
    adjoint="reverse",
    throw: bool = True,
):
    """Tendon stiffness `k_t` (N/m) at given elastic forces `F_kt` (N) [M12, Fig. 2].

    One ODE solve in the stress variable `sigma_t = F/A_t` from 0 to `max(forces)`,
    saving at every force (any shape or order; negative forces: matrix-only
    compression). Jittable, vmappable, differentiable with respect to every field.

    **Arguments:**

    - `params`: a `TendonParams` (batched fields add their batch shape in front).
    - `forces`: elastic tendon forces (N).
    - `return_strain`: also return the tissue strain at each force.
    - `rtol`, `atol`, `max_steps`, `adjoint`, `throw`: as for `stress_strain`.

    **Returns:** `k_t` (N/m), or `(k_t, eps_t)` with `return_strain=True`.

    **Raises:** `ValueError` as `stress_strain` (bad parameter, NaN force);
    `SolverError` when the solve runs out of steps.
    """
    p, f = _prepare(params, forces, "forces")
    shape = f.shape
    flat = f.reshape(-1)
    order = jnp.argsort(flat)
    inverse = jnp.argsort(order)
    # As `stress_strain`: diffrax's runtime error under the caller's jit.
    eager = all(is_concrete(x) for x in jax.tree.leaves((p, flat)))
    rtol, atol = tolerance_arrays(rtol, atol)  # traced: a new tolerance, same program
    k, eps, result = map_over_batch(
        lambda q, fs: _force_stiffness_sorted(
            q, fs, rtol=rtol, atol=atol, max_steps=max_steps, adjoint=adjoint,
            throw=throw and not eager,
        ),
        p, flat[order],
    )
    if throw and eager:
        raise_if_failed(result, what="tendax.tendon.force_stiffness", max_steps=max_steps)
    lead = batch_shape(p)
    k, eps = (jnp.take(v, inverse, axis=-1).reshape(lead + shape) for v in (k, eps))
    return (k, eps) if return_strain else k


class TendonTable(eqx.Module):
    """Cubic-Hermite table of the tendon law on `[0, eps_max]` (from `force_table`).

    Values `sigma_t` and slopes `E_t` at the nodes are exact (ODE), so the
    interpolant is C1 with error `O(h^4)`; `modulus` is its exact derivative.
    Beyond `eps_max` it continues linearly with the last slope; in compression it is
    the matrix-only branch. Every method is jittable and cheap (O(1) per strain).
    """

    eps_max: Array
    """End of the tabulated range (-)."""
    sigma: Array
    """`sigma_t` at the `n` equispaced nodes (Pa)."""
    slope: Array
    """`E_t` at the nodes (Pa)."""
    energy: Array
    """`int_0^eps sigma_t` at the nodes (J/m^3)."""
    matrix_modulus: Array
    """`(1 - V_f) E_m` (Pa), the compression branch."""
    x_o: Array
    """Rest length (m)."""
    A_t: Array
    """Cross-section (m^2)."""

    def _segment(self, eps):
        """Node interval of `eps` (clipped to the table): index `i`, step `h`, local
        coordinate `t`, end values `p0, p1` and step-scaled end slopes `m0, m1`."""
        n = self.sigma.shape[-1]
        h = self.eps_max / (n - 1)
        e = jnp.clip(eps, 0.0, self.eps_max)
        i = jnp.clip(jnp.floor(e / h), 0, n - 2).astype(int)
        p0, p1 = self.sigma[i], self.sigma[i + 1]
        m0, m1 = self.slope[i] * h, self.slope[i + 1] * h
        return i, h, e / h - i, p0, p1, m0, m1

    @eqx.filter_jit
    def stress(self, eps: ArrayLike):
        """`sigma_t(eps_t)` (Pa)."""
        eps = jnp.asarray(eps, dtype=float)
        out = cubic_hermite(self.sigma, self.slope, self.eps_max, eps)
        return jnp.where(eps < 0, self.matrix_modulus * eps, out)

    @eqx.filter_jit
    def modulus(self, eps: ArrayLike):
        """`E_t = d sigma_t / d eps_t` (Pa), the derivative of `stress`."""
        eps = jnp.asarray(eps, dtype=float)
        _, h, t, p0, p1, m0, m1 = self._segment(eps)
        d = 6 * t * (t - 1) * (p0 - p1) + (3 * t - 1) * (t - 1) * m0 + (3 * t - 2) * t * m1
        out = jnp.where(eps > self.eps_max, self.slope[-1], d / h)
        return jnp.where(eps < 0, self.matrix_modulus, out)

    @eqx.filter_jit
    def energy_density(self, eps: ArrayLike):
        """Strain energy density `int_0^eps sigma_t d eps` (J/m^3), exact for the cubic."""
        eps = jnp.asarray(eps, dtype=float)
        i, h, t, p0, p1, m0, m1 = self._segment(eps)
        t2, t3, t4 = t**2, t**3, t**4
        part = p0 * (t4 / 2 - t3 + t) + m0 * (t4 / 4 - 2 * t3 / 3 + t2 / 2)
        part = part + p1 * (t3 - t4 / 2) + m1 * (t4 / 4 - t3 / 3)
        inside = self.energy[i] + h * part
        d = eps - self.eps_max
        beyond = self.energy[-1] + self.sigma[-1] * d + self.slope[-1] * d**2 / 2
        out = jnp.where(eps > self.eps_max, beyond, inside)
        return jnp.where(eps < 0, self.matrix_modulus * eps**2 / 2, out)

    @eqx.filter_jit
    def force(self, x: ArrayLike):
        """Elastic force `F_kt(x) = A_t sigma_t` (N) [M12, eq. 10]."""
        return self.A_t * self.stress(jnp.asarray(x) / self.x_o - 1)

    @eqx.filter_jit
    def stiffness(self, x: ArrayLike):
        """`k_t(x) = E_t A_t / x_o` (N/m) [M12, eq. 1]."""
        return self.A_t / self.x_o * self.modulus(jnp.asarray(x) / self.x_o - 1)

    @eqx.filter_jit
    def strain_energy(self, x: ArrayLike):
        """Elastic energy `int_{x_o}^x F_kt dq` (J)."""
        return self.A_t * self.x_o * self.energy_density(jnp.asarray(x) / self.x_o - 1)


def default_eps_max(params: TendonParams):
    """`max(0.1, 3 pi^2 r_a^2)`: three toe extents [M12, eq. 2], at least 10 %."""
    return jnp.maximum(0.1, 3 * params.toe_strain)


def force_table(
    params: TendonParams, eps_max: ArrayLike | None = None, n: int = 513, **kwargs
) -> TendonTable:
    """Tabulate the tendon law once, for use inside an ODE right-hand side.

    One `stress_strain` solve at `n` equispaced strains on `[0, eps_max]`; the
    `TendonTable` interpolates between them (cubic Hermite, error `O(h^4)`: for the
    cat soleus defaults 3e-9 of the peak stress, 1e-6 of the peak modulus).
    Jittable and differentiable with respect to every field of `params`; a batched
    `params` gives a batched table (vmap over it).

    **Arguments:**

    - `params`: a `TendonParams`.
    - `eps_max`: end of the table (-); default `max(0.1, 3 pi^2 r_a^2)`.
    - `n`: number of nodes (static), >= 2.
    - `kwargs`: passed to `stress_strain` (`rtol`, `atol`, `adjoint`, ...).

    **Returns:** a `TendonTable`.

    **Raises:** `ValueError` for bad parameters, `eps_max <= 0` or `n < 2`.
    """
    def law(q, grid):
        ss = stress_strain(q, grid, **kwargs)
        h = grid[-1] / (n - 1)
        s, m = ss.sigma_t, ss.E_t
        seg = h * (s[:-1] + s[1:]) / 2 + h**2 * (m[:-1] - m[1:]) / 12
        return s, m, jnp.concatenate([jnp.zeros(1), jnp.cumsum(seg)])

    return _tabulate(params, eps_max, n, law)


def _tabulate(params, eps_max, n, law):
    """Checks, grid and batching shared by `force_table` and `linear_force_table`:
    `law(q, grid) -> (sigma_t, E_t, energy density)` at the nodes of one parameter set."""
    if n < 2:
        raise ValueError(f"n must be >= 2 nodes, got {n}.")
    params = params.check()
    if eps_max is not None:
        eps_max = check_positive("eps_max", eps_max)

    def one(q):
        e_max = default_eps_max(q) if eps_max is None else jnp.asarray(eps_max, dtype=float)
        sigma, slope, energy = law(q, e_max * jnp.linspace(0.0, 1.0, n))
        return TendonTable(
            eps_max=e_max, sigma=sigma, slope=slope, energy=energy,
            matrix_modulus=(1 - q.V_f) * q.E_m, x_o=q.x_o, A_t=q.A_t,
        )

    return map_over_batch(one, as_arrays(params))


def linear_force_table(
    params: TendonParams, eps_max: ArrayLike | None = None, n: int = 2
) -> TendonTable:
    """The linear (straight-fiber) tendon [M12, eq. 11] as a `TendonTable`.

        sigma_t = E_lin eps_t,   E_lin = V_f Ê + (1 - V_f) E_m

    so that `stiffness` is `k_t^lin = E_lin A_t / x_o` (`linear_stiffness`). The cubic
    Hermite interpolant of a linear law is exact, so two nodes suffice; more nodes
    only give the table the array shapes of a `force_table` with that `n` (one
    compile for code that takes either). In compression, like every `TendonTable`,
    it is the matrix-only branch `(1 - V_f) E_m eps_t` (fibers carry no compression).

    **Arguments:**

    - `params`: a `TendonParams` (uses `V_f`, `E_hat`, `E_m`, `x_o`, `A_t`).
    - `eps_max`: end of the table (-); default as `force_table`. Beyond it the table
      continues with the same slope, so it changes no value.
    - `n`: number of nodes (static), >= 2.

    **Returns:** a `TendonTable`.

    **Raises:** `ValueError` for bad parameters, `eps_max <= 0` or `n < 2`.
    """
    def law(q, grid):
        E_lin = linear_modulus(q)
        return E_lin * grid, jnp.full(n, E_lin), E_lin * grid**2 / 2

    return _tabulate(params, eps_max, n, law)
