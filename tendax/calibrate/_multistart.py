"""Many fits in one job: `multistart` (starts from a space-filling design) and
`fit_batch` (one fit per data set), and the start designs.

The starts are points in a box of the unconstrained coordinates.

A Latin hypercube (McKay, Beckman & Conover, *Technometrics* 21, 1979) puts exactly one
start in each of `n` equal slices of every coordinate; a scrambled Sobol sequence
(Owen scrambling, `scipy.stats.qmc.Sobol`) fills the box more evenly still. Either
beats independent random starts, which leave gaps and clusters for a handful of
points. The box is taken in the unconstrained coordinates `z`, so for a positive field
the starts are spread evenly in `log x`.
"""

from __future__ import annotations

import dataclasses
import os
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._internal._progress import progress_bar
from ._covariance import evaluator, host_arrays
from ._fit import (
    FitResult,
    _check_steps,
    _normalised,
    _prepare,
    _result,
    verdict_of,
)
from ._optimizer import drive, member, thread_evaluator
from ._transforms import get_field, natural_values, pack, to_unconstrained, unpack

DESIGNS = ("lhs", "sobol")


def unit_design(n: int, d: int, *, design: str = "lhs", seed: int = 0) -> np.ndarray:
    """`n` points of a space-filling design in `[0, 1)^d`.

    **Raises:** `ValueError` for an unknown design or `n < 1`; `ImportError` for
    `"sobol"` without scipy.
    """
    if int(n) != n or n < 1:
        raise ValueError(f"n_starts must be an integer >= 1, got {n!r}.")
    if design not in DESIGNS:
        raise ValueError(f"design must be one of {DESIGNS}, got {design!r}.")
    rng = np.random.default_rng(seed)
    if design == "lhs":
        strata = np.stack([rng.permutation(int(n)) for _ in range(d)], axis=1)
        return (strata + rng.uniform(size=(int(n), d))) / n
    try:
        from scipy.stats import qmc
    except ImportError as err:  # pragma: no cover - scipy is in the test extra
        raise ImportError("design='sobol' needs scipy; use design='lhs'.") from err
    import warnings

    with warnings.catch_warnings():  # n not a power of 2: balance is slightly off
        warnings.simplefilter("ignore", UserWarning)
        return qmc.Sobol(d, scramble=True, seed=rng).random(int(n))


def start_design(spec, scales, z0, n_starts: int, *, bounds=None, design: str = "lhs",
                 spread: float = 1.0, seed: int = 0) -> np.ndarray:
    """Starts `(n_starts, p)` in the unconstrained coordinates; start 0 is `z0`.

    The other `n_starts - 1` fill the box `bounds[name] = (lo, hi)` (natural units,
    mapped to `z` by the field's kind) or, for a field without bounds, `z0 +- 2 spread`.

    **Raises:** `ValueError` for bounds of an unknown or non-scalar field, bounds that
    are not increasing or outside the field's domain, a bad design or `n_starts`.
    """
    z0 = np.asarray(z0, dtype=float)
    bounds = dict(bounds or {})
    unknown = set(bounds) - set(spec.names)
    if unknown:
        raise ValueError(f"bounds name fields that are not free: {sorted(unknown)}.")
    lo, hi = z0 - 2.0 * spread, z0 + 2.0 * spread
    start = 0
    for name, kind, shape, size, s in zip(spec.names, spec.kinds, spec.shapes, spec.sizes,
                                          scales, strict=True):
        if name in bounds:
            if shape != ():
                raise ValueError(f"bounds are for scalar fields; {name!r} has shape {shape}.")
            a, b = (float(v) for v in bounds[name])
            za, zb = (float(to_unconstrained(kind, np.float64(v), s)) for v in (a, b))
            if not (np.isfinite(za) and np.isfinite(zb) and a < b):
                raise ValueError(f"bounds of {name!r} must be increasing and inside the "
                                 f"domain of kind {kind!r}, got {(a, b)!r}.")
            lo[start], hi[start] = min(za, zb), max(za, zb)
        start += size
    if int(n_starts) != n_starts or n_starts < 1:
        raise ValueError(f"n_starts must be an integer >= 1, got {n_starts!r}.")
    if design not in DESIGNS:
        raise ValueError(f"design must be one of {DESIGNS}, got {design!r}.")
    if n_starts == 1:
        return z0[None, :]
    u = unit_design(int(n_starts) - 1, z0.size, design=design, seed=seed)
    return np.concatenate([z0[None, :], lo + (hi - lo) * u], axis=0)


