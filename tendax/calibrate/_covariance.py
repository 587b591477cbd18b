"""Gauss--Newton (Laplace) covariance of fitted parameters for `tendax.calibrate`.

Near a least-squares optimum `r(z) ~ r(z*) + J dz`, so the estimate is Gaussian with
`Cov_z = sigma^2 (J^T J)^-1` (e.g. Bates & Watts, *Nonlinear Regression Analysis*,
1988, §2.3); the delta method carries it to natural units.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import threading

import jax
import jax.numpy as jnp
import numpy as np

from .._internal._errors import runtime_checks
from ._optimizer import Point
from ._residuals import as_residuals
from ._transforms import make_spec, natural_values, pack, real_scales, unpack


@dataclasses.dataclass(frozen=True)
class Uncertainty:
    """Gauss--Newton (Laplace) uncertainty of fitted parameters, natural units."""

    names: list
    """One label per scalar free parameter."""
    values: np.ndarray
    """Fitted values `(p,)`."""
    stderr: np.ndarray
    """Standard errors `(p,)` (inf where the data do not constrain the parameter)."""
    cov: np.ndarray
    """Covariance `(p, p)`."""
    corr: np.ndarray
    """Correlation matrix `(p, p)`."""
    sigma2: float
    """Residual variance used (RSS / (n - p) unless given)."""
    n: int
    """Number of residuals."""
    dof: int
    """Degrees of freedom `n - p`."""
    singular_values: np.ndarray
    """Singular values of `J` in the unconstrained coordinates, descending."""
    rel_stderr: np.ndarray
    """Standard error of `log|x|` for positive/negative kinds (relative error), NaN
    for the others."""

    @property
    def condition(self) -> float:
        """`s_max / s_min` of the Jacobian: large means a poorly identified direction."""
        s = self.singular_values
        return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")

    def unidentified(self, rel: float = 1.0) -> list:
        """Names whose relative standard error exceeds `rel` (100 % by default), or
        whose |correlation| with another parameter exceeds 0.99."""
        out = []
        for i, name in enumerate(self.names):
            big = self.rel_stderr[i] > rel if np.isfinite(self.rel_stderr[i]) else False
            others = np.delete(np.abs(self.corr[i]), i)
            if big or not np.isfinite(self.stderr[i]) or np.any(others > 0.99):
                out.append(name)
        return out

    def summary(self) -> str:
        """A text table: value, standard error, relative error, correlations."""
        head = f"{'parameter':>12} {'value':>13} {'std err':>11} {'rel':>8}  corr"
        lines = [head]
        for i, name in enumerate(self.names):
            rel = abs(self.stderr[i] / self.values[i]) if self.values[i] else np.nan
            corr = " ".join(f"{c:+.2f}" for c in self.corr[i])
            lines.append(f"{name:>12} {self.values[i]:13.6g} {self.stderr[i]:11.3g} "
                         f"{rel:8.2%}  {corr}")
        lines.append(f"sigma^2 = {self.sigma2:.4g}, n = {self.n}, dof = {self.dof}, "
                     f"cond(J) = {self.condition:.3g}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready dictionary."""
        return {
            "names": list(self.names), "values": self.values.tolist(),
            "stderr": [float(v) if np.isfinite(v) else None for v in self.stderr],
            "corr": np.where(np.isfinite(self.corr), self.corr, 0.0).tolist(),
            "sigma2": self.sigma2, "n": self.n, "dof": self.dof,
            "condition": self.condition if np.isfinite(self.condition) else None,
            "unidentified": self.unidentified(),
        }


