"""The fixed-end contraction [M12 §3.3, eqs. 19-22]: a configuration of the general unit.

The [M12] Hill muscle (`MuscleParams`) in series with the [M12] tendon
(`CollagenTendon`: the multiscale law or its linear bound), the total length held at
`l_o + x_o` (`FixedLength`), started at rest (`l = l_o`, `x = x_o`, `n_e = n_a = 0`:
`initial="slack_tendon"`). With the total length fixed, `x = l_o + x_o - l`
[M12, eq. 21] and, inertia neglected, the unit obeys [M12, eq. 22]

    F_max n_a f_l(l) f_v(l') + F_km(l) + (eta_m + eta_t) l' - F_kt(x) = 0,

which is the general unit's equilibrium with no pennation and a still path
(`docs/mtu.md#fixed-end-contraction`). Every solve goes through
`tendax.mtu.solve_contraction`; this module only builds the unit.
"""

from __future__ import annotations

from .._internal._batching import require
from .._internal._errors import host_checked
from .._internal._validate import check_choice
from ..muscle import MuscleParams
from ..tendon import TendonParams
from ._contraction import ContractionResult, MuscleTendonUnit, run_contraction
from ._params import MTUParams
from ._paths import FixedLength
from ._tendons import TENDON_MODELS, CollagenTendon


def fixed_end_unit(params: MTUParams, tendon_model: str = "multiscale"):
    """The fixed-end contraction of `params` as the general unit: `(unit, path)`.

    `unit = MuscleTendonUnit(params.muscle, CollagenTendon(params.tendon, tendon_model))`
    and `path = FixedLength(l_o + x_o)` [M12, eq. 21]; solve it with
    `solve_contraction(unit, path, ts, t1, initial="slack_tendon")` (what
    `fixed_end_contraction` does, batched and checked). Jittable (no checks).

    **Arguments:** `params`, an `MTUParams`; `tendon_model`, `"multiscale"` (the
    tabulated law of [M12 §2]) or `"linear"` ([M12, eq. 11]).

    **Returns:** `(MuscleTendonUnit, FixedLength)`.

    **Raises:** `ValueError` for an unknown `tendon_model`.
    """
    check_choice("tendon_model", tendon_model, TENDON_MODELS)
    unit = MuscleTendonUnit(params.muscle, CollagenTendon(params.tendon, tendon_model))
    return unit, FixedLength(params.muscle.l_o + params.tendon.x_o)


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
) -> ContractionResult:
    """Fixed-end contraction of the muscle-tendon unit [M12 §3.3, eqs. 19-22].

    Starts from rest (`l = l_o`, `n_e = n_a = 0`), holds `l + x = l_o + x_o`, and
    integrates the state `(l / l_opt, n_e, n_a)` of the general unit with an adaptive
    implicit diffrax solver; `l'` solves [M12, eq. 22] inside the vector field. The
    jumps of a `Command` go to the step-size controller. Jittable and differentiable
    (implicit-function theorem for `l'`). Batched fields of `muscle` and `tendon` (one
    common batch shape `S`, scalars shared) are mapped over: every array of the result
    gains `S` in front. The same as `simulate_contraction(*fixed_end_unit(...),
    initial="slack_tendon")`.

    **Arguments:**

    - `muscle`: a `MuscleParams`.
    - `tendon`: a `tendax.TendonParams` (uses `x_o`, `A_t`, `eta_t`, and the
      multiscale fields or eq. 11's `V_f, E_hat, E_m`).
    - `t1`: final time (s), > 0.
    - `ts`: save times (s) in `[0, t1]`; default 1001 equispaced points.
    - `tendon_model`: `"multiscale"` (the tabulated law of [M12 §2]) or `"linear"`
      (`k_t^lin`, [M12, eq. 11]).
    - `u`: neural command: None (tetanus `h(t) - h(t - 0.5)`), a number in `[0, 1]`
      (constant), a `Command` (`tetanus`, `twitch`, `Ramp`, `Samples`), `(times, values)`
      samples, or a callable `t -> u` (no jump times then).
    - `solver`, `rtol`, `atol` (on `(l / l_opt, n_e, n_a)`), `max_steps`, `throw`,
      `adjoint`: as `tendax.mtu.solve_contraction`.

    **Returns:** a `ContractionResult`: `tendon_force` is the MTU force
    `F = F_kt(x) + eta_t x'` (N), the reaction of the fixed ends [M12, eq. 20];
    `fiber_length` is `l`, `fiber_velocity` `l'`, `activation` `n_a`,
    `state[..., 1]` `n_e`, `tendon_length` `x` (each with the batch shape in front).

    **Raises:** `TypeError` when `muscle` is not a `MuscleParams` or `tendon` not a
    `TendonParams` (e.g. swapped); `ValueError` for `t1 <= 0`, bad `ts`, bad muscle
    or tendon parameters (non-positive `F_max`, lengths, time constants,
    `v_m >= 0`, `eta_m + eta_t <= 0`), an unknown tendon model or solver,
    `rtol`/`atol` not finite and > 0, `max_steps` not a positive integer;
    `SolverError` on failure.
    """
    require(muscle, MuscleParams, "muscle")
    require(tendon, TendonParams, "tendon")
    unit, path = fixed_end_unit(MTUParams(muscle.check(), tendon.check()), tendon_model)
    return run_contraction(
        unit, path, t1=t1, ts=ts, n_ts=1001, excitation=u, solver=solver, rtol=rtol,
        atol=atol, max_steps=max_steps, throw=throw, adjoint=adjoint,
        initial="slack_tendon", excitation_name="u", what="tendax.mtu.fixed_end_contraction",
        hint="the muscle's F_max and the tendon's rest length x_o, area A_t and law "
             "parameters, and their units")

