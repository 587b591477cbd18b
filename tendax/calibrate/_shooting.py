"""Multiple shooting and continuation for fits of oscillatory time records.

The least-squares loss of a long oscillatory record is full of local minima in a
parameter that sets the frequency: a few per cent off, the model drifts a whole cycle
out of phase over the record, and a gradient fit from there stops in a side lobe.
**Multiple shooting** (Bock & Plitt, *IFAC Proc.* 17, 1984; in the spirit of
DiffEqFlux's `multiple_shoot`) splits the record into `K` segments, starts segment
`k >= 1` from a free state `s_k` and adds the mismatch between the end of segment `k`
and `s_{k+1}` to the residuals, weighted by `1 / (continuity_tol * state scale)`.
Within a short segment the phase cannot drift far, so the loss is nearly convex in
the model parameters; continuity ties the segments into one trajectory as the fit
converges. The segment states start from the data where the state is observed (and
from a local quadratic fit of the data for its rate; the string), or from a solve at
the start parameters (the MTU); the segments are solved in one `jax.vmap`.

The shooting optimum is then polished by a plain (single-shooting) fit of the model
parameters from there, so the reported `FitResult` has the residuals, the verdict and
the Gauss--Newton covariance of the plain fit, at the optimum multiple shooting found.

**Continuation** fits the first `window` of the record, then doubles it, each fit
starting where the last one ended, up to the whole record.

Any fit of an ODE record can use both: its residual callable defines `record(data)`
(times `ts`, observations `obs` `(N, C)`, channel scales, initial state `y0`, end time
`t1`), `window(data, n)` (the first `n` samples) and, for shooting,
`segment(params, data, t0, t1, y0, ts) -> (pred, ys)` (the observed channels `(m, C)`
and the states `(m, S)` at `ts`, solved from the state `y0` at `t0`; the observation
may depend on the params) and `shooting_guess(params, data, idx)` (states `(len(idx),
S)` at the samples `idx`). `StringResiduals` and `MTUResiduals` do.
"""

from __future__ import annotations

import dataclasses
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from .._internal._params import set_fields
from ._fit import FitResult, fit, fit_weighted
from ._multistart import multistart
from ._residuals import (
    AbstractRecordResiduals,
    AbstractResiduals,
    AbstractShootingResiduals,
)

METHODS = ("single", "shooting", "continuation")

STAGE_SE_TOL = 0.1
"""Convergence of a shooting/continuation stage: Gauss--Newton step below 0.1 se."""
STAGE_XTOL = 1e-4
"""... or below 1e-4 in the unconstrained coordinates (0.01 % of a log-scaled field)."""
STAGE_STEPS = 100
"""... or at most this many iterations."""


class ShootingParams(eqx.Module):
    """The unknowns of a multiple-shooting fit: the model's params and the segment
    start states `s_k = guess_k + scale * delta_k`, `k = 1..K-1` (dimensionless
    `delta`, 0 at the guess)."""

    model: eqx.Module
    delta: Array


