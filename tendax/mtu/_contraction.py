"""The general muscle-tendon unit: any muscle model, any tendon law, a prescribed length.

Muscle (fiber length `l`, pennation `alpha`) and tendon (length `l_T`) in series along
a prescribed MTU length `l_MT(t)`, inertia neglected (`docs/mtu.md#general-mtu`):

    l_MT = l_T + l cos(alpha),   l sin(alpha) = l_opt sin(alpha_opt)   (constant thickness)
    (A f_v(l') + P(l) + c_m l') cos(alpha) = F_T(l_T) + eta_t l_T'     (equilibrium)

with `l_T' = l_MT' - l' / cos(alpha)`. The state is `(l / l_opt, activation state,
tendon state)`, the last empty but for a tendon law with a history (a damaged tendon,
`AbstractTendonLaw.initial_state`); the fiber velocity `l'` solves the equilibrium,
which is strictly increasing in `l'` (a bracketed Newton iteration, differentiated by
the implicit-function theorem; for an undamped fiber and tendon, the closed-form inverse
of `f_v` as in OpenSim's explicit DeGroote formulation). `solve_contraction` is the pure core;
`simulate_contraction` checks and batches.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._internal import _xarray
from .._internal._batching import as_arrays, batch_shape, floats_as_arrays, map_over_batch
from .._internal._errors import (
    SolverError,
    checked_jit,
    host_checked,
    raise_if_failed,
    runtime_checks,
    warn_if_implausible,
)
from .._internal._root import bracketed_newton
from .._internal._validate import (
    check_choice,
    check_positive,
    check_ts,
    is_concrete,
    tolerance_arrays,
)
from ..muscle import (
    AbstractFixedWidthMuscle,
    AbstractMuscle,
    Command,
    DeGrooteParams,
    MillardParams,
    MuscleParams,
    Pulse,
    Samples,
    ThelenParams,
)
from ..solvers import integrate, make_solver
from ._damaged_tendon import DamagedCollagenTendon
from ._paths import FixedLength, LengthPath, SampledLength, SplineLength
from ._tendons import TENDON_LAW_CLASSES, AbstractTendonLaw

MUSCLE_MODELS = (MuscleParams, DeGrooteParams, ThelenParams, MillardParams)
"""The muscle models tendax has (each an `AbstractMuscle`)."""

SOLVER_PRESET = "newton"
"""The solver preset (`tendax.solvers.PRESETS`): full Newton stages, since the Jacobian
of this vector field changes fast when the activation switches (see
`tendax.solvers.newton_root_finder` for the measurements)."""

DEFAULT_SOLVER = make_solver(None, preset=SOLVER_PRESET)
"""The solver `solver=None` gives: Kvaerno5 with full Newton stages."""

INITIAL_STATES = ("equilibrium", "slack_tendon")
"""How a contraction starts (`solve_contraction(initial=...)`)."""


class MuscleTendonUnit(eqx.Module):
    """A muscle model and a tendon law in series.

    `muscle`: a `tendax.MuscleParams` ([M12]), a `tendax.muscle.DeGrooteParams`, a
    `tendax.muscle.ThelenParams` or a `tendax.muscle.MillardParams` (any
    `AbstractMuscle`); `tendon`: a `DeGrooteTendon`, a `ThelenTendon`, a `MillardTendon`
    or a `CollagenTendon` ([M12] multiscale or linear) (any `AbstractTendonLaw`).
    """

    muscle: AbstractMuscle
    tendon: AbstractTendonLaw

    def __check_init__(self):
        if not isinstance(self.muscle, AbstractMuscle):
            raise TypeError("muscle must be a tendax.muscle.AbstractMuscle ("
                            + ", ".join(c.__name__ for c in MUSCLE_MODELS)
                            + f"); got {type(self.muscle).__name__}.")
        if not isinstance(self.tendon, AbstractTendonLaw):
            raise TypeError("tendon must be a tendax.mtu.AbstractTendonLaw ("
                            + ", ".join(c.__name__ for c in (*TENDON_LAW_CLASSES,
                                                             DamagedCollagenTendon))
                            + f"); got {type(self.tendon).__name__}.")

    def check(self) -> MuscleTendonUnit:
        """Check both parts (see `Params.check`)."""
        return MuscleTendonUnit(self.muscle.check(), self.tendon.check())

    def with_tendon(self, tendon) -> MuscleTendonUnit:
        """The same muscle with another tendon law."""
        return MuscleTendonUnit(self.muscle, tendon)

    def fiber_width(self):
        """`h = l_opt sin(alpha_opt)` (m), constant (the constant-thickness model)."""
        return self.muscle.optimal_fiber_length() * jnp.sin(
            self.muscle.pennation_at_optimal())

    def slack_length(self):
        """Tendon slack length (m)."""
        return self.tendon.slack_length()


class ContractionResult(eqx.Module):
    """One contraction at the save times `ts`."""

    ts: Array
    """Save times (s)."""
    tendon_force: Array
    """MTU force `F_T(l_T) + eta_t l_T'` (N)."""
    fiber_length: Array
    """`l` (m)."""
    fiber_velocity: Array
    """`l'` (m/s), negative when shortening."""
    pennation: Array
    """Pennation angle (rad)."""
    tendon_length: Array
    """`l_T` (m)."""
    mtu_length: Array
    """Prescribed `l_MT` (m)."""
    activation: Array
    """Activation (-)."""
    state: Array
    """The integrated state `(l / l_opt, activation state..., tendon state...)`, last
    axis: what `solve_contraction(y0=...)` takes; for the [M12] muscle and an elastic
    tendon `(l / l_opt, n_e, n_a)` with the neural excitation `n_e`; a
    `DamagedCollagenTendon` adds its largest strain so far `eps_max` (-)."""
    num_steps: Array
    """Solver steps."""
    result: diffrax.RESULTS
    """diffrax result code."""

    def peak_force(self):
        """Largest saved `tendon_force` (N)."""
        return jnp.max(self.tendon_force, axis=-1)

    def time_to_fraction(self, fraction=0.5):
        """First time (s) the tendon force reaches `fraction` of its peak, linearly
        interpolated between save times (differentiable through the interpolation). For
        one trajectory; map over a batch with `jax.vmap`."""
        F, ts = self.tendon_force, self.ts
        target = fraction * jnp.max(F)
        i = jnp.clip(jnp.argmax(F >= target), 1, F.shape[-1] - 1)
        w = (target - F[i - 1]) / (F[i] - F[i - 1])
        return ts[i - 1] + w * (ts[i] - ts[i - 1])

    def to_xarray(self, muscles=None):
        """The contraction as an `xarray.Dataset` over `(batch..., time)`, each variable
        with its `units`; `.to_dataframe()` of it is one row per save time. `muscles`
        (e.g. `OsimMuscles.names`, one per member of a 1-D batch) names the batch axis
        `muscle`, so `ds.sel(muscle="soleus")` picks one. **Raises:** `ValueError` when
        the names do not match the batch."""
        return _xarray.contraction_to_xarray(self, muscles)

    def to_sto(self, path, muscles="muscle") -> str:
        """Write the contraction as an OpenSim `.sto` table (`tendax.mtu.write_sto`).

        Columns `/forceset/<muscle>/<output>` with OpenSim's output names and SI units:
        `tendon_force` (N), `fiber_length` (m), `fiber_velocity` (m/s),
        `pennation_angle` (rad), `tendon_length` (m), `length` (the MTU, m),
        `activation` (-).

        **Arguments:** `path`; `muscles`: the muscle's name, or one name per member of
        a 1-D batch.

        **Returns:** `path` as a string.

        **Raises:** `ValueError` when the names do not match the batch.
        """
        from .._internal._sto import write_sto

        outputs = {"tendon_force": self.tendon_force, "fiber_length": self.fiber_length,
                   "fiber_velocity": self.fiber_velocity, "pennation_angle": self.pennation,
                   "tendon_length": self.tendon_length, "length": self.mtu_length,
                   "activation": self.activation}
        lead = np.shape(self.tendon_force)[:-1]
        names = [muscles] if isinstance(muscles, str) else list(muscles)
        if (lead == () and len(names) != 1) or (lead != () and (len(lead) != 1
                                                                or len(names) != lead[0])):
            raise ValueError(f"muscles: {len(names)} name(s) for a result of batch shape "
                             f"{lead}; give one name, or one per member of a 1-D batch.")
        columns = {}
        for k, name in enumerate(names):
            for out, values in outputs.items():
                v = np.asarray(values)
                columns[f"/forceset/{name}/{out}"] = v if lead == () else v[k]
        ts = np.asarray(self.ts).reshape(-1, np.shape(self.tendon_force)[-1])[0]
        return write_sto(path, ts, columns, name="tendax contraction")


def _geometry(h, l, l_MT):
    along = jnp.sqrt(jnp.maximum(l**2 - h**2, 0.0))
    return along / l, l_MT - along


def _residual(v, A, G, c, muscle, a):
    return A * muscle.force_velocity_multiplier(v, a) + G + c * v


def _newton(A, G, c, muscle, a):
    """Root of `A f_v(v) + G + c v` for `c > 0`: Newton kept inside a sign bracket.

    `f_v` increases and `f_v(0) = 1`, so the root lies between 0 and
    `w = -(A + G)/c`; when `A > 0` also between 0 and the undamped root
    `f_v^{-1}(-G/A)` (DeGroote, Thelen). Bisection replaces a Newton step that leaves it.
    """
    w = -(A + G) / c
    v_a = muscle.undamped_fiber_velocity(-G / jnp.where(A > 0, A, 1.0), a)
    v_a = jnp.where((A > 0) & jnp.isfinite(v_a), v_a, w)
    lo = jnp.where(w < 0, jnp.maximum(w, jnp.minimum(v_a, 0.0)), 0.0)
    hi = jnp.where(w > 0, jnp.minimum(w, jnp.maximum(v_a, 0.0)), 0.0)
    tol = 4 * jnp.finfo(float).eps * (jnp.abs(lo) + jnp.abs(hi) + 1e-300)
    return bracketed_newton(
        lambda v: _residual(v, A, G, c, muscle, a),
        lambda v: A * muscle.force_velocity_multiplier_slope(v, a) + c,
        lo, hi, 0.5 * (lo + hi), tol=tol, max_iter=100)


@jax.custom_jvp
def _velocity_root(A, G, c, muscle, a):
    undamped = muscle.undamped_fiber_velocity(-G / A, a)
    return jnp.where(c > 0, _newton(A, G, jnp.where(c > 0, c, 1.0), muscle, a), undamped)


@_velocity_root.defjvp
def _velocity_root_jvp(primals, tangents):
    A, G, c, muscle, a = primals
    v = _velocity_root(A, G, c, muscle, a)
    _, de = jax.jvp(lambda *p: _residual(v, *p), primals, tangents)
    return v, -de / (A * muscle.force_velocity_multiplier_slope(v, a) + c)


def fiber_velocity_root(A, G, c, muscle, a=1.0):
    """Fiber velocity `v` (m/s) solving `A f_v(v, a) + G + c v = 0` (`docs/mtu.md#general-mtu`).

    **Arguments:** `A` (N), >= 0, the active force along the tendon; `G` (N), the
    velocity-independent rest; `c` (N s/m), >= 0, the damping; `muscle` (its `f_v`);
    `a`: activation (-), which only Thelen's `f_v` depends on.
    With `c = 0` the closed form `f_v^{-1}(-G/A)` (needs `A > 0`).

    **Returns:** `v`; derivatives by the implicit-function theorem.
    """
    return _velocity_root(A, G, c, muscle, jnp.asarray(a, dtype=float))


def split_state(muscle, y):
    """`(l / l_opt, muscle activation state, tendon state)` of a contraction state `y`."""
    n = 1 + muscle.initial_activation_state().shape[0]
    return y[0], y[1:n], y[n:]


def _state_of(unit, table, path, t, y):
    """Everything at time `t` and state `y`: `(v, cos, l_T, l_MT, F_T, a)`."""
    muscle = unit.muscle
    l_opt = muscle.optimal_fiber_length()
    x, z, w = split_state(muscle, y)
    table = table.at_state(w)  # the tendon law in its state (itself for most laws)
    l = muscle.clamp_fiber_length(x * l_opt)
    a = muscle.activation(z)
    l_MT, v_MT = path(t), path.velocity(t)
    cos, l_T = _geometry(unit.fiber_width(), l, l_MT)
    eta_t = table.damping()
    F_el = table.elastic_force(l_T, muscle.F_max)
    A, P, c_m = muscle.fiber_force_parts(a, l)
    v = _velocity_root(A * cos, P * cos - F_el - eta_t * v_MT,
                       c_m * cos + eta_t / cos, muscle, a)
    v = muscle.clamp_fiber_velocity(x * l_opt, v)
    F_T = F_el + eta_t * (v_MT - v / cos)
    return v, cos, l_T, l_MT, F_T, a


def contraction_vector_field(t, y, args):
    """Vector field of the general MTU, state `(l/l_opt, activation state, tendon state)`.
    `args = (unit, table, path, u_fn)` with `table = unit.tendon.prepare()`."""
    unit, table, path, u_fn = args
    v, cos, l_T = _state_of(unit, table, path, t, y)[:3]
    _, z, w = split_state(unit.muscle, y)
    dz = unit.muscle.activation_state_rate(u_fn(t), z)
    dw = table.state_rate(l_T, path.velocity(t) - v / cos, w)
    return jnp.concatenate([jnp.reshape(v / unit.muscle.optimal_fiber_length(), (1,)), dz,
                            dw])


def initial_fiber_length(unit, table, path, a, *, iterations=200):
    """Fiber length (m) in equilibrium at `t = 0` with a still tendon (`l_T' = 0`).

    As OpenSim's `computeInitialFiberEquilibrium`: the fiber takes the whole MTU
    velocity. Bisection on the fiber length along the tendon, between the length that
    stretches the tendon to its `longest_rising_length` (twice its slack length, or a
    damaged tendon's peak) and the one that leaves it slack; when the
    fiber's force stays below the tendon's even with the tendon slack (a damped fiber
    shortening fast at a low activation), the equilibrium lies in the slack range, and
    the bracket extends to a vanishing tendon. NaN when no length in the bracket balances
    the tendon (the solve then fails, and says why).
    """
    muscle = unit.muscle
    h = unit.fiber_width()
    l_MT, v_MT = path(0.0), path.velocity(0.0)
    l_s = table.slack_length()

    def residual(along):
        l = jnp.sqrt(along**2 + h**2)
        cos = along / l
        A, P, c_m = muscle.fiber_force_parts(a, l)
        v = v_MT * cos
        F_M = A * muscle.force_velocity_multiplier(v, a) + P + c_m * v
        return F_M * cos - table.elastic_force(l_MT - along, muscle.F_max)

    hi0 = l_MT - l_s
    lo0 = jnp.maximum(l_MT - table.longest_rising_length(), 1e-6 * hi0)
    hi0 = jnp.where(residual(hi0) < 0, l_MT * (1.0 - 1e-9), hi0)
    bracketed = (residual(lo0) <= 0) & (residual(hi0) >= 0)

    def body(_, bounds):
        lo, hi = bounds
        mid = 0.5 * (lo + hi)
        neg = residual(mid) < 0
        return jnp.where(neg, mid, lo), jnp.where(neg, hi, mid)

    lo, hi = jax.lax.fori_loop(0, iterations, body, (lo0, hi0))
    # Bisection has no useful derivative (it would differentiate the bracket's ends):
    # one Newton step from the converged, gradient-stopped length gives the
    # implicit-function-theorem derivative `-(d residual/d p) / (d residual/d along)`
    # with respect to every parameter p, and polishes the value (the OpenSim
    # cross-checks need it); a step longer than 1e-3 of the bracket is no polish (a
    # flat slope), and then only its tangent is kept.
    along0 = jax.lax.stop_gradient(0.5 * (lo + hi))
    r, dr = jax.jvp(residual, (along0,), (jnp.ones_like(along0),))
    step = r / jnp.where(dr != 0, dr, 1.0)
    polish = jnp.abs(step) <= 1e-3 * (hi0 - lo0)
    along = along0 - jnp.where(polish, step, step - jax.lax.stop_gradient(step))
    return jnp.where(bracketed, jnp.sqrt(along**2 + h**2), jnp.nan)


def _as_excitation(u, name="excitation"):
    if u is None:
        return Pulse(t_on=0.0, duration=0.5)
    if isinstance(u, Command) or callable(u):
        return u
    if isinstance(u, int | float) and not isinstance(u, bool):
        if not 0.0 <= u <= 1.0:
            raise ValueError(f"{name} must lie in [0, 1] (an excitation, -), got {u!r}.")
        return Pulse(t_on=0.0, duration=1e9, amplitude=float(u))
    if isinstance(u, tuple) and len(u) == 2:
        return Samples(*u)
    raise ValueError(f"{name} must be None (the tetanus h(t) - h(t - 0.5)), a number in [0, 1] "
                     "(a constant excitation), a tendax.muscle command (tetanus, twitch, "
                     "Ramp, Samples), samples (times, values) or a callable t -> u; got "
                     f"{u!r}.")


def _jump_ts(u_fn, path):
    parts = [x for x in (u_fn.jump_ts() if isinstance(u_fn, Command) else None,
                         path.jump_ts()) if x is not None]
    return jnp.sort(jnp.concatenate(parts)) if parts else None


def initial_state(unit, table, path, initial: str = "equilibrium", t0=0.0):
    """The state `(l / l_opt, activation state, tendon state)` a contraction starts
    from at `t0`.

    The activation state is the muscle's resting one, the tendon state the law's
    `initial_state` at the starting tendon length; the fiber length is
    `"equilibrium"`: in force equilibrium with a still tendon (`initial_fiber_length`,
    OpenSim's `computeInitialFiberEquilibrium`), or `"slack_tendon"`: the length that
    leaves the tendon at its slack length, `l = sqrt((l_MT - l_s)^2 + h^2)` (the rest
    state of the [M12 §3.3] fixed-end contraction, `l = l_o`, `x = x_o`).

    **Raises:** `ValueError` for another `initial`.
    """
    check_choice("initial", initial, INITIAL_STATES)
    muscle = unit.muscle
    z0 = muscle.initial_activation_state()
    if initial == "equilibrium":
        l0 = initial_fiber_length(unit, table, path, muscle.activation(z0))
    else:
        h = unit.fiber_width()
        l0 = jnp.sqrt((path(t0) - table.slack_length()) ** 2 + h**2)
    w0 = table.initial_state(_geometry(unit.fiber_width(), l0, path(t0))[1])
    return jnp.concatenate([jnp.reshape(l0 / muscle.optimal_fiber_length(), (1,)), z0, w0])


def solve_contraction(unit: MuscleTendonUnit, path: LengthPath, ts, t1, *, excitation=None,
                      solver=None, rtol: float = 1e-8, atol: float = 1e-10,
                      max_steps: int = 100_000, throw: bool = False, adjoint=None,
                      table_throw: bool = True, initial: str = "equilibrium", y0=None,
                      t0=0.0) -> ContractionResult:
    """The core solve of one contraction of the muscle-tendon unit (`docs/mtu.md`).

    The one MTU solve that `simulate_contraction`, `fixed_end_contraction`, the
    calibration residuals (`tendax.calibrate.MTUResiduals`), the grids and the CLI
    call. Pure and jittable, no input checks and no batching (`simulate_contraction`
    has both): prepares the tendon (the collagen law's table), takes the initial state
    (`initial_state`) and integrates `(l/l_opt, activation state, tendon state)` through
    `tendax.solvers.integrate`, with the jumps of the excitation and of the path's
    velocity handed to the step-size controller.

    **Arguments:**

    - `unit`: a `MuscleTendonUnit` (float fields as arrays, unbatched).
    - `path`: the prescribed MTU length (`FixedLength`, `Isokinetic`, `Sinusoid`,
      `SampledLength`).
    - `ts`: save times (s) in `[0, t1]`; `t1`: final time (s).
    - `excitation`: None (tetanus `h(t) - h(t - 0.5)`), a number (constant), a
      `tendax.muscle` command or a callable `t -> u`.
    - `solver`: None (`DEFAULT_SOLVER`, Kvaerno5 with full Newton stages), a method
      name (`"kvaerno3"`, `"trbdf2"`, ..., with the same Newton stages) or a diffrax
      implicit solver; `rtol`, `atol` (on the state),
      `max_steps`: as `tendax.string.simulate`.
    - `throw`: raise inside jit (diffrax's runtime error) when the solve fails.
    - `adjoint`: a diffrax adjoint; None = `RecursiveCheckpointAdjoint` (reverse mode,
      `jax.grad`); `diffrax.ForwardMode()` for `jax.jvp`/`jacfwd`.
    - `table_throw`: with `throw=True`, let a failed tendon-table solve raise (False: NaN
      table); with `throw=False` a failed table is NaN.
    - `initial`: `"equilibrium"` or `"slack_tendon"` (`initial_state`).
    - `y0`, `t0`: start from the state `y0` (as `ContractionResult.state`) at time
      `t0` instead (a segment of a multiple-shooting fit).

    **Returns:** a `ContractionResult`.

    With `throw=False` the checks of traced values (a tendon table's failure, diffrax's
    checks of the save times) are traced as NaN outputs (`runtime_checks`), so the
    program holds no host callback and JAX's persistent cache keeps it.
    """
    u_fn = _as_excitation(excitation)
    with runtime_checks(throw):
        table = unit.tendon.prepare(adjoint="reverse" if adjoint is None else adjoint,
                                    throw=table_throw)
        if y0 is None:
            y0 = initial_state(unit, table, path, initial, t0)
        # A start that is not finite (no equilibrium fiber length) would make diffrax
        # reject every step up to max_steps: solve from a placeholder instead and
        # report the start (`nonfinite_input`, NaN states).
        start_ok = jnp.all(jnp.isfinite(y0))
        ys, num_steps, result = integrate(
            contraction_vector_field, jnp.where(start_ok, y0, jnp.ones_like(y0)), t1, ts,
            (unit, table, path, u_fn), solver=make_solver(solver, preset=SOLVER_PRESET),
            rtol=rtol, atol=atol, max_steps=max_steps, dt0=1e-4, throw=throw,
            jump_ts=_jump_ts(u_fn, path), adjoint=adjoint, t0=t0,
        )
        ys = jnp.where(start_ok, ys, jnp.nan)
        result = diffrax.RESULTS.where(start_ok, result, diffrax.RESULTS.nonfinite_input)
    v, cos, l_T, l_MT, F_T, a = jax.vmap(
        lambda t, y: _state_of(unit, table, path, t, y))(ts, ys)
    return ContractionResult(
        ts=ts, tendon_force=F_T,
        fiber_length=unit.muscle.clamp_fiber_length(
            ys[:, 0] * unit.muscle.optimal_fiber_length()),
        fiber_velocity=v, pennation=jnp.arccos(jnp.clip(cos, -1.0, 1.0)), tendon_length=l_T,
        mtu_length=l_MT, activation=a, state=ys, num_steps=num_steps, result=result,
    )


#: Activation below which an undamped fiber in an undamped tendon is called passive.
PASSIVE_ACTIVATION = 1e-3


def _start_hint(res, initial: str) -> str:
    """Why a solve failed at its start: no equilibrium fiber length at `t = 0`."""
    if not np.any(np.isnan(np.asarray(res.fiber_length)[..., 0])):
        return ""
    return (f" The initial state is not finite: no fiber length balances the tendon at "
            f"t = 0 (initial={initial!r}). Check the path's first length against the "
            "muscle's optimal fiber length and the tendon's slack length (and their "
            "units), or start with initial='slack_tendon'.")


def _passive_hint(unit, res) -> str:
    """Why a solve of an undamped fiber in an undamped tendon may have failed.

    Such a fiber's velocity is the closed form `f_v^{-1}((F_T/cos - P) / A)` with
    `A = F_max a f_l`: as the activation falls toward 0 (zero excitation, a passive
    stretch) it diverges and no step size resolves it. OpenSim 4.6's explicit
    DeGroote-Fregly muscle fails the same way (measured: at t = 0.142 s of a passive
    stretch, activation 1e-6). A fiber damping `c > 0` bounds the velocity (the
    bracketed Newton solve then runs; 94 steps for the same 0.3 s stretch)."""
    a = np.asarray(res.activation, dtype=float)
    low = np.isfinite(a) & (a < PASSIVE_ACTIVATION)
    c = float(np.max(np.asarray(unit.muscle.fiber_force_parts(
        0.0, unit.muscle.optimal_fiber_length())[2])))
    if not np.any(low) or c > 0 or float(np.max(np.asarray(unit.tendon.damping()))) > 0:
        return ""
    return (f" The activation fell to {float(np.min(a[low])):.2g}: an undamped fiber in an "
            "undamped tendon has no finite velocity as the activation goes to 0 (a passive "
            "muscle; OpenSim's DeGroote-Fregly muscle fails likewise). Give the fiber "
            "damping (DeGrooteParams.beta, OpenSim's fiber_damping, e.g. 0.01), a minimum "
            "activation (DeGrooteParams.a_min, e.g. 0.01), a damped tendon, or an "
            "excitation that keeps the activation above ~0.01.")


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


class _Problem(eqx.Module):
    unit: MuscleTendonUnit
    path: LengthPath | None


def _records(x) -> int | None:
    """`M` when `x` is a path or excitation of one record per batch member, else None."""
    return x.n_records if isinstance(x, SplineLength | Samples) else None


def _record_axes(x):
    """`vmap` axes of `x` over its records: its 2-D and higher arrays (lengths, values,
    coefficients) are per member, the shared times are not."""
    if _records(x) is None:
        return None
    return jax.tree.map(lambda v: 0 if v.ndim >= 2 else None, x)


def _solve_batch(problem, shared_path, ts, t1, excitation, **settings):
    def one(q, path, u):
        path = path if q.path is None else q.path
        return solve_contraction(q.unit, path, ts, t1, excitation=u, **settings)

    m = _records(shared_path) or _records(excitation)
    if m is not None:
        # One record per member: member m runs along path record m with excitation
        # record m (the sample times are shared).
        flat = jax.tree.map(lambda v: jnp.broadcast_to(v, (m,)), problem)
        axes = (0, _record_axes(shared_path), _record_axes(excitation))
        return jax.vmap(one, in_axes=axes)(flat, shared_path, excitation)
    return map_over_batch(lambda q: one(q, shared_path, excitation), problem)


_solve_batch_jit = checked_jit(_solve_batch)


@host_checked
def simulate_contraction(unit: MuscleTendonUnit, path: LengthPath | None = None, *, t1=0.5,
                         ts=None, excitation=None, solver=None, rtol: float = 1e-8,
                         atol: float = 1e-10, max_steps: int = 100_000, throw: bool = True,
                         adjoint=None, initial: str = "equilibrium",
                         names=None) -> ContractionResult:
    """A contraction of the muscle-tendon unit, checked and batched.

    Batched fields of `unit` and `path` (one common batch shape `S`, scalars shared)
    are mapped over; every array of the result gains `S` in front.

    **Arguments:**

    - `unit`: a `MuscleTendonUnit`.
    - `path`: the prescribed MTU length; None holds it at `l_opt cos(alpha_opt) + l_s`
      (optimal fiber, slack tendon).
    - `t1`: final time (s), > 0; `ts`: save times (s) in `[0, t1]`, default 501 points.
    - `excitation`, `solver`, `rtol`, `atol`, `max_steps`, `throw`, `adjoint`,
      `initial`: as `solve_contraction`.
    - `names`: one name per member of a 1-D batch (e.g. `OsimMuscles.names`): a failed
      solve names its muscle.

    **Returns:** a `ContractionResult`.

    **Raises:** `TypeError` for a muscle or tendon of another class; `ValueError` for
    bad parameters, `t1 <= 0`, bad `ts`, an [M12] muscle with `eta_m + eta_t <= 0`;
    `SolverError` when the solve fails.
    """
    if not isinstance(unit, MuscleTendonUnit):
        raise TypeError(f"unit must be a MuscleTendonUnit, got {type(unit).__name__}.")
    unit = unit.check()
    if path is None:
        path = FixedLength(unit.muscle.l_opt * jnp.cos(unit.muscle.pennation_at_optimal())
                           + unit.slack_length())
    if not isinstance(path, LengthPath):
        raise TypeError(f"path must be a tendax.mtu LengthPath, got {type(path).__name__}.")
    return run_contraction(
        unit, path, t1=t1, ts=ts, n_ts=501, excitation=excitation, solver=solver,
        rtol=rtol, atol=atol, max_steps=max_steps, throw=throw, adjoint=adjoint,
        initial=initial, names=names, what="tendax.mtu.simulate_contraction",
        hint="that the tendon's slack (rest) length suits the muscle and the path "
             "(a tendon shorter than the slack length of the muscle it replaces starts "
             "stretched), that the path does not shorten the fiber past its minimum, and "
             "the units of the lengths")


def run_contraction(unit, path, *, t1, ts, n_ts, excitation, solver, rtol, atol, max_steps,
                    throw, adjoint, initial, what, hint, names=None,
                    excitation_name="excitation") -> ContractionResult:
    """The checked, batched solve behind `simulate_contraction` and
    `fixed_end_contraction`, for a checked `unit` and a `LengthPath`: checks the
    settings, batches, solves, raises a failure (named `what`) and warns of an
    implausible result (with `hint`)."""
    if isinstance(unit.muscle, MuscleParams):
        check_dampers(unit.muscle.eta_m, unit.tendon.damping())
    check_choice("initial", initial, INITIAL_STATES)
    t1, ts = check_save_times(t1, ts, n_ts)
    if isinstance(excitation, int | float) and not isinstance(excitation, bool):
        unit.muscle.check_constant_excitation(excitation, t1, unit.tendon.damping())
    u_fn = floats_as_arrays(_as_excitation(excitation, excitation_name))
    solver = make_solver(solver, preset=SOLVER_PRESET)
    # Sampled paths are shared by the batch (their sample axis is not a batch axis); a
    # SplineLength of M records pairs record m with member m of a batch of M.
    sampled = isinstance(path, SampledLength | SplineLength)
    shared = as_arrays(path) if sampled else None
    counts = {name: _records(x) for name, x in (("path", path), ("excitation", u_fn))
              if _records(x) is not None}
    if counts:
        if len(set(counts.values())) > 1:
            raise ValueError(f"path and excitation hold different numbers of records "
                             f"({counts['path']} and {counts['excitation']}); give one per "
                             "muscle to both.")
        shape = batch_shape(_Problem(unit, None if sampled else path))
        for name, m in counts.items():
            if shape not in ((), (m,)):
                raise ValueError(f"{name}: {m} records need a unit of one muscle or a 1-D "
                                 f"batch of {m} (one per record), got a batch of shape "
                                 f"{shape}.")
    problem = as_arrays(_Problem(unit, None if shared is not None else path))
    eager = all_concrete(problem, shared, t1, ts, u_fn, solver, adjoint)
    rtol_, atol_ = tolerance_arrays(rtol, atol)  # traced: a new tolerance, same program
    res = _solve_batch_jit(problem, shared, ts, jnp.asarray(t1, float), u_fn, solver=solver,
                           rtol=rtol_, atol=atol_, max_steps=max_steps,
                           throw=throw and not eager, adjoint=adjoint, initial=initial)
    if throw and eager:
        try:
            raise_if_failed(res.result, what=what, max_steps=max_steps, names=names)
        except SolverError as err:
            raise SolverError(str(err) + _start_hint(res, initial)
                              + _passive_hint(unit, res)) from None
    floor = (unit.muscle.minimum_fiber_length()
             if isinstance(unit.muscle, AbstractFixedWidthMuscle) else None)
    warn_if_implausible(what, force=res.tendon_force, F_max=unit.muscle.F_max,
                        tendon_length=res.tendon_length, rest_length=unit.slack_length(),
                        fiber_length=res.fiber_length, fiber_floor=floor, hint=hint)
    return res