def covariance_from_jacobian(r, jac_z, dxdz, values, names, *, log_scale, sigma2=None):
    """`Uncertainty` from residuals `r (n,)`, `J = dr/dz (n, p)` and `dx/dz (p,)`.

    `Cov_z = sigma^2 V diag(1/s^2) V^T` from the SVD `J = U S V^T`; a singular value
    below `p * eps * s_max` is a direction the data do not see, and every parameter
    with weight on it gets an infinite standard error. Delta method:
    `Cov_x = D Cov_z D`, `D = diag(dx/dz)`.
    """
    n, p = jac_z.shape
    if n <= p:
        raise ValueError(f"need more residuals than free parameters, got n={n}, p={p}.")
    rss = float(np.sum(np.square(r)))
    s2 = rss / (n - p) if sigma2 is None else float(sigma2)
    _, s, vt = np.linalg.svd(jac_z, full_matrices=False)
    null = s <= p * np.finfo(float).eps * max(s[0], 1e-300)
    inv_s2 = np.where(null, 0.0, 1.0 / np.where(null, 1.0, s) ** 2)
    cov_z = s2 * (vt.T * inv_s2) @ vt
    lost = np.any(np.abs(vt[null]) > 1e-8, axis=0) if np.any(null) else np.zeros(p, bool)
    var_z = np.where(lost, np.inf, np.diag(cov_z))
    cov = cov_z * np.outer(dxdz, dxdz)
    stderr = np.where(lost, np.inf, np.sqrt(np.abs(np.diag(cov))))
    with np.errstate(invalid="ignore", divide="ignore"):
        sd_z = np.sqrt(np.abs(np.diag(cov_z)))
        corr = np.where(np.outer(lost, lost) | lost[:, None] | lost[None, :], np.nan,
                        cov_z / np.outer(sd_z, sd_z))
    rel = np.where(np.asarray(log_scale), np.sqrt(var_z), np.nan)
    return Uncertainty(
        names=list(names), values=np.asarray(values, dtype=float), stderr=stderr,
        cov=cov, corr=corr, sigma2=s2, n=n, dof=n - p, singular_values=s,
        rel_stderr=rel,
    )


def host_arrays(tree):
    """Every leaf as a NumPy array: the callbacks hand NumPy arrays to the compiled
    model, so direct calls must too, or weak-typed JAX scalars would recompile it."""
    return jax.tree.map(np.asarray, tree)


class _QuietLog(logging.Filter):
    """Drops the log records of failed host callbacks while a model evaluation that
    may fail is running (equinox raises through `jax.pure_callback`, which logs every
    failure in full; the failure is handled, as an infinite loss)."""

    def __init__(self):
        super().__init__()
        self.depth, self.lock = 0, threading.Lock()

    def filter(self, record):
        return self.depth == 0


_QUIET = _QuietLog()


class _quiet_callback_log:
    # The filter sits on jax's callback logger only while an evaluation runs: importing
    # tendax.calibrate changes no process-wide logging.
    def __enter__(self):
        with _QUIET.lock:
            if _QUIET.depth == 0:
                logging.getLogger("jax._src.callback").addFilter(_QUIET)
            _QUIET.depth += 1

    def __exit__(self, *exc):
        with _QUIET.lock:
            _QUIET.depth -= 1
            if _QUIET.depth == 0:
                logging.getLogger("jax._src.callback").removeFilter(_QUIET)