@dataclasses.dataclass(frozen=True)
class ShootingResiduals(AbstractResiduals):
    """Residuals of a multiple-shooting fit: the data residuals of every segment
    (`base`'s scaling) followed by the continuity residuals
    `(end of segment k - s_{k+1}) / (continuity_tol * state scale)`."""

    base: object
    continuity_tol: float = 1e-2

    @property
    def jac_mode(self):
        return self.base.jac_mode

    def states(self, sp, data):
        """Segment start states `(K, S)`: the record's `y0`, then the free states."""
        free = data["s_guess"] + data["s_scale"][None, :] * sp.delta
        return jnp.concatenate([data["y0"][None, :], free], axis=0)

    def __call__(self, sp, data):
        starts = self.states(sp, data)

        def one(t0, t1, y0, ts):
            return self.base.segment(sp.model, data["base"], t0, t1, y0, ts)

        # (K, m+1, C) observations, (K, m+1, S) states; the last save time is the end.
        preds, ys = jax.vmap(one)(data["t0"], data["t1"], starts, data["seg_ts"])
        scale = data["scale"][None, None, :]
        r_data = (preds[:, :-1] - data["obs"]) / scale * data["mask"][:, :, None]
        jump = (ys[:-1, -1] - starts[1:]) / data["s_scale"][None, :]
        return jnp.concatenate([r_data.reshape(-1), jump.reshape(-1) / self.continuity_tol])

    def residuals_and_jacobian(self, z, to_params, data, jac_mode=None):
        """Residuals and `J = dr/dz` exploiting the block structure: segment `k`
        depends on the model fields and its own start state only, so each segment is
        differentiated by `p + S` forward-mode tangents (vmapped over the segments)
        instead of `p + S (K - 1)`.

        `z` is `(model fields, delta)` in that order (as `fit_shooting` builds it);
        `to_params(z)` the `ShootingParams` it stands for.
        """
        del jac_mode  # forward-mode tangents per segment, whatever the base declares
        nd = data["s_guess"].size
        p = z.size - nd
        za, zd = z[:p], z[p:]
        sp = to_params(z)
        starts = self.states(sp, data)
        k, s_dim = starts.shape
        # ds_k/dz of the free states: elementwise (delta is of kind "real").
        e_d = jnp.concatenate([jnp.zeros(p), jnp.ones(nd)])
        dd = jax.jvp(lambda zz: to_params(zz).delta, (z,), (e_d,))[1]  # (K-1, S)
        dx = data["s_scale"][None, :] * dd  # ds_k / dz_delta_k, (K-1, S)

        def seg_jac(x0, t0, t1, ts):
            def g(a, x):
                model = to_params(jnp.concatenate([a, zd])).model
                pred, ys = self.base.segment(model, data["base"], t0, t1, x, ts)
                return pred[:-1], ys[-1]

            out, lin = jax.linearize(g, za, x0)
            ta = jnp.concatenate([jnp.eye(p), jnp.zeros((s_dim, p))])
            tx = jnp.concatenate([jnp.zeros((p, s_dim)), jnp.eye(s_dim)])
            return out, jax.vmap(lin)(ta, tx)  # (m, C), (S,); (p+S, m, C), (p+S, S)

        (pred, y_end), (dpred, dend) = jax.vmap(seg_jac)(
            starts, data["t0"], data["t1"], data["seg_ts"])
        w = data["mask"][:, :, None] / data["scale"][None, None, :]  # (K, m, C)
        r_data = (pred - data["obs"]) * w
        dobs = dpred * w[:, None]  # (K, p+S, m, C)
        m, c = r_data.shape[1:]
        one_hot = jnp.eye(k)[:, 1:]  # segment k -> free state k-1 (none for k = 0)
        dx_seg = jnp.concatenate([jnp.zeros((1, s_dim)), dx], axis=0)  # (K, S)
        j_data_a = jnp.moveaxis(dobs[:, :p], 1, -1).reshape(k * m * c, p)
        j_data_x = jnp.moveaxis(dobs[:, p:], 1, -1) * dx_seg[:, None, None, :]  # (K,m,C,S)
        j_data_d = jnp.einsum("kmcs,kj->kmcjs", j_data_x, one_hot).reshape(k * m * c, nd)
        inv = 1.0 / (data["s_scale"] * self.continuity_tol)  # (S,)
        r_jump = (y_end[:-1] - starts[1:]) * inv[None, :]  # (K-1, S)
        j_jump_a = jnp.moveaxis(dend[:-1, :p], 1, -1) * inv[None, :, None]  # (K-1,S,p)
        # d jump_k / d delta_k (k >= 1): the segment's end state by its start state.
        own = jnp.swapaxes(dend[:-1, p:], 1, 2) * dx_seg[:-1, None, :] * inv[None, :, None]
        own = jnp.einsum("kst,kj->ksjt", own, one_hot[:-1])  # (K-1, S, K-1, S)
        # d jump_k / d delta_{k+1} = -I ds_{k+1}/dz / (s_scale tol).
        nxt = jnp.einsum("ks,kj,st->ksjt", -dx * inv[None, :], jnp.eye(k - 1),
                         jnp.eye(s_dim))
        j_jump_d = (own + nxt).reshape((k - 1) * s_dim, nd)
        r = jnp.concatenate([r_data.reshape(-1), r_jump.reshape(-1)])
        jac = jnp.concatenate([
            jnp.concatenate([j_data_a, j_data_d], axis=1),
            jnp.concatenate([j_jump_a.reshape((k - 1) * s_dim, p), j_jump_d], axis=1),
        ])
        return r, jac