# ----------------------------------------------------------------- many members


PARALLEL = ("threads", "vmap")
UNTIL = ("all", "fit_ok")


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity: 1 under `taskset -c 0` or a
    one-CPU batch job)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)  # pragma: no cover - macOS, Windows


def _evaluate_fn(ev, ctx, data, n, parallel, workers, data_batched):
    """`evaluate` for `drive`: requests on `workers` threads, or one vmapped batch of
    `n` (padded with copies of the first request, so one executable serves all)."""
    ctx_h, data_h = host_arrays(ctx), host_arrays(data)

    def data_of(i):
        return jax.tree.map(lambda x: x[i], data_h) if data_batched else data_h

    if parallel == "threads":
        return thread_evaluator(lambda i, z: ev.point(z, ctx_h, data_of(i)), workers)

    ctx_b = jax.tree.map(lambda x: np.broadcast_to(x, (n,) + np.shape(x)), ctx_h)
    data_b = data_h if data_batched else jax.tree.map(
        lambda x: np.broadcast_to(x, (n,) + np.shape(x)), data_h)

    def evaluate(requests):
        if not requests:
            return []
        index = [i for i, _ in requests]
        if data_batched:  # member i's data in row k
            rows = index + [index[0]] * (n - len(index))
            data_k = jax.tree.map(lambda x: x[np.asarray(rows)], data_b)
        else:
            data_k = data_b
        zs = np.stack([z for _, z in requests] + [requests[0][1]] * (n - len(requests)))
        return ev.points(zs, ctx_b, data_k)[:len(requests)]

    evaluate.close = lambda: None
    return evaluate


def _check_parallel(parallel, workers, until):
    if parallel not in PARALLEL:
        raise ValueError(f"parallel must be one of {PARALLEL}, got {parallel!r}.")
    if until not in UNTIL:
        raise ValueError(f"until must be one of {UNTIL}, got {until!r}.")
    if workers is None:
        return available_cores()
    if int(workers) != workers or workers < 1:
        raise ValueError(f"workers must be an integer >= 1 (or None: the cores this "
                         f"process may use), got {workers!r}.")
    return int(workers)


