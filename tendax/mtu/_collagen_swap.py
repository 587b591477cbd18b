"""The [M12] collagen tendon in every muscle of a model, scaled to each muscle's tendon.

An OpenSim muscle's tendon is a normalised curve: `F_T = F_max f_T(l_T / l_s)`, with
`f_T = 1` at the strain `eps0` (Millard's and DeGroote's default 0.049, Thelen's 0.04).
The [M12] tendon is a material: `F_T = A_t sigma_t(l_T / x_o - 1)` with `sigma_t` from
the collagen microstructure (`V_f`, crimp `r_a`, `L_o`, `r_f`, `E_hat`, `E_m`). The swap
keeps the microstructure and the material law as given and sets, per muscle,

    x_o = l_s,     A_t = F_max / sigma_t(eps_ref),     eps_ref = eps0 of its own tendon,

so that each collagen tendon is slack where the OpenSim tendon is and carries the
muscle's `F_max` at the strain where the OpenSim tendon does. `A_t` is fixed at the
swap (an anatomical cross-section): a derivative with respect to the microstructure
afterwards is at a fixed tendon area, the collagen's own effect on the force.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._internal._errors import raise_if_failed
from .._internal._validate import check_choice, is_concrete
from ..tendon import TendonParams
from ._contraction import MuscleTendonUnit, simulate_contraction
from ._osim import OsimMuscles
from ._tendons import N_TABLE, TENDON_MODELS, CollagenTendon, _OpenSimTendon, tendon_table

MICROSTRUCTURE = ("r_a", "L_o", "r_f", "E_hat", "V_f", "E_m")
"""The fields of `TendonParams` the swap keeps as given (the collagen microstructure
and the matrix); `x_o` and `A_t` are set per muscle, `eta_t` by `eta_t=`."""


def _reference_strain(tendon, reference_strain):
    if reference_strain is not None:
        eps = jnp.asarray(reference_strain, dtype=float)
    elif isinstance(tendon, _OpenSimTendon):
        eps = jnp.asarray(tendon.eps0, dtype=float)
    else:
        raise ValueError(f"the unit's tendon is a {type(tendon).__name__}, which has no "
                         "strain at F_max: give reference_strain= (e.g. 0.049, Millard's "
                         "default), or swap an OpenSim tendon (MillardTendon, ThelenTendon, "
                         "DeGrooteTendon).")
    if is_concrete(eps) and not np.all((np.asarray(eps) > 0) & (np.asarray(eps) < 0.24)):
        raise ValueError(f"reference_strain must lie in (0, 0.24) (a tendon strain, -), got "
                         f"{np.asarray(eps)}.")
    return eps


def with_collagen_tendons(muscles, tendon: TendonParams | None = None, *,
                          tendon_model: str = "multiscale", reference_strain=None,
                          eta_t=0.0):
    """Every muscle with the [M12] collagen tendon in place of its own, scaled to it.

    Per muscle (module docstring): rest length `x_o = l_s` (the slack length of its
    tendon) and cross-section `A_t = F_max / sigma_t(eps_ref)`, where `sigma_t` is the
    tissue stress of `tendon`'s microstructure [M12 §2, eqs. 1-3, 10] as the solve
    evaluates it (its force table, `tendon_table`) and `eps_ref` the strain at which
    the muscle's own tendon carries `F_max` (`eps0`: OpenSim's
    `strain_at_one_norm_force`, 0.049 by default for Millard's tendon). So the collagen
    tendon is slack at `l_s` and carries `F_max` at `l_s (1 + eps_ref)`, exactly as
    the OpenSim tendon; between, its shape is the microstructure's. The microstructure
    fields (`MICROSTRUCTURE`) stay as given: scalars shared by every muscle (one
    `jax.jacfwd` tangent each) or one value per muscle.

    **Arguments:**

    - `muscles`: an `OsimMuscles` (`tendax.mtu.from_osim(path)`) or a
      `MuscleTendonUnit`, batched or not.
    - `tendon`: the microstructure, a `tendax.TendonParams` (default: the [M12,
      Table 1] cat soleus); its `x_o` and `A_t` are replaced.
    - `tendon_model`: `"multiscale"` or `"linear"` (`CollagenTendon.tendon_model`).
    - `reference_strain`: `eps_ref` (-), scalar or one per muscle; None: each tendon's
      own `eps0`.
    - `eta_t`: the tendon's dashpot (N s/m); 0 (default) as OpenSim's tendons.

    **Returns:** the same kind as `muscles` (names kept), with `CollagenTendon`s.

    **Raises:** `ValueError` for another `tendon_model`, a tendon without `eps0` and no
    `reference_strain`, a reference strain outside (0, 0.24), or a microstructure
    whose stress at the reference strain is not positive.
    """
    check_choice("tendon_model", tendon_model, TENDON_MODELS)
    if isinstance(muscles, OsimMuscles):
        unit = with_collagen_tendons(muscles.unit, tendon, tendon_model=tendon_model,
                                     reference_strain=reference_strain, eta_t=eta_t)
        return OsimMuscles(unit=unit, names=muscles.names, muscle_class=muscles.muscle_class)
    if not isinstance(muscles, MuscleTendonUnit):
        raise TypeError(f"muscles must be an OsimMuscles or a MuscleTendonUnit, got "
                        f"{type(muscles).__name__}.")
    if tendon is None:
        tendon = TendonParams.cat_soleus()
    if not isinstance(tendon, TendonParams):
        raise TypeError(f"tendon must be a tendax.TendonParams, got {type(tendon).__name__}.")
    eps_ref = _reference_strain(muscles.tendon, reference_strain)
    # sigma_t does not depend on x_o or A_t: one table of a shared microstructure, read
    # at each muscle's reference strain (a per-muscle one: one table per muscle).
    p = jax.tree.map(lambda x: jnp.asarray(x, dtype=float), tendon)
    n = {np.shape(x)[0] for x in jax.tree.leaves(p) if np.ndim(x) > 0}
    if not n:
        stress = tendon_table(p, tendon_model, n=N_TABLE).stress(eps_ref)
    else:
        (m,) = n if len(n) == 1 else (None,)
        if m is None:
            raise ValueError(f"tendon: its batched fields differ in length ({sorted(n)}).")
        p = jax.tree.map(lambda x: jnp.broadcast_to(x, (m,)), p)
        stress = jax.vmap(lambda q, e: tendon_table(q, tendon_model, n=N_TABLE).stress(e))(
            p, jnp.broadcast_to(eps_ref, (m,)))
    if is_concrete(stress) and not np.all(np.asarray(stress) > 0):
        raise ValueError(f"the collagen stress at the reference strain is {np.asarray(stress)}"
                         " Pa, not > 0: the fibers are still crimped there (toe strain "
                         "pi^2 r_a^2); give a larger reference_strain or a smaller r_a.")
    F_max = jnp.asarray(muscles.muscle.F_max, dtype=float)
    params = eqx.tree_at(lambda p: (p.x_o, p.A_t, p.eta_t), tendon,
                         (jnp.asarray(muscles.slack_length(), dtype=float), F_max / stress,
                          jnp.asarray(eta_t, dtype=float)))
    return muscles.with_tendon(CollagenTendon(params, tendon_model))


def peak_force_gradients(unit, path, fields=("V_f", "r_a"), *, t1, ts=None,
                         excitation=None, rtol: float = 1e-8, atol: float = 1e-10,
                         names=None):
    """Every muscle's peak tendon force and its derivatives with respect to the collagen
    microstructure: `jax.jacfwd` through one batched forward-mode solve.

    `unit` is a batched `MuscleTendonUnit` with `CollagenTendon`s whose `fields` are
    shared scalars (`with_collagen_tendons` with a scalar `TendonParams`); each field is
    one tangent of `jax.jacfwd` (`diffrax.ForwardMode`, the tendon table's ODE in
    forward mode too), pushed through the same `simulate_contraction` as the forces.

    **Arguments:** `unit`; `path`, `t1`, `ts`, `excitation`, `rtol`, `atol`, `names`: as
    `simulate_contraction`; `fields`: names of `TendonParams` fields (`MICROSTRUCTURE`).

    **Returns:** `(result, grads)`: the `ContractionResult` of the solve (its
    `peak_force()`, N, one per muscle) and `grads[field]`, the derivative of each
    muscle's peak force (N per unit of the field), one per muscle.

    **Raises:** `ValueError` for a tendon that is not a `CollagenTendon`, an unknown
    field or one that is not a shared scalar; as `simulate_contraction`; `SolverError`
    naming the muscle whose solve failed.
    """
    if isinstance(unit, OsimMuscles):
        unit, names = unit.unit, unit.names if names is None else names
    if not isinstance(unit, MuscleTendonUnit) or not isinstance(unit.tendon, CollagenTendon):
        raise ValueError("unit needs CollagenTendons: swap them in with "
                         "tendax.mtu.with_collagen_tendons first.")
    fields = tuple(fields)
    for f in fields:
        if f not in MICROSTRUCTURE:
            raise ValueError(f"field {f!r} is not a microstructure field; choose from "
                             + ", ".join(MICROSTRUCTURE) + ".")
        if np.ndim(getattr(unit.tendon.params, f)) != 0:
            raise ValueError(f"TendonParams.{f} is one value per muscle: the gradient of "
                             "every peak with respect to a shared scalar needs it scalar "
                             "(give with_collagen_tendons a scalar TendonParams).")
    values = {f: jnp.asarray(getattr(unit.tendon.params, f), dtype=float) for f in fields}

    def peaks(v):
        u = eqx.tree_at(lambda q: [getattr(q.tendon.params, f) for f in fields], unit,
                        [v[f] for f in fields])
        # throw=False: failures come back as result codes (raised below, by muscle
        # name), so the program holds no host callback and JAX's persistent
        # compilation cache keeps it.
        res = simulate_contraction(u, path, t1=t1, ts=ts, excitation=excitation,
                                   rtol=rtol, atol=atol, adjoint=diffrax.ForwardMode(),
                                   names=names, throw=False)
        return res.peak_force(), res

    grads, res = jax.jacfwd(peaks, has_aux=True)(values)
    raise_if_failed(res.result, what="tendax.mtu.peak_force_gradients", max_steps=100_000,
                    names=names)
    return res, grads