def segment_bounds(n: int, n_segments: int) -> np.ndarray:
    """Sample indices `b_0 = 0 < b_1 < ... < b_K = n` of `K` near-equal segments.

    **Raises:** `ValueError` unless `1 <= n_segments` and every segment gets 2 samples.
    """
    if int(n_segments) != n_segments or n_segments < 1:
        raise ValueError(f"n_segments must be an integer >= 1, got {n_segments!r}.")
    if n < 2 * n_segments:
        raise ValueError(f"{n} samples cannot make {n_segments} segments of 2 samples or "
                         "more; pass fewer segments.")
    return np.round(np.linspace(0, n, int(n_segments) + 1)).astype(int)


def shooting_data(residuals, params0, data, n_segments: int) -> dict:
    """The data pytree of `ShootingResiduals` (segment times, masks, state guesses)."""
    rec = residuals.record(data)
    ts, obs = np.asarray(rec["ts"]), np.asarray(rec["obs"])
    n, c = obs.shape
    b = segment_bounds(n, n_segments)
    k = len(b) - 1
    m = int(np.max(np.diff(b)))
    t_end = np.append(ts[b[1:-1]], float(rec["t1"]))
    seg_ts = np.empty((k, m + 1))
    mask = np.zeros((k, m))
    seg_obs = np.zeros((k, m, c))
    for j in range(k):
        idx = np.arange(b[j], b[j + 1])
        seg_ts[j, : idx.size] = ts[idx]
        seg_ts[j, idx.size :] = t_end[j]  # padding (masked) and the end state
        mask[j, : idx.size] = 1.0
        seg_obs[j, : idx.size] = obs[idx]
    guess = np.asarray(residuals.shooting_guess(params0, data, b[1:-1]), dtype=float)
    y0 = np.asarray(rec["y0"], dtype=float)
    s_scale = np.sqrt(np.mean(np.square(guess), axis=0)) if k > 1 else np.ones_like(y0)
    s_scale = np.where(s_scale > 0, s_scale, 1.0)
    t0 = np.concatenate([[0.0], ts[b[1:-1]]])
    return {
        "base": data, "seg_ts": jnp.asarray(seg_ts), "mask": jnp.asarray(mask),
        "obs": jnp.asarray(seg_obs), "scale": jnp.asarray(rec["scale"]),
        "t0": jnp.asarray(t0), "t1": jnp.asarray(t_end), "y0": jnp.asarray(y0),
        "s_guess": jnp.asarray(guess.reshape(k - 1, y0.size)),
        "s_scale": jnp.asarray(s_scale),
    }


def channel_noise(sres, sp, sd, *, n_free: int) -> np.ndarray:
    """Per-channel noise level (the channel's units) estimated from the data residuals
    of a multiple-shooting fit: the RMS misfit of each channel, with the degrees of
    freedom the fit used (its free values) taken from the sample count."""
    r = np.asarray(sres(sp, sd))
    mask = np.asarray(sd["mask"])
    k, m = mask.shape
    c = int(np.size(sd["scale"]))
    r_data = r[: k * m * c].reshape(k, m, c) * np.asarray(sd["scale"])[None, None, :]
    n = mask.sum()
    dof = max(n * c - n_free, 1.0) / c  # degrees of freedom per channel
    sigma = np.sqrt(np.sum(np.square(r_data) * mask[:, :, None], axis=(0, 1)) / dof)
    return np.where(sigma > 0, sigma, np.asarray(sd["scale"]))


NOISE_RTOL = 0.1
"""`fit_shooting` without a noise level refits once when the noise estimated from the
final residuals differs from the stage's estimate by more than this (relative)."""


def _channel_rms(res, c: int) -> np.ndarray:
    """RMS of each channel's scaled residuals of `res` `(c,)`, with the degrees of
    freedom of its free values taken from the sample count."""
    r = np.asarray(res.residuals).reshape(-1, c)
    dof = max(r.size - int(np.size(res.values)), 1) / c
    return np.sqrt(np.sum(np.square(r), axis=0) / dof)