class Evaluator:
    """The compiled residuals and Jacobian of one problem, shared by fit and covariance.

    `rj(z, ctx, data) -> (r, J)`: residuals `(n,)` and `J = dr/dz` `(n, p)` in one
    trace of the model (`jax.vjp` rows for `"reverse"`, `jax.linearize` columns for
    `"forward"`); for a scalar loss `r` is the loss `()` and `J` its gradient `(p,)`.
    The optimiser (`_optimizer.py`) calls it from the host, from several threads in a
    multistart, so each model is traced and compiled once per problem however many
    places need it.
    """

    def __init__(self, residuals, spec, jac_mode):
        self.residuals, self.jac_mode = residuals, jac_mode
        def rj(z, ctx, data):
            # Traced once and called from the host, which reads the loss: the checks of
            # traced values give NaN there instead of a host callback, so the compiled
            # program is callback-free and the persistent cache can store it.
            with runtime_checks(False):
                return residuals_and_jacobian(z, ctx, data)

        def residuals_and_jacobian(z, ctx, data):
            params0, scales = ctx[0], ctx[1]
            # `AbstractResiduals.residuals_and_jacobian`: generic, or the residual's own
            # structured J (multiple shooting's block-sparse one).
            return residuals.residuals_and_jacobian(
                z, lambda zz: unpack(zz, params0, spec, scales), data, jac_mode)

        self._jits = (jax.jit(rj), jax.jit(jax.vmap(rj)))
        self._compiled = {}
        self._lock = threading.Lock()

    def rj(self, z, ctx, data, *, batched=False):
        """`(r, J)` from the executable compiled for these shapes (ahead of time, once
        per shape, shared by the threads of a multistart)."""
        args = host_arrays((z, ctx, data))
        leaves, treedef = jax.tree.flatten(args)
        key = (batched, treedef, tuple((x.shape, x.dtype) for x in leaves))
        with self._lock:  # threads of a multistart must not compile it twice
            exe = self._compiled.get(key)
            if exe is None:
                # Lowering may trace parts of the program again (derivative rules):
                # under the same NaN mode as `rj` itself, so it stays callback-free.
                with runtime_checks(False):
                    lowered = self._jits[batched].lower(*args)
                exe = self._compiled[key] = lowered.compile()
        return exe(*args)

    def _safe_rj(self, z, ctx, data):
        """`rj`, where a model that raises at run time (e.g. a Newton solve inside the ODE
        solver meeting NaN at an extreme trial point) reads as NaN residuals: the line
        search then rejects the point and shrinks the step. A failing batch is redone
        member by member so one bad start does not stall the others."""
        batched = np.ndim(z) == 2
        try:
            with _quiet_callback_log():
                return tuple(np.asarray(a) for a in self.rj(z, ctx, data, batched=batched))
        except Exception:  # noqa: BLE001 - any runtime failure of the model
            if not batched:
                shape = jax.eval_shape(self._jits[0], *host_arrays((z, ctx, data)))
                return tuple(np.full(s.shape, np.nan) for s in shape)
        members = [self._safe_rj(*jax.tree.map(lambda x, i=i: x[i], (z, ctx, data)))
                   for i in range(np.shape(z)[0])]
        return tuple(np.stack(a) for a in zip(*members, strict=True))

    def point(self, z, ctx, data):
        """The `Point` at `z` `(p,)`: loss `0.5 |r|^2 / norm` (`norm = ctx[2]`), its
        gradient `J^T r / norm`, the residuals and the Gauss--Newton measures; a model
        that fails or gives non-finite values reads as loss `inf`, gradient 0."""
        r, jac = self._safe_rj(z, ctx, data)
        return self._to_point(z, r, jac, np.asarray(ctx[2]))

    def points(self, z, ctx, data):
        """`Point`s of a batch `z` `(B, p)` from the vmapped executable (`ctx` and
        `data` carry the batch axis too)."""
        r, jac = self._safe_rj(z, ctx, data)
        norm = np.asarray(ctx[2])
        return [self._to_point(z[i], r[i], jac[i], norm[i]) for i in range(np.shape(z)[0])]

    def _to_point(self, z, r, jac, norm):
        z = np.array(z, dtype=float)
        if jac.ndim == 1 and r.ndim == 0:  # a scalar loss and its gradient
            value, grad, res = float(r), np.asarray(jac), None
            dist, step, target, se = np.nan, np.nan, None, None
        else:
            value = 0.5 * float(np.sum(np.square(r)))
            grad, res = jac.T @ r, np.asarray(r)
        if not (np.isfinite(value) and np.all(np.isfinite(grad))):
            return Point(z, np.inf, np.zeros_like(z), res)
        if res is not None:
            dist, step, target, se = gauss_newton(z, r, jac)
        return Point(z, value / float(norm), grad / float(norm), res, dist, step, target, se)


