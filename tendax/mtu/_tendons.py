"""Tendon laws for the general muscle-tendon unit: DeGroote's and Thelen's curves, the
[M12] tendon, and the interface they share, `AbstractTendonLaw`.

A tendon law gives the elastic force `F_T(l_T)` (N) of a tendon of slack length
`l_s` and its damping `eta_t` (N s/m); `prepare` turns it into the form evaluated
inside the vector field (for the collagen tendon: its force table, one ODE solve).
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._internal._batching import floats_as_arrays
from .._internal._errors import checked_jit
from .._internal._params import Params, param
from .._internal._validate import check_choice, is_concrete, reject_renamed
from ..muscle import (
    degroote_tendon_force_length,
    degroote_tendon_force_length_slope,
    millard_tendon_force_length_curve,
    thelen_tendon_force_length,
    thelen_tendon_force_length_slope,
)
from ..muscle._millard import _curve_eval
from ..tendon import TendonParams, TendonTable, force_table, linear_force_table

TENDON_MODELS = ("multiscale", "linear")
"""The two models of the [M12] tendon, `tendon_model` wherever the choice is made
(`CollagenTendon`, `fixed_end_contraction`, `tendon_table`, `fit_mtu`, `grid.mtu_model`,
`grid.tendon_model`, the CLI's `--tendon-model`)."""

N_TABLE = 961
"""Nodes of the tendon force table (uniform in strain, step 2.5e-4): the Hermite
table is then within 1e-7 N of the cat-soleus law (4th order: 2.5e-5 N at 241 nodes)."""
EPS_TABLE_MAX = 0.24
"""Largest tabulated tendon strain; beyond it the table continues linearly, which is
exact once the fibers are straight (`eps > pi^2 r_a^2`, [M12, eq. 2]) for the default
constant collagen modulus."""


@checked_jit
def _multiscale_table_jit(tendon, n, adjoint, *, throw):
    return force_table(tendon, EPS_TABLE_MAX, n, adjoint=adjoint, throw=throw)


def tendon_table(tendon, tendon_model: str = "multiscale", *, n: int = N_TABLE,
                 adjoint="reverse", throw: bool = True) -> TendonTable:
    """The force table of the [M12] tendon for `tendon_model` (`"multiscale"` or `"linear"`).

    A `tendax.tendon.TendonTable` on `[0, EPS_TABLE_MAX]` with `n` nodes: the multiscale
    law [M12 §2, eqs. 1-3, 10] from `tendax.tendon.force_table`, or the linear bound
    [M12, eq. 11] from `tendax.tendon.linear_force_table` (exact with any `n`; built
    with the same `n` so that both laws share one compiled contraction solve). In
    compression it is the matrix-only branch; a fixed-end contraction reaches
    `eps_t < 0` only by a rounding-sized overshoot after relaxation. Differentiable with
    respect to the tendon parameters; `adjoint` (as for `tendax.tendon.stress_strain`:
    `"reverse"`, `"forward"` or a diffrax adjoint) is that of the strain ODE of the
    multiscale law; `throw=False` gives a NaN table instead of raising when that solve
    fails.

    **Raises:** `ValueError` for an unknown `tendon_model`; `SolverError` when the
    multiscale table's solve fails (with `throw=True`).
    """
    check_choice("tendon_model", tendon_model, TENDON_MODELS)
    if tendon_model == "linear":
        return linear_force_table(tendon, EPS_TABLE_MAX, n)
    # n fixes array shapes: an int, static under filter_jit like the adjoint.
    return _multiscale_table_jit(floats_as_arrays(tendon), int(n), adjoint, throw=throw)


def elastic_force(table: TendonTable, eps):
    """`F_kt = A_t sigma_t(eps_t)` (N) from a `TendonTable` at the tendon strain `eps_t`
    [M12, eq. 10] (at the strain itself rather than `table.force(x)`, which would
    recompute it from `x = x_o (1 + eps_t)` with a rounding error)."""
    return table.A_t * table.stress(eps)


class AbstractTendonLaw(Params):
    """A tendon law of the muscle-tendon unit (abstract: implement every method).

    `elastic_force(l_T, F_max)` (N) and `stiffness(l_T, F_max)` (N/m) at tendon length
    `l_T` (m), `slack_length()` (m), `damping()` (N s/m), and `prepare()`: the law in
    the form the vector field evaluates (itself, or a table). `check()` is `Params`'.

    A law with a history (a damaged tendon) also has a **tendon state** of `k` entries,
    integrated with the muscle's (`ContractionResult.state`): `initial_state(l_T)`, its
    `state_rate(l_T, v_T, state)` and `at_state(state)`, the law at that state. The
    defaults are those of a law without one (`k = 0`, the law itself).
    """

    def initial_state(self, l_T):
        """The tendon state (1-D, `k` entries) at the start, at tendon length `l_T` (m)
        (default: none)."""
        del l_T
        return jnp.zeros(0)

    def state_rate(self, l_T, v_T, state):
        """Time derivative of the tendon state at length `l_T` (m) and velocity `v_T`
        (m/s) (default: none)."""
        del l_T, v_T
        return jnp.zeros_like(state)

    def at_state(self, state):
        """The law in the tendon state `state` (default: itself)."""
        del state
        return self

    def longest_rising_length(self):
        """The longest tendon length (m) up to which the elastic force rises with the
        length: where the equilibrium start looks for its fiber length (default: twice
        the slack length, a 100 % strain; a law that softens past a peak, a damaged
        tendon, ends at its peak so that the start is not on the ruptured branch)."""
        return 2 * self.slack_length()

    @abc.abstractmethod
    def slack_length(self):
        """Length (m) below which the tendon carries no elastic force."""

    @abc.abstractmethod
    def damping(self):
        """Tendon damping `eta_t` (N s/m), in parallel with the elastic force."""

    @abc.abstractmethod
    def elastic_force(self, l_T, F_max):
        """Elastic force (N) at length `l_T` (m); `F_max` (N) scales the OpenSim curves."""

    @abc.abstractmethod
    def stiffness(self, l_T, F_max):
        """`d elastic_force / d l_T` (N/m)."""

    def prepare(self, *, adjoint="reverse", throw=True):
        """The law as the vector field evaluates it (default: itself)."""
        del adjoint, throw
        return self


class _OpenSimTendon(AbstractTendonLaw):
    """An undamped tendon curve scaled by the muscle's `F_max`, slack length `l_s`: the
    tendon-law interface shared by the OpenSim muscles' own tendons (no table to build)."""

    def slack_length(self):
        return self.l_s

    def damping(self):
        return 0.0


class DeGrooteTendon(_OpenSimTendon):
    """The DeGroote–Fregly tendon: `F_T = F_max f_T(l_T / l_s)` [DeGroote 2016, Supplementary].

    Scaled by the muscle's `F_max` (as in OpenSim); undamped. Defaults are OpenSim's.
    """

    l_s: ArrayLike = param(0.2, unit="m", domain="positive", typical=(1e-3, 1.0))
    """Tendon slack length (m), OpenSim `tendon_slack_length`."""
    eps0: ArrayLike = param(0.049, unit="-", domain="positive", typical=(1e-3, 0.5))
    """Tendon strain at `F_max` (-), `tendon_strain_at_one_norm_force`."""

    def elastic_force(self, l_T, F_max):
        """Elastic tendon force (N) at length `l_T` (m)."""
        return F_max * degroote_tendon_force_length(l_T / self.l_s, self.eps0)

    def stiffness(self, l_T, F_max):
        """`dF_T/dl_T` (N/m)."""
        return F_max * degroote_tendon_force_length_slope(l_T / self.l_s, self.eps0) / self.l_s


class ThelenTendon(_OpenSimTendon):
    """The Thelen 2003 tendon: `F_T = F_max f_T(l_T / l_s - 1)`, exponential toe then
    linear [T03] (`tendax.muscle.thelen_tendon_force_length`, OpenSim's exact toe
    constants). Scaled by the muscle's `F_max`; undamped. Defaults are OpenSim's.
    """

    l_s: ArrayLike = param(0.2, unit="m", domain="positive", typical=(1e-3, 1.0))
    """Tendon slack length (m), OpenSim `tendon_slack_length`."""
    eps0: ArrayLike = param(0.04, unit="-", domain="positive", typical=(1e-3, 0.5))
    """Tendon strain at `F_max` (-), `FmaxTendonStrain`."""

    def elastic_force(self, l_T, F_max):
        """Elastic tendon force (N) at length `l_T` (m)."""
        return F_max * thelen_tendon_force_length(l_T / self.l_s - 1.0, self.eps0)

    def stiffness(self, l_T, F_max):
        """`dF_T/dl_T` (N/m)."""
        return F_max * thelen_tendon_force_length_slope(l_T / self.l_s - 1.0, self.eps0) / self.l_s


class CollagenTendon(AbstractTendonLaw):
    """The [M12] tendon as a tendon law: multiscale collagen [M12 §2] or linear [M12, eq. 11].

    `F_T = A_t sigma_t((l_T - x_o)/x_o) + eta_t v_T`: the slack length is the rest
    length `x_o` of `params`, the force does not depend on the muscle's `F_max`.
    """

    params: TendonParams
    """The tendon (`x_o`, `A_t`, `eta_t` and the law's fields)."""
    tendon_model: str = eqx.field(static=True, default="multiscale")
    """`"multiscale"` (the tabulated law of [M12 §2]) or `"linear"` ([M12, eq. 11])."""

    def __init__(self, params: TendonParams, tendon_model: str = "multiscale", **renamed):
        reject_renamed("CollagenTendon", renamed, law="tendon_model")
        self.params = params
        self.tendon_model = tendon_model

    def __check_init__(self):
        check_choice("CollagenTendon.tendon_model", self.tendon_model, TENDON_MODELS)

    def check(self):
        return CollagenTendon(self.params.check(), self.tendon_model)

    def slack_length(self):
        return self.params.x_o

    def damping(self):
        return self.params.eta_t

    def prepare(self, *, adjoint="reverse", throw=True):
        """The `TabulatedTendon` of this law (one `tendax.tendon.force_table` solve)."""
        table = tendon_table(self.params, self.tendon_model, n=N_TABLE, adjoint=adjoint,
                             throw=throw)
        return TabulatedTendon(table, self.params.eta_t)

    def elastic_force(self, l_T, F_max):
        """`A_t sigma_t(l_T / x_o - 1)` (N) [M12, eq. 10], through `prepare()` (one table
        solve per call: prepare once to evaluate it often)."""
        return self.prepare().elastic_force(l_T, F_max)

    def stiffness(self, l_T, F_max):
        """`(A_t / x_o) E_t` (N/m), through `prepare()`."""
        return self.prepare().stiffness(l_T, F_max)


class TabulatedTendon(AbstractTendonLaw):
    """A `CollagenTendon` with its force table built (what the vector field evaluates)."""

    table: TendonTable
    eta_t: ArrayLike

    def slack_length(self):
        return self.table.x_o

    def damping(self):
        return self.eta_t

    def elastic_force(self, l_T, F_max):
        del F_max
        return elastic_force(self.table, l_T / self.table.x_o - 1.0)

    def stiffness(self, l_T, F_max):
        del F_max
        return self.table.A_t / self.table.x_o * self.table.modulus(l_T / self.table.x_o - 1.0)


TENDON_LAW_CLASSES = (DeGrooteTendon, ThelenTendon, CollagenTendon)


class MillardTendon(_OpenSimTendon):
    """The Millard 2012 tendon: `F_T = F_max f_T(l_T / l_s)`, OpenSim's
    `TendonForceLengthCurve` (a quintic Bézier toe, then linear) [Millard 2013]
    (`tendax.muscle.millard_tendon_force_length_curve`). Scaled by the muscle's `F_max`;
    undamped; zero below the slack length. Defaults are OpenSim's.

    The three optional curve properties are all set or all None; None gives OpenSim's
    fit to its reference tendon: `k_one = 1.375 / eps0`, `f_toe = 2/3`, curviness 0.5.
    """

    l_s: ArrayLike = param(0.2, unit="m", domain="positive", typical=(1e-3, 1.0))
    """Tendon slack length (m), OpenSim `tendon_slack_length`."""
    eps0: ArrayLike = param(0.049, unit="-", domain="positive", typical=(1e-3, 0.5))
    """Tendon strain at `F_max` (-), `TendonForceLengthCurve/strain_at_one_norm_force`."""
    k_one: ArrayLike | None = param(None, unit="-", domain="positive")
    """Normalised stiffness at `F_max` (-), `stiffness_at_one_norm_force`, > 1/eps0."""
    f_toe: ArrayLike | None = param(None, unit="-", domain="open_fraction")
    """Normalised force at the end of the toe (-), `norm_force_at_toe_end`."""
    curviness: ArrayLike | None = param(None, unit="-", domain="fraction")
    """Toe curviness (-), `curviness`."""

    def check(self):
        """`Params.check`, plus OpenSim's rules: the optional properties all set or all
        None, `k_one > 1 / eps0`."""
        out = super().check()
        optional = (out.k_one, out.f_toe, out.curviness)
        if any(v is None for v in optional) and not all(v is None for v in optional):
            raise ValueError("MillardTendon.k_one, f_toe and curviness (OpenSim's optional "
                             "stiffness_at_one_norm_force, norm_force_at_toe_end, curviness) "
                             "must be all set or all None.")
        if out.k_one is not None and is_concrete(out.k_one) and is_concrete(out.eps0):
            k, e = np.asarray(out.k_one, dtype=float), np.asarray(out.eps0, dtype=float)
            if np.any(k <= 1.0 / e):
                raise ValueError(f"MillardTendon.k_one must be > 1/eps0 = {1.0 / e} "
                                 f"(OpenSim's stiffness_at_one_norm_force); got {k}.")
        return out

    def _args(self):
        return (self.eps0, 1.375 / jnp.asarray(self.eps0) if self.k_one is None else self.k_one,
                2.0 / 3.0 if self.f_toe is None else self.f_toe,
                0.5 if self.curviness is None else self.curviness)

    def curve(self):
        """The `tendax.muscle.BezierCurve` of `f_T` (unbatched fields)."""
        return millard_tendon_force_length_curve(*self._args())

    def _eval(self, l_T):
        return _curve_eval(millard_tendon_force_length_curve, l_T / self.l_s, *self._args())

    def elastic_force(self, l_T, F_max):
        """Elastic tendon force (N) at length `l_T` (m)."""
        return F_max * self._eval(l_T)[0]

    def stiffness(self, l_T, F_max):
        """`dF_T/dl_T` (N/m)."""
        return F_max * self._eval(l_T)[1] / self.l_s


TENDON_LAW_CLASSES = TENDON_LAW_CLASSES + (MillardTendon,)