def _stage_kwargs(kwargs):
    """Settings of an inner stage: no covariance, and looser convergence tests, since a
    stage only has to reach the basin of the optimum; the final plain fit polishes it
    to the full tolerances (measured on the 8 s string record: at the full tolerances the
    shooting stage ran its 200 steps for the last 1e-5 of `E`)."""
    out = dict(kwargs)
    out["uncertainty"] = False
    out["se_tol"] = max(out.get("se_tol", 1e-3), STAGE_SE_TOL)
    out["xtol"] = max(out.get("xtol", 1e-6), STAGE_XTOL)
    out["steps"] = min(out.get("steps", 200), STAGE_STEPS)
    return out


def fit_shooting(residuals, params0, data, *, free, method: str = "shooting",
                 n_segments: int = 8, continuity_tol: float = 1e-2, window: float = 0.125,
                 n_starts: int = 1, **kwargs) -> FitResult:
    """Fit a time record by multiple shooting or continuation, then polish by a plain fit.

    **Arguments:**

    - `residuals`: a record residual callable with the methods listed in the module
      docstring (e.g. `StringResiduals`); `params0`, `data`, `free` as `fit`.
    - `method`: `"shooting"` (multiple shooting), `"continuation"` (a growing window)
      or `"single"` (a plain `fit`/`multistart`).
    - `n_segments`: shooting segments (each needs 2 samples or more).
    - `continuity_tol`: the state jump between segments, relative to each state's
      RMS, that costs as much as a one-noise-level misfit of a sample (default 1 %: the
      noise of a 1 %-noise record; the final plain fit makes the trajectory continuous).
    - `window`: continuation: the first window as a fraction of the record.
    - `n_starts`: starts of the first stage (`multistart` when > 1).
    - `kwargs`: as `fit` (`steps`, `noise_known`, `progress`, ...).

    **Returns:** the polished `FitResult` with `method` set and the earlier stages in
    `stages`; `wall_time` covers all stages.

    **Raises:** `ValueError` for an unknown method, too many segments, a `window`
    outside `(0, 1]`, or a residual callable without the record methods.
    """
    tic = time.perf_counter()
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}.")
    ms = {k: kwargs.pop(k) for k in ("bounds", "design", "seed", "spread", "until",
                                     "parallel", "workers") if k in kwargs}
    run = {k: ms[k] for k in ("until", "parallel", "workers") if k in ms}
    design = {k: v for k, v in ms.items() if k not in run}
    if method == "single":
        if n_starts > 1:
            return multistart(residuals, params0, data, free=free, n_starts=n_starts,
                              **ms, **kwargs)
        return fit(residuals, params0, data, free=free, **kwargs)
    need = AbstractShootingResiduals if method == "shooting" else AbstractRecordResiduals
    if not isinstance(residuals, need):
        raise ValueError(f"{type(residuals).__name__} cannot be fitted by {method}: it is "
                         f"not a tendax.calibrate.{need.__name__} (the record methods "
                         "`record`, `window`" + (", `segment`, `shooting_guess`"
                                                 if method == "shooting" else "")
                         + "; see tendax.calibrate.fit_shooting).")
    free = tuple(f.strip() for f in free.split(",")) if isinstance(free, str) else tuple(free)
    stages, verdict_scale, sigma = [], None, None
    if method == "shooting":
        sd = shooting_data(residuals, params0, data, n_segments)
        noise_known = kwargs.get("noise_known", True)
        if not noise_known:
            # Without a noise level the channels are scaled by their own size (RMS), so
            # a one-noise-level misfit is ~continuity_tol, not 1: scale the data
            # residuals to the noise the continuity weight assumes (a 1 %-noise record
            # by default), or the continuity penalty outweighs the data 1/continuity_tol
            # times and the stage falls back into single shooting's side lobes
            # (measured: 20.70 MPa for a 24 MPa truth from 12 MPa).
            sd = {**sd, "scale": sd["scale"] * continuity_tol}
        sp0 = ShootingParams(model=params0, delta=jnp.zeros_like(sd["s_guess"]))
        sfree = tuple(f"model.{f}" for f in free) + ("delta",)
        kinds = {f"model.{k}": v for k, v in (kwargs.pop("kinds", None) or {}).items()}
        kinds["delta"] = "real"
        sres = ShootingResiduals(residuals, continuity_tol)
        skw = _stage_kwargs(kwargs)
        skw["noise_known"] = False
        if n_starts > 1:
            first = multistart(sres, sp0, sd, free=sfree, kinds=kinds,
                               starts=_shooting_starts(params0, free, n_starts, sp0, design),
                               **run, **skw)
        else:
            first = fit(sres, sp0, sd, free=sfree, kinds=kinds, **skw)
        stages.append(first)
        start = first.params.model
        if not noise_known and isinstance(data, dict) and "scale" in data:
            # The final fit weighs each channel by its noise, estimated from the
            # shooting stage's misfit (its segments follow the data; what is left is
            # noise), instead of by the channel's size; its verdict judges the
            # residuals in the channel's size, as any fit without a noise level (else
            # noise-free data, whose estimated "noise" is the stage's misfit, would
            # read a misfit of the polish's round-off: measured fit_ok False at the
            # exact truth, "relative RMS" 0.0131 of that estimate).
            size = np.asarray(data["scale"])
            sigma = channel_noise(sres, first.params, sd, n_free=int(np.size(first.values)))
            data = {**data, "scale": jnp.asarray(sigma)}
            verdict_scale = sigma / size
        user_kinds = {k[len("model."):]: v for k, v in kinds.items() if k != "delta"}
        if user_kinds:
            kwargs["kinds"] = user_kinds
    else:
        if not 0 < window <= 1:
            raise ValueError(f"window must be in (0, 1], got {window!r}.")
        n = len(np.asarray(residuals.record(data)["ts"]))
        start, frac = params0, float(window)
        while frac < 1:
            sub = residuals.window(data, max(int(round(frac * n)), 3))
            if n_starts > 1 and not stages:
                stage = multistart(residuals, start, sub, free=free, n_starts=n_starts,
                                   **ms, **_stage_kwargs(kwargs))
            else:
                stage = fit(residuals, start, sub, free=free, **_stage_kwargs(kwargs))
            stages.append(stage)
            start, frac = stage.params, 2 * frac
    final = fit_weighted(residuals, start, data, free=free, verdict_scale=verdict_scale,
                         **kwargs)
    if sigma is not None:
        # The stage stops loosely (STAGE_XTOL), so its misfit overstates the noise of a
        # channel the parameters move fast (measured +29 % on a 1 % channel): estimate
        # it again from the final residuals, and refit once, from the optimum, with those
        # weights when they moved more than NOISE_RTOL (feasible weighted least squares).
        new = sigma * _channel_rms(final, sigma.size)
        if np.max(np.abs(new / sigma - 1)) > NOISE_RTOL:
            sigma = new
            data = {**data, "scale": jnp.asarray(sigma)}
            final = fit_weighted(residuals, final.params, data, free=free,
                                 verdict_scale=sigma / size, **kwargs)
            sigma = sigma * _channel_rms(final, sigma.size)
    name = "multiple shooting" if method == "shooting" else "continuation"
    return dataclasses.replace(final, method=name, stages=tuple(stages), noise=sigma,
                               wall_time=time.perf_counter() - tic)


def _shooting_starts(params0, free, n_starts, sp0, ms):
    """Batched `ShootingParams` starts: the model fields from `start_design`, the
    segment states at their data guess."""
    from ._multistart import start_design
    from ._transforms import make_spec, natural_values, real_scales
    from ._transforms import pack as pack_z

    spec = make_spec(params0, free, None)
    scales = real_scales(params0, spec)
    z0 = np.asarray(pack_z(params0, spec, scales))
    zs = start_design(spec, scales, z0, n_starts, **ms)
    values = [np.asarray(natural_values(jnp.asarray(z), spec, scales)) for z in zs]
    values = np.stack(values)
    model = params0
    start = 0
    for name, size, shape in zip(spec.names, spec.sizes, spec.shapes, strict=True):
        col = values[:, start : start + size].reshape((len(zs),) + shape)
        model = set_fields(model, {name: jnp.asarray(col)})
        start += size
    delta = jnp.broadcast_to(sp0.delta, (len(zs),) + sp0.delta.shape)
    return ShootingParams(model=model, delta=delta)