def multistart(
    residuals,
    params0,
    data,
    *,
    free,
    n_starts: int = 8,
    bounds=None,
    design: str = "lhs",
    spread: float = 1.0,
    seed: int = 0,
    starts=None,
    until: str = "all",
    join: bool = True,
    parallel: str = "threads",
    workers: int | None = None,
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
    """Fit from many starts in one job and keep the best.

    Start 0 is `params0`; the others fill a space-filling design (`design`: `"lhs"`
    Latin hypercube, or `"sobol"` scrambled Sobol, which needs scipy) of the box
    `bounds` in the unconstrained coordinates (`tendax.calibrate.start_design`); a
    field without bounds spans `z0 +- 2 spread`. Or pass the members of `starts`.

    All starts are evaluated first, in one batch; then each runs its own optimiser
    (`fit`'s), and the trial points of all running starts are evaluated together:
    on `workers` threads sharing the compiled model (`parallel="threads"`, the
    default: on CPU a vmapped batch of ODE solves costs as much as its members one by
    one, and threads use every core), or as one vmapped batch (`parallel="vmap"`, for
    accelerators). A start never waits for another's line search, and one that has
    ended costs nothing. One progress bar counts the starts that have ended.

    `until="fit_ok"` runs the starts in order of their initial loss, `workers` at a
    time, and stops at the first that is `fit_ok` (converged, residuals consistent
    with the noise): no other start can fit the data better than the noise allows.
    The others read `"skipped"` in `start_reasons` and NaN in `start_losses`. A
    search for several equally good optima (an unidentified model) wants
    `until="all"`, the default.

    With `join` (default) a start stops as `"joined"` once it is heading to the optimum
    of a start that has converged: its own optimum within 10 standard errors and the
    one its Gauss--Newton step predicts within 1 standard error of the other's. It
    would only re-find that optimum (or one the data cannot tell from it), so its last
    iterations are saved; it is never the best start. With threads, starts run
    `workers` at a time in order of their initial loss, so that later ones can join.

    **Arguments:** as `fit`, plus

    - `n_starts`: number of starts, `params0` included (ignored with `starts`).
    - `bounds`: `{name: (lo, hi)}` in natural units for scalar free fields.
    - `design`, `seed`: the design and its seed; `spread`: the half-width of the box in
      `z` of a field without bounds.
    - `starts`: a params Module whose free fields carry a leading batch axis `(S,)`.
    - `until`: `"all"` or `"fit_ok"` (above); `join`: stop starts heading to an optimum
      already found (above).
    - `parallel`: `"threads"` or `"vmap"`; `workers`: threads (default: the cores this
      process may use, `available_cores()`).

    **Returns:** the `FitResult` of the best start, with `start_losses` `(S,)`,
    `start_values` `(S, p)`, `start_reasons` `(S,)`, `best_start` and
    `time_per_start`.

    **Raises:** as `fit`; `ValueError` for `n_starts < 1`, a bad `starts`, `bounds`,
    `design`, `until`, `parallel` or `workers`, or when every start fails.
    """
    tic = time.perf_counter()
    _check_steps(steps, gtol, ftol)
    workers = _check_parallel(parallel, workers, until)
    spec, params0, scales, opt, search = _prepare(residuals, params0, free, kinds,
                                                  optimizer, line_search)
    z0 = pack(params0, spec, scales)
    if starts is not None:
        zs = _pack_starts(_batched_starts(starts, spec), params0, spec, scales)
    else:
        zs = jnp.asarray(start_design(spec, scales, z0, n_starts, bounds=bounds,
                                      design=design, spread=spread, seed=seed))
    zs = np.asarray(zs)
    n = zs.shape[0]
    ev = evaluator(residuals, spec, jac_mode)
    ctx, first = _normalised(ev, z0, params0, scales, data)
    evaluate = _evaluate_fn(ev, ctx, data, n, parallel, workers, False)
    try:
        # Start 0 of a design is params0, evaluated already for the normalisation.
        reuse = starts is None
        points = ([first] if reuse else []) + evaluate(list(enumerate(zs))[int(reuse):])
        order = sorted(range(n), key=lambda i: (not np.isfinite(points[i].value),
                                                points[i].value))
        verdicts, optima = {}, []

        def stop(i, out):
            bar.update(1)
            # Only an optimum certified by the Gauss--Newton step (not a stop on a small
            # decrease, which ill-conditioning can cause early) is one to join.
            if out.reason in ("exact", "step_se", "step") and out.point.stderr is not None:
                optima.append(out.point)
            if until != "fit_ok" or out.point.r is None or not out.converged:
                return False
            params = unpack(out.point.z, params0, spec, scales)
            verdicts[i] = verdict_of(residuals, params, data, out.point.r, zs.shape[1],
                                     noise_known)
            return verdicts[i].fit_ok

        with progress_bar(n, f"multistart x{n}", progress, leave=False) as bar:
            gens = [member(points[i], opt, line_search_on=search, steps=steps, gtol=gtol,
                           ftol=ftol, se_tol=se_tol, xtol=xtol,
                           on_iteration=lambda v, b=bar: b.set_postfix(
                               loss=f"{v * float(ctx[2]):.6e}", refresh=False),
                           optima=optima if join else None)
                    for i in order]
            # `workers` starts at a time keep every core busy, and let later starts
            # join the optima of earlier ones.
            limit = workers if parallel == "threads" else None
            ended = drive(gens, evaluate, max_active=limit,
                          stop=lambda k, out: stop(order[k], out))
    finally:
        evaluate.close()
    outs = [None] * n
    for k, i in enumerate(order):
        outs[i] = ended[k]
    final = np.array([o.history[-1] if o is not None else np.nan for o in outs])
    final = np.where(np.isfinite(final) | np.isnan(final), final, np.inf)
    eligible = np.isfinite(final) & np.array([o is not None and o.reason != "joined"
                                              for o in outs])
    if not np.any(eligible):
        raise ValueError("every start failed (the loss was not finite at any start's "
                         "end); narrow the bounds or check the model's solver settings.")
    best = int(np.nanargmin(np.where(eligible, final, np.nan)))
    norm = float(ctx[2])
    start_values = np.asarray(jax.vmap(lambda zz: natural_values(zz, spec, scales))(zs))
    res = _result(ev, spec, params0, scales, data, outs[best], norm, uncertainty,
                  noise_known, tic, verdict=verdicts.get(best),
                  start_losses=final * norm, best_start=best, start_values=start_values,
                  start_reasons=np.array([o.reason if o is not None else "skipped"
                                          for o in outs], dtype=object))
    return dataclasses.replace(res, time_per_start=res.wall_time / n)


def _pack_starts(starts, params0, spec, scales):
    """`z` `(S, p)` of every start: its free fields from `starts` (leading axis `S`),
    the other fields (unbatched) from `params0`."""
    fields = [get_field(starts, name) for name in spec.names]

    def where(p):
        return [get_field(p, name) for name in spec.names]

    return np.stack([
        np.asarray(pack(eqx.tree_at(where, params0, [f[k] for f in fields]), spec, scales))
        for k in range(fields[0].shape[0])])


def _batched_starts(starts, spec):
    sizes = {np.shape(get_field(starts, n))[:1] for n in spec.names}
    if len(sizes) != 1 or () in sizes:
        raise ValueError("starts must give every free field one leading batch axis (S,).")
    return jax.tree.map(lambda x: jnp.asarray(x, dtype=float), starts)


def fit_batch(residuals, params0, data_batch, *, free, kinds=None, optimizer=None,
              line_search: bool | None = None, steps: int = 200, gtol: float = 1e-6,
              ftol: float = 1e-10, se_tol: float = 1e-3, xtol: float = 1e-6,
              jac_mode: str | None = None, parallel: str = "threads",
              workers: int | None = None, progress: bool | None = None):
    """Fit every member of a data batch (leading axis on every leaf) in one job, all
    from `params0`: for refits over noise realisations or bootstrap resamples.
    `parallel`, `workers` as `multistart`; the loss of every member is normalised by
    that of member 0 at the start.

    **Returns:** `(values, losses, converged)`: fitted natural values `(B, p)`, final
    losses `(B,)`, convergence flags `(B,)`.

    **Raises:** as `fit`; `ValueError` for leaves with different batch sizes.
    """
    _check_steps(steps, gtol, ftol)
    workers = _check_parallel(parallel, workers, "all")
    spec, params0, scales, opt, search = _prepare(residuals, params0, free, kinds,
                                                  optimizer, line_search)
    z0 = np.asarray(pack(params0, spec, scales))
    sizes = {np.shape(x)[0] for x in jax.tree.leaves(data_batch)}
    if len(sizes) != 1:
        raise ValueError("every leaf of data_batch needs the same leading batch axis.")
    n = sizes.pop()
    ev = evaluator(residuals, spec, jac_mode)
    ctx, first = _normalised(ev, z0, params0, scales,
                             jax.tree.map(lambda x: x[0], data_batch))
    evaluate = _evaluate_fn(ev, ctx, data_batch, n, parallel, workers, True)
    try:  # member 0 was evaluated for the normalisation
        points = [first] + (evaluate([(i, z0) for i in range(1, n)]) if n > 1 else [])
        with progress_bar(n, f"fit batch x{n}", progress, leave=False) as bar:
            gens = [member(p, opt, line_search_on=search, steps=steps, gtol=gtol, ftol=ftol,
                           se_tol=se_tol, xtol=xtol) for p in points]

            def stop(i, out):
                bar.update(1)
                return False

            outs = drive(gens, evaluate, stop=stop)
    finally:
        evaluate.close()
    values = np.stack([np.asarray(natural_values(o.point.z, spec, scales)) for o in outs])
    losses = np.array([o.history[-1] for o in outs]) * float(ctx[2])
    return values, losses, np.array([o.converged for o in outs])