def gauss_newton(z, r, jac):
    """The Gauss--Newton step at `z` and what it says, from one SVD of `J`.

    The step `dz = J^+ r` (the optimum is near `z - dz`; `J^+` the pseudo-inverse, with
    lstsq's cutoff for small singular values) gives:

    - `distance`: its length in standard errors (Mahalanobis norm),
      `m^2 = dz^T (J^T J) dz / s^2 = (n - p) |P r|^2 / |r|^2` with `s^2 = |r|^2 / (n - p)`
      and `P` the projection on the columns of `J` (NaN for `n <= p`; 0 for `r = 0`);
    - `step`: `max |dz|` (unconstrained coordinates: a relative change of a log-scaled
      field);
    - `target`: `z - dz`, and `stderr`: `sqrt(diag(s^2 (J^T J)^-1))` in `z`; both None
      when `J` is rank-deficient (condition above 1e12) or `n <= p`.

    **Returns:** `(distance, step, target, stderr)`; NaN, NaN, None, None for non-finite
    input.
    """
    r, jac = np.asarray(r, dtype=float), np.asarray(jac, dtype=float)
    if not (np.all(np.isfinite(jac)) and np.all(np.isfinite(r))):
        return np.nan, np.nan, None, None
    n, p = jac.shape
    u, sv, vt = np.linalg.svd(jac, full_matrices=False)
    keep = sv > np.finfo(float).eps * max(n, p) * (sv[0] if sv.size else 0.0)
    ur = u.T @ r
    dz = vt[keep].T @ (ur[keep] / sv[keep])
    step = float(np.max(np.abs(dz), initial=0.0))
    rr = float(r @ r)
    if n <= p:
        return np.nan, step, None, None
    distance = 0.0 if rr == 0 else float(np.sqrt((n - p) * float(ur[keep] @ ur[keep]) / rr))
    if not (sv.size and sv[-1] > 1e-12 * sv[0]):
        return distance, step, None, None
    stderr = np.sqrt(rr / (n - p) * np.sum((vt.T / sv) ** 2, axis=1))
    return distance, step, np.asarray(z, dtype=float) - dz, stderr


def evaluator(residuals, spec, jac_mode: str | None) -> Evaluator:
    """The cached `Evaluator` of a problem; `jac_mode=None` takes the residual's own
    `jac_mode` attribute (the ready-made fits set `"forward"`), else `"reverse"`."""
    residuals = as_residuals(residuals)
    if jac_mode is None:
        jac_mode = residuals.jac_mode
    return _evaluator(residuals, spec, jac_mode)


@functools.lru_cache(maxsize=64)
def _evaluator(residuals, spec, jac_mode: str) -> Evaluator:
    if jac_mode not in ("reverse", "forward"):
        raise ValueError(f"jac_mode must be 'reverse' or 'forward', got {jac_mode!r}.")
    return Evaluator(residuals, spec, jac_mode)


def covariance(residuals, params, data, *, free, kinds=None, sigma2=None,
               jac_mode: str | None = None) -> Uncertainty:
    """Gauss--Newton (Laplace) covariance of the free fields at `params`.

    `J = d r / d z` at the fit (unconstrained coordinates, `jax.jacrev` or
    `jax.jacfwd`), `Cov_z = sigma^2 (J^T J)^-1` with `sigma^2 = RSS / (n - p)` unless
    given (pass `sigma2=1` for residuals already divided by the noise level), then
    the delta method `Cov_x = D Cov_z D`, `D = diag(dx/dz)`, gives natural units.

    **Arguments:** `residuals`, `params` (the fit), `data`, `free`, `kinds` as `fit`;
    `sigma2` the residual variance (estimated if None); `jac_mode`
    `"reverse"`/`"forward"`/None (the residual's `jac_mode` attribute, else reverse).

    **Returns:** an `Uncertainty` (standard errors, correlations, identifiability).

    **Raises:** `ValueError` for fewer residuals than free parameters or a bad
    `jac_mode`.
    """
    spec = make_spec(params, free, kinds)
    params = jax.tree.map(lambda x: jnp.asarray(x, dtype=float), params)
    scales = real_scales(params, spec)
    z = pack(params, spec, scales)
    r, jac_z = evaluator(residuals, spec, jac_mode).rj(z, (params, scales, jnp.asarray(1.0)), data)
    if jnp.ndim(r) == 0:
        raise ValueError("covariance needs a vector of residuals, not a scalar loss.")
    dxdz = jax.jvp(lambda zz: natural_values(zz, spec, scales), (z,), (jnp.ones_like(z),))[1]
    return covariance_from_jacobian(
        np.asarray(r), np.asarray(jac_z), np.asarray(dxdz),
        np.asarray(natural_values(z, spec, scales)), spec.labels(),
        log_scale=[k in ("positive", "negative")
                   for k, size in zip(spec.kinds, spec.sizes, strict=True)
                   for _ in range(size)],
        sigma2=sigma2,
    )
