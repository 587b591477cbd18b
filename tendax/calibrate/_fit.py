"""Fitting the fields of a tendax parameter Module to data with optax.

The fit is model-agnostic: a residual function `residuals(params, data) -> array`
and the names of the free fields. Each free field is optimised in an unconstrained
coordinate chosen from its *kind* (log for positive fields, logit for fractions, a
scaled sigmoid for bounds: `_calibrate_transforms.py`), so no trial step can leave the
physical range.

The default optimiser is optax's L-BFGS with its zoom (strong-Wolfe) line search:
the problems are small (a handful of parameters), smooth and deterministic, where a
quasi-Newton method with a line search converges superlinearly and needs no learning
rate; each L-BFGS iteration costs one or two gradients through the diffrax solves.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._covariance import Uncertainty, covariance, evaluator
from ._transforms import (
    get_field,
    make_spec,
    natural_values,
    pack,
    real_scales,
    unpack,
)


@functools.lru_cache(maxsize=1)
def default_optimizer() -> optax.GradientTransformationExtraArgs:
    """`optax.lbfgs()` (memory 10, zoom line search), one cached instance so that
    repeated fits reuse the compiled step."""
    return optax.lbfgs()


# ----------------------------------------------------------------- the optimiser


def _loss(ev, z, ctx, data):
    """`loss(z) / norm` as a host callback to the compiled model, differentiable via
    the gradient the callback returns with it."""

    def call(zz):
        shapes = (jax.ShapeDtypeStruct((), jnp.float64),
                  jax.ShapeDtypeStruct(zz.shape, jnp.float64))
        return jax.pure_callback(ev.value_and_grad, shapes, zz, ctx, data,
                                 vmap_method="broadcast_all")

    @jax.custom_vjp
    def loss(zz):
        return call(zz)[0]

    def fwd(zz):
        value, grad = call(zz)
        return value, grad

    def bwd(grad, ct):
        return (ct * grad,)

    loss.defvjp(fwd, bwd)
    return loss(z)


def _uses_state_value(opt) -> bool:
    state = opt.init(jnp.zeros(1))
    return bool(optax.tree_utils.tree_get_all_with_path(state, "value")) and bool(
        optax.tree_utils.tree_get_all_with_path(state, "grad")
    )


@functools.lru_cache(maxsize=64)
def _compiled(ev, opt, batch: bool, data_batched: bool):
    """Jitted `init` and `step` of the optimiser (cached: no recompilation per fit).

    Only optax's own arithmetic is compiled here; the model runs in `ev`, compiled once.
    """
    from_state = _uses_state_value(opt)

    def value_and_grad(z, ctx, data):
        return jax.value_and_grad(lambda zz: _loss(ev, zz, ctx, data))(z)

    def init(z, ctx, data):
        state = opt.init(z)
        value, grad = value_and_grad(z, ctx, data)
        if from_state:
            state = optax.tree_utils.tree_set(state, value=value, grad=grad)
        return state, value, grad

    def step(z, state, value, grad, ctx, data, done):
        def fn(zz):
            return _loss(ev, zz, ctx, data)

        updates, new_state = opt.update(grad, state, z, value=value, grad=grad, value_fn=fn)
        new_z = optax.apply_updates(z, updates)
        if from_state:
            # L-BFGS's line search stored f and grad f at the accepted point.
            new_value = optax.tree_utils.tree_get(new_state, "value")
            new_grad = optax.tree_utils.tree_get(new_state, "grad")
        else:
            new_value, new_grad = value_and_grad(new_z, ctx, data)
        # Members that have converged stay put (multi-start and batched refits).
        keep = functools.partial(jnp.where, done)
        return jax.tree.map(keep, (z, state, value, grad),
                            (new_z, new_state, new_value, new_grad))

    if batch:
        d = 0 if data_batched else None
        init = jax.vmap(init, in_axes=(0, None, d))
        step = jax.vmap(step, in_axes=(0, 0, 0, 0, None, d, 0))
    return jax.jit(init), jax.jit(step)


@dataclasses.dataclass(frozen=True)
class FitResult:
    """The outcome of `fit` / `multistart`."""

    params: object
    """The params Module with the fitted free fields."""
    loss_history: np.ndarray
    """Loss `0.5 sum(r^2)` at the start and after every iteration, `(n_steps + 1,)`."""
    converged: bool
    """True when the gradient or relative-decrease test passed before `steps` ran out."""
    n_steps: int
    """Iterations taken."""
    free: tuple
    """The free field names."""
    values: np.ndarray
    """Fitted natural values of the free fields, flat (labels in `uncertainty.names`)."""
    uncertainty: Uncertainty | None = None
    """Gauss--Newton covariance at the fit (None for a scalar loss)."""
    start_losses: np.ndarray | None = None
    """`multistart` only: the final loss of every start."""
    best_start: int | None = None
    """`multistart` only: the index of the start that was kept."""

    @property
    def loss(self) -> float:
        """Final loss."""
        return float(self.loss_history[-1])


def _prepare(residuals, params0, free, kinds, optimizer):
    if not callable(residuals):
        raise ValueError("residuals must be a callable residuals(params, data) -> array.")
    spec = make_spec(params0, free, kinds)
    params0 = jax.tree.map(lambda x: jnp.asarray(x, dtype=float), params0)
    scales = real_scales(params0, spec)
    opt = default_optimizer() if optimizer is None else optimizer
    if not isinstance(opt, optax.GradientTransformationExtraArgs):
        opt = optax.with_extra_args_support(opt)
    return spec, params0, scales, opt


def _check_steps(steps, gtol, ftol):
    if int(steps) != steps or steps < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}.")
    if not (gtol >= 0 and ftol >= 0):
        raise ValueError(f"gtol and ftol must be >= 0, got {gtol!r}, {ftol!r}.")


def _iterate(ev, init, step, z, ctx, data, *, steps, gtol, ftol, se_tol, progress, desc):
    """Host loop: jitted steps, convergence tests, progress bar."""
    from tqdm.auto import tqdm

    # NumPy round trips keep the argument types fixed (no weak-type recompiles).
    z, state, value, grad = jax.tree.map(np.asarray, (z, *init(z, ctx, data)))
    shape = np.shape(value)
    history = [np.asarray(value)]
    done = np.zeros(shape, dtype=bool)
    converged = np.zeros(shape, dtype=bool)
    stalls = np.zeros(shape, dtype=int)
    n = 0
    with tqdm(total=int(steps), desc=desc, disable=not progress, leave=False) as bar:
        for k in range(int(steps)):
            n, old = k + 1, history[-1]
            z, state, value, grad = jax.tree.map(
                np.asarray, step(z, state, value, grad, ctx, data, done))
            v = np.asarray(value)
            g = np.max(np.abs(np.asarray(grad)), axis=-1)
            with np.errstate(invalid="ignore"):  # inf - inf for a start that failed
                decrease = old - v
                ok_se = ev.distance_se(z) <= se_tol
            ok_grad = g <= gtol * np.maximum(v, 1e-300)
            ok_f = (decrease > 0) & (decrease <= ftol * np.maximum(np.abs(old), 1e-300))
            # Three steps without any change (a line search that found nothing) end it.
            stalls = np.where(decrease == 0, stalls + 1, 0)
            new = ~done & (ok_grad | ok_f | ok_se | (v == 0))
            converged |= new
            done |= new | (stalls >= 3) | ~np.isfinite(v)
            history.append(v)
            bar.update(1)
            bar.set_postfix(loss=f"{float(np.min(v)) * float(ctx[2]):.6e}")
            if np.all(done):
                break
    return z, np.stack(history, axis=-1), converged, n


def fit(
    residuals,
    params0,
    data,
    *,
    free,
    kinds=None,
    optimizer=None,
    steps: int = 200,
    gtol: float = 1e-6,
    ftol: float = 1e-10,
    se_tol: float = 1e-3,
    uncertainty: bool = True,
    jac_mode: str | None = None,
    progress: bool = True,
) -> FitResult:
    """Fit the free fields of `params0` by minimising `0.5 sum(residuals(params, data)^2)`.

    The free fields are mapped to unconstrained coordinates by their kind (module
    docstring), the loss is normalised by its start value, and `optimizer` (default
    `optax.lbfgs()` with zoom line search) runs for at most `steps` iterations, each one
    jitted; gradients flow through the diffrax solves inside `residuals`. Converged
    when the Gauss--Newton step to the optimum is below `se_tol` standard errors
    (`gauss_newton_distance`; vector residuals), `max|d loss/dz| <= gtol * loss`, or the
    relative decrease of a step is `<= ftol`. The first test is statistical, so it
    holds however noisy the solver makes the loss at the level of `rtol`. A vector
    residual also gets the Gauss--Newton covariance (`covariance`).

    **Arguments:**

    - `residuals`: `residuals(params, data) -> array` (or a scalar loss); a module-level
      function or a hashable callable, so repeated fits reuse the compiled step.
    - `params0`: the start, any params Module (e.g. `tendax.StringParams`).
    - `data`: a pytree of arrays handed to `residuals`.
    - `free`: names of the fields to fit (`"a,b"` or a sequence; dotted for nested).
    - `kinds`: `{name: kind}` overriding the kind that follows from each field's
      declared domain (`tendax.calibrate.field_kind`).
    - `optimizer`: any optax transformation (default L-BFGS with line search).
    - `steps`: maximum iterations; `se_tol`, `gtol`, `ftol`: convergence tests.
    - `uncertainty`: compute the Gauss--Newton covariance at the fit.
    - `jac_mode`: how `J = dr/dz` is built: `"reverse"` (rows by `jax.vjp`; works
      through every tendax solve), `"forward"` (columns by `jax.linearize`; needs
      `diffrax.ForwardMode` in the solves, cheaper for a few parameters) or None (the
      residual callable's `jac_mode` attribute, else reverse).
    - `progress`: show a progress bar with the loss.

    **Returns:** a `FitResult` (fitted params, loss history, convergence flag, ...).

    **Raises:** `ValueError` for an unknown free field, a bad kind, a start outside its
    kind's domain, bad `steps`/tolerances, or a non-finite loss at the start.
    """
    _check_steps(steps, gtol, ftol)
    spec, params0, scales, opt = _prepare(residuals, params0, free, kinds, optimizer)
    z0 = pack(params0, spec, scales)
    ev = evaluator(residuals, spec, jac_mode)
    norm = _start_norm(ev, params0, scales, data, z0)
    ctx = (params0, scales, norm)
    init, step = _compiled(ev, opt, False, False)
    z, history, converged, n = _iterate(
        ev, init, step, z0, ctx, data, steps=steps, gtol=gtol, ftol=ftol, se_tol=se_tol,
        progress=progress, desc="fit",
    )
    return _result(ev, spec, params0, scales, data, z, history * float(norm),
                   bool(converged), n, uncertainty)


def _start_norm(ev, params0, scales, data, z0, batched=False):
    ctx = (params0, scales, jnp.asarray(1.0))
    if batched:
        data = jax.tree.map(lambda x: x[0], data)
    value = float(ev.value_and_grad(z0, ctx, data)[0])
    if not np.isfinite(value):
        raise ValueError(
            "the loss at the start is not finite (NaN/inf residuals); check params0, the "
            "data and the model's solver settings."
        )
    return jnp.asarray(value if value > 0 else 1.0)


def _result(ev, spec, params0, scales, data, z, history, converged, n, want_unc, **extra):
    params = unpack(z, params0, spec, scales)
    unc = None
    if want_unc and not ev.scalar_loss:
        unc = covariance(ev.residuals, params, data, free=spec.names,
                         kinds=dict(zip(spec.names, spec.kinds, strict=True)),
                         jac_mode=ev.jac_mode)
    return FitResult(
        params=params, loss_history=np.asarray(history), converged=converged, n_steps=n,
        free=spec.names, values=np.asarray(natural_values(z, spec, scales)),
        uncertainty=unc, **extra,
    )


def multistart(
    residuals,
    params0,
    data,
    *,
    free,
    n_starts: int = 8,
    spread: float = 1.0,
    seed: int = 0,
    starts=None,
    kinds=None,
    optimizer=None,
    steps: int = 200,
    gtol: float = 1e-6,
    ftol: float = 1e-10,
    se_tol: float = 1e-3,
    uncertainty: bool = True,
    jac_mode: str | None = None,
    progress: bool = True,
) -> FitResult:
    """Fit from many starts in **one** vmapped job and keep the best.

    Start 0 is `params0`; the others are `z0 + spread * N(0, 1)` in the unconstrained
    coordinates (for a positive field, `spread = 1` is a factor `e` either way), or the
    members of `starts`. All starts step together under `jax.vmap`; a converged start
    is frozen while the others finish.

    **Arguments:** as `fit`, plus

    - `n_starts`: number of random starts (ignored with `starts`).
    - `spread`, `seed`: the random starts' spread in `z` and the PRNG seed.
    - `starts`: a params Module whose free fields carry a leading batch axis `(S,)`.

    **Returns:** the `FitResult` of the best start, with `start_losses` `(S,)` and
    `best_start`.

    **Raises:** as `fit`; `ValueError` for `n_starts < 1` or a bad `starts`.
    """
    _check_steps(steps, gtol, ftol)
    spec, params0, scales, opt = _prepare(residuals, params0, free, kinds, optimizer)
    z0 = pack(params0, spec, scales)
    if starts is not None:
        zs = jax.vmap(lambda p: pack(p, spec, scales))(_batched_starts(starts, spec))
    else:
        if int(n_starts) != n_starts or n_starts < 1:
            raise ValueError(f"n_starts must be an integer >= 1, got {n_starts!r}.")
        noise = jax.random.normal(jax.random.PRNGKey(seed), (int(n_starts), z0.size))
        zs = z0[None, :] + spread * noise.at[0].set(0.0)
    ev = evaluator(residuals, spec, jac_mode)
    norm = _start_norm(ev, params0, scales, data, z0)
    ctx = (params0, scales, norm)
    init, step = _compiled(ev, opt, True, False)
    z, history, converged, n = _iterate(
        ev, init, step, zs, ctx, data, steps=steps, gtol=gtol, ftol=ftol, se_tol=se_tol,
        progress=progress, desc=f"multistart x{zs.shape[0]}",
    )
    final = np.where(np.isfinite(history[:, -1]), history[:, -1], np.inf)
    best = int(np.argmin(final))
    return _result(ev, spec, params0, scales, data, z[best], history[best] * float(norm),
                   bool(converged[best]), n, uncertainty, start_losses=final * float(norm),
                   best_start=best)


def _batched_starts(starts, spec):
    sizes = {np.shape(get_field(starts, n))[:1] for n in spec.names}
    if len(sizes) != 1 or () in sizes:
        raise ValueError("starts must give every free field one leading batch axis (S,).")
    return jax.tree.map(lambda x: jnp.asarray(x, dtype=float), starts)


def fit_batch(residuals, params0, data_batch, *, free, kinds=None, optimizer=None,
              steps: int = 200, gtol: float = 1e-6, ftol: float = 1e-10,
              se_tol: float = 1e-3, jac_mode: str | None = None, progress: bool = True):
    """Fit every member of a data batch (leading axis on every leaf) in one vmapped job.

    For refits over noise realisations or bootstrap resamples, all from `params0`.

    **Returns:** `(values, losses, converged)`: fitted natural values `(B, p)`, final
    losses `(B,)`, convergence flags `(B,)`.
    """
    _check_steps(steps, gtol, ftol)
    spec, params0, scales, opt = _prepare(residuals, params0, free, kinds, optimizer)
    z0 = pack(params0, spec, scales)
    n = {np.shape(x)[0] for x in jax.tree.leaves(data_batch)}
    if len(n) != 1:
        raise ValueError("every leaf of data_batch needs the same leading batch axis.")
    zs = jnp.broadcast_to(z0, (n.pop(), z0.size))
    ev = evaluator(residuals, spec, jac_mode)
    norm = _start_norm(ev, params0, scales, data_batch, z0, batched=True)
    init, step = _compiled(ev, opt, True, True)
    z, history, converged, _ = _iterate(
        ev, init, step, zs, (params0, scales, norm), data_batch, steps=steps, gtol=gtol,
        ftol=ftol, se_tol=se_tol, progress=progress, desc="fit batch",
    )
    values = jax.vmap(lambda zz: natural_values(zz, spec, scales))(z)
    return np.asarray(values), history[:, -1] * float(norm), converged


