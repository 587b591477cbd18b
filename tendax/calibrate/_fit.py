"""Fitting the fields of a tendax parameter Module to data with optax.

The fit is model-agnostic: a residual function `residuals(params, data) -> array`
and the names of the free fields. Each free field is optimised in an unconstrained
coordinate chosen from its *kind* (log for positive fields, logit for fractions, a
scaled sigmoid for bounds: `_calibrate_transforms.py`), so no trial step can leave the
physical range.

The default optimiser is L-BFGS (optax's `scale_by_lbfgs` direction) with a
strong-Wolfe line search: the problems are small (a handful of parameters), smooth and
deterministic, where a quasi-Newton method with a line search converges superlinearly
and needs no learning rate; each iteration costs one or two evaluations of the
residuals and their Jacobian through the diffrax solves. The loop runs on the host
(`_optimizer.py`), calling the model compiled once per problem.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .._internal._progress import progress_bar
from ._covariance import Uncertainty, covariance, evaluator, host_arrays
from ._optimizer import drive, has_own_line_search, member, thread_evaluator
from ._residuals import as_residuals
from ._transforms import (
    make_spec,
    natural_values,
    pack,
    real_scales,
    unpack,
)
from ._verdict import Verdict, fit_verdict


def default_optimizer(memory_size: int = 10) -> optax.GradientTransformation:
    """L-BFGS without its own line search: `optax.lbfgs(memory_size, linesearch=None)`,
    whose update is the quasi-Newton direction; `fit` chooses the step along it by a
    strong-Wolfe line search on the host (`line_search=True`, the default with
    `optimizer=None`). Cached, so repeated fits reuse the jitted update.

    **Raises:** `ValueError` for a `memory_size` that is not an integer >= 1.
    """
    if int(memory_size) != memory_size or memory_size < 1:
        raise ValueError(f"memory_size must be an integer >= 1, got {memory_size!r}.")
    return _lbfgs(int(memory_size))


@functools.lru_cache(maxsize=8)
def _lbfgs(memory_size):
    return optax.lbfgs(memory_size=memory_size, linesearch=None)


STOP_REASONS = {
    "gradient": "gradient below gtol",
    "step_se": "Gauss-Newton step below se_tol standard errors",
    "step": "Gauss-Newton step below xtol",
    "ftol": "relative decrease below ftol",
    "exact": "loss reached zero",
    "stall": "no decrease along L-BFGS, Gauss-Newton or steepest descent",
    "nonfinite": "loss not finite",
    "max_steps": "ran out of steps",
    "skipped": "not run to the end: another start was fit_ok first (until='fit_ok')",
    "joined": "stopped on its way to the optimum of a start that had converged there",
}
"""Why a fit stopped: the key of `FitResult.stop_reason` and its meaning. The first five
are stationary points (`converged`)."""


@dataclasses.dataclass(frozen=True)
class FitResult:
    """The outcome of `fit` / `multistart`.

    Two separate questions: `converged` (did the optimiser stop at a stationary point?)
    and `fit_ok` (do the residuals there look like the noise? `verdict`). A local
    minimum of an oscillatory record is converged but not `fit_ok`.
    """

    params: object
    """The params Module with the fitted free fields."""
    loss_history: np.ndarray
    """Loss `0.5 sum(r^2)` at the start and after every iteration, `(n_steps + 1,)`."""
    converged: bool
    """True when the optimiser stopped at a stationary point (`stop_reason` one of the
    stationary tests of `STOP_REASONS`) before `steps` ran out."""
    n_steps: int
    """Iterations taken."""
    free: tuple
    """The free field names."""
    values: np.ndarray
    """Fitted natural values of the free fields, flat (labels in `uncertainty.names`)."""
    uncertainty: Uncertainty | None = None
    """Gauss--Newton covariance at the fit (None for a scalar loss)."""
    start_losses: np.ndarray | None = None
    """`multistart` only: the final loss of every start (NaN: skipped)."""
    best_start: int | None = None
    """`multistart` only: the index of the start that was kept."""
    verdict: Verdict | None = None
    """Goodness of fit at the result (`tendax.calibrate.fit_verdict`; None for a
    scalar loss)."""
    stop_reason: str = ""
    """Key of `STOP_REASONS`: which test ended the iterations."""
    wall_time: float = float("nan")
    """Seconds the fit took (compilation included)."""
    time_per_start: float | None = None
    """`multistart` only: `wall_time / n_starts`."""
    start_values: np.ndarray | None = None
    """`multistart` only: natural values of the free fields at every start `(S, p)`."""
    start_reasons: np.ndarray | None = None
    """`multistart` only: the `STOP_REASONS` key of every start `(S,)` (`"skipped"`:
    not run to its end, `until="fit_ok"`)."""
    method: str = "single shooting"
    """How the record was fitted: `"single shooting"`, `"multiple shooting"` or
    `"continuation"` (`tendax.calibrate.fit_shooting`)."""
    stages: tuple = ()
    """Multiple shooting / continuation: the `FitResult` of every stage before the
    final one."""
    residuals: np.ndarray | None = None
    """The scaled residuals at the fit `(n,)` (None for a scalar loss)."""
    noise: np.ndarray | None = None
    """Multiple shooting without a stated noise level: the noise sd of every channel
    `(C,)` (the channel's units), estimated from the shooting stage's misfit, by which
    the final fit weighed the channels; None otherwise."""

    @property
    def loss(self) -> float:
        """Final loss."""
        return float(self.loss_history[-1])

    @property
    def fit_ok(self) -> bool:
        """The residuals are consistent with the noise (`verdict.fit_ok`); False when
        there is no verdict (a scalar loss)."""
        return bool(self.verdict is not None and self.verdict.fit_ok)

    def summary(self) -> str:
        """Parameters with uncertainty, the convergence test that stopped the fit and
        the goodness-of-fit verdict, as text."""
        lines = []
        if self.uncertainty is not None:
            lines.append(self.uncertainty.summary())
        else:
            lines += [f"{n} = {v:.6g}" for n, v in zip(self.free, self.values, strict=False)]
        lines.append(f"{self.method}: converged: {self.converged} after {self.n_steps} "
                     f"iterations ({STOP_REASONS.get(self.stop_reason, self.stop_reason)}), "
                     f"loss {self.loss:.6g} (start {float(self.loss_history[0]):.6g})")
        if self.noise is not None:
            lines.append("noise sd estimated per channel: "
                         + ", ".join(f"{v:.3g}" for v in np.ravel(self.noise)))
        if self.verdict is not None:
            lines.append(self.verdict.summary())
        return "\n".join(lines)


def _prepare(residuals, params0, free, kinds, optimizer, line_search):
    if not callable(residuals):
        raise ValueError("residuals must be a callable residuals(params, data) -> array.")
    spec = make_spec(params0, free, kinds)
    params0 = jax.tree.map(lambda x: jnp.asarray(x, dtype=float), params0)
    scales = real_scales(params0, spec)
    opt = default_optimizer() if optimizer is None else optimizer
    if has_own_line_search(opt):
        raise ValueError(
            "this optimizer runs its own line search (optax.lbfgs() with its zoom line "
            "search, or scale_by_zoom/backtracking_linesearch), which would call the "
            "model from inside a compiled program; tendax runs the line search on the "
            "host: pass optimizer=None (L-BFGS), "
            "tendax.calibrate.default_optimizer(memory_size=...), or "
            "optax.lbfgs(linesearch=None).")
    if line_search is None:
        line_search = optimizer is None
    return spec, params0, scales, opt, bool(line_search)


def _check_steps(steps, gtol, ftol):
    if int(steps) != steps or steps < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}.")
    if not (gtol >= 0 and ftol >= 0):
        raise ValueError(f"gtol and ftol must be >= 0, got {gtol!r}, {ftol!r}.")


def fit(
    residuals,
    params0,
    data,
    *,
    free,
    kinds=None,
    optimizer=None,
    line_search: bool | None = None,
    steps: int = 200,
    gtol: float = 1e-6,
    ftol: float = 1e-10,
    se_tol: float = 1e-3,
    xtol: float = 1e-6,
    uncertainty: bool = True,
    jac_mode: str | None = None,
    noise_known: bool = False,
    progress: bool | None = None,
) -> FitResult:
    """Fit the free fields of `params0` by minimising `0.5 sum(residuals(params, data)^2)`.

    The free fields are mapped to unconstrained coordinates by their kind (module
    docstring), the loss is normalised by its start value, and `optimizer` (default
    L-BFGS with a strong-Wolfe line search) runs for at most `steps` iterations;
    gradients flow through the diffrax solves inside `residuals`, compiled once.

    Converged (a stationary point) when the Gauss--Newton step to the optimum is below
    `se_tol` standard errors (`gauss_newton`; vector residuals) or below `xtol`
    in the unconstrained coordinates (a relative change `xtol` of a log-scaled field:
    the test that holds on noise-free data, where the standard errors are the solver's
    round-off), `max|d loss/dz| <= gtol * loss`, or the relative decrease of a step is
    `<= ftol`. Whether the residuals there are consistent with the noise is a separate
    question, answered by `FitResult.verdict` / `FitResult.fit_ok`. A vector residual
    also gets the Gauss--Newton covariance (`covariance`).

    **Arguments:**

    - `residuals`: `residuals(params, data) -> array` (or a scalar loss); a module-level
      function or a hashable callable, so repeated fits reuse the compiled model. It may
      define `n_channels` (channels interleaved in the residual vector, for the runs
      test) and `observed(data)` (the scaled observations, for `R^2`).
    - `params0`: the start, any params Module (e.g. `tendax.StringParams`).
    - `data`: a pytree of arrays handed to `residuals`.
    - `free`: names of the fields to fit (`"a,b"` or a sequence; dotted for nested).
    - `kinds`: `{name: kind}` overriding the kind that follows from each field's
      declared domain (`tendax.calibrate.field_kind`).
    - `optimizer`: an optax transformation whose update is the step (`optax.adam(...)`)
      or, with `line_search=True`, a search direction (default: L-BFGS,
      `default_optimizer()`). Transformations with their own line search
      (`optax.lbfgs()`) are refused: the line search runs on the host.
    - `line_search`: choose the step along the optimizer's update by a strong-Wolfe
      line search (default: True for `optimizer=None`, else False).
    - `steps`: maximum iterations; `se_tol`, `xtol`, `gtol`, `ftol`: convergence tests.
    - `uncertainty`: compute the Gauss--Newton covariance at the fit.
    - `jac_mode`: how `J = dr/dz` is built: `"reverse"` (rows by `jax.vjp`; works
      through every tendax solve), `"forward"` (columns by `jax.linearize`; needs
      `diffrax.ForwardMode` in the solves, cheaper for a few parameters) or None (the
      residual callable's `jac_mode` attribute, else reverse).
    - `noise_known`: the residuals are divided by the data's noise level, so the
      verdict uses a chi-square test (else the relative RMS).
    - `progress`: progress bar: None (auto: notebook or terminal), True, False.

    **Returns:** a `FitResult` (fitted params, loss history, `converged`, `verdict`,
    ...).

    **Raises:** `ValueError` for an unknown free field, a bad kind, a start outside its
    kind's domain, bad `steps`/tolerances, an optimizer with its own line search, or a
    non-finite loss at the start.
    """
    return fit_weighted(residuals, params0, data, free=free, kinds=kinds,
                        optimizer=optimizer, line_search=line_search, steps=steps,
                        gtol=gtol, ftol=ftol, se_tol=se_tol, xtol=xtol,
                        uncertainty=uncertainty, jac_mode=jac_mode,
                        noise_known=noise_known, progress=progress)


def fit_weighted(residuals, params0, data, *, free, verdict_scale=None, kinds=None,
                 optimizer=None, line_search=None, steps=200, gtol=1e-6, ftol=1e-10,
                 se_tol=1e-3, xtol=1e-6, uncertainty=True, jac_mode=None,
                 noise_known=False, progress=None) -> FitResult:
    """`fit`, whose verdict judges the residuals multiplied by `verdict_scale` `(C,)`
    per channel (None: as they are).

    A record fitted with each channel weighted by its estimated noise
    (`fit_shooting` without a noise level) is judged in the units of the channel's
    RMS, as every fit without a stated noise level is: its relative RMS is then the
    relative RMS, and an exact fit of noise-free data reads exact, not a misfit of the
    solver's round-off.
    """
    tic = time.perf_counter()
    _check_steps(steps, gtol, ftol)
    spec, params0, scales, opt, search = _prepare(residuals, params0, free, kinds,
                                                  optimizer, line_search)
    z0 = pack(params0, spec, scales)
    ev = evaluator(residuals, spec, jac_mode)
    ctx, start = _normalised(ev, z0, params0, scales, data)
    with progress_bar(steps, "fit", progress, leave=False) as bar:
        def on_iteration(value):
            bar.update(1)
            bar.set_postfix(loss=f"{value * float(ctx[2]):.6e}")

        gen = member(start, opt, line_search_on=search, steps=steps, gtol=gtol, ftol=ftol,
                     se_tol=se_tol, xtol=xtol, on_iteration=on_iteration)
        data_h, ctx_h = host_arrays(data), host_arrays(ctx)
        (out,) = drive([gen], thread_evaluator(lambda i, z: ev.point(z, ctx_h, data_h), 1))
    verdict = None
    if verdict_scale is not None and out.point.r is not None:
        c = np.size(verdict_scale)
        r = np.asarray(out.point.r).reshape(-1, c) * np.asarray(verdict_scale)[None, :]
        verdict = verdict_of(ev.residuals, unpack(out.point.z, params0, spec, scales),
                             data, r.reshape(-1), out.point.z.size, noise_known,
                             observed_scale=verdict_scale)
    return _result(ev, spec, params0, scales, data, out, float(ctx[2]), uncertainty,
                   noise_known, tic, verdict=verdict)


def _normalised(ev, z0, params0, scales, data):
    """The start's `Point` and the loss normalisation `ctx = (params0, scales, norm)`,
    `norm` the loss at `z0` (1 when it is 0), the `Point` rescaled by it.

    **Raises:** `ValueError` when the loss at the start is not finite.
    """
    start = ev.point(np.asarray(z0), host_arrays((params0, scales, np.asarray(1.0))),
                     host_arrays(data))
    if not np.isfinite(start.value):
        raise ValueError(
            "the loss at the start is not finite (NaN/inf residuals); check params0, the "
            "data and the model's solver settings."
        )
    norm = start.value if start.value > 0 else 1.0
    ctx = (params0, scales, np.asarray(norm))
    return ctx, dataclasses.replace(start, value=start.value / norm, grad=start.grad / norm)


def verdict_of(residuals, params, data, r, p, noise_known, observed_scale=None) -> Verdict:
    """`fit_verdict` of residuals `r` at `params`, with the residuals' `observed(data)`
    (multiplied by `observed_scale` per channel, as `r` was) and `n_channels`
    (`AbstractResiduals`)."""
    residuals = as_residuals(residuals)
    observed = residuals.observed(data)
    observed = None if observed is None else np.asarray(observed)
    if observed is not None and observed_scale is not None:
        c = np.size(observed_scale)
        observed = (observed.reshape(-1, c) * np.asarray(observed_scale)[None, :]).reshape(-1)
    return fit_verdict(r, p, noise_known=noise_known, observed=observed,
                       n_channels=int(residuals.n_channels))


def _result(ev, spec, params0, scales, data, out, norm, want_unc, noise_known, tic,
            verdict=None, **extra):
    """The `FitResult` of a member's `MemberResult` `out` (loss in natural units)."""
    z = out.point.z
    params = unpack(z, params0, spec, scales)
    unc = None
    if out.point.r is not None:
        if verdict is None:
            verdict = verdict_of(ev.residuals, params, data, out.point.r, z.size,
                                 noise_known)
        if want_unc:
            unc = covariance(ev.residuals, params, data, free=spec.names,
                             kinds=dict(zip(spec.names, spec.kinds, strict=True)),
                             jac_mode=ev.jac_mode)
    extra.setdefault("stop_reason", out.reason)
    return FitResult(
        params=params, loss_history=np.asarray(out.history) * norm,
        converged=out.converged, n_steps=out.n_steps, free=spec.names,
        values=np.asarray(natural_values(z, spec, scales)), uncertainty=unc,
        verdict=verdict, wall_time=time.perf_counter() - tic,
        residuals=None if out.point.r is None else np.asarray(out.point.r), **extra,
    )
