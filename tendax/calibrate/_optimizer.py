"""The optimiser loop of `tendax.calibrate`, run on the host.

The model is compiled once per problem (`Evaluator`); the optimiser never calls it from
inside a compiled program. Each *member* of a job (one start of a multistart, one data
set of a batch) is a Python generator that yields the point it wants evaluated and is
sent back a `Point`; `drive` collects the requests of all running members and evaluates
them together, on a thread pool (one compiled model, several cores) or as one vmapped
batch. So members never wait for each other's line searches, a member that has
converged costs nothing, and no host callback re-enters XLA (which deadlocks when the
process is pinned to one core: the callback holds the only thread of XLA's pool while
the model it calls waits for that thread).

The default optimiser is L-BFGS: optax's `scale_by_lbfgs` gives the direction (its
two-loop recursion, memory 10, jitted once), and the step along it is chosen by a
strong-Wolfe line search with zoom [Nocedal & Wright, *Numerical Optimization*, 2nd ed.,
Algorithms 3.5 and 3.6] on the host, which also handles trial points where the model
fails (an infinite loss: the step is shortened). Any other optax transformation (Adam,
...) runs as plain updates.
"""

from __future__ import annotations

import dataclasses
import functools
from concurrent.futures import ThreadPoolExecutor

import jax
import numpy as np
import optax

C1, C2 = 1e-4, 0.9
"""Sufficient-decrease and curvature constants of the strong Wolfe conditions
(the usual quasi-Newton values)."""
MAX_EVALS = 20
"""Trial points of one line search before it gives up."""


@dataclasses.dataclass(frozen=True)
class Point:
    """One evaluation: loss (normalised), its gradient in `z`, the residuals, and the
    Gauss--Newton measures there (`_covariance.gauss_newton`)."""

    z: np.ndarray
    value: float
    grad: np.ndarray
    r: np.ndarray | None = None
    gn_distance: float = float("nan")
    gn_step: float = float("nan")
    gn_target: np.ndarray | None = None
    """`z` of the optimum the Gauss--Newton step predicts from here."""
    stderr: np.ndarray | None = None
    """Gauss--Newton standard errors in `z` at this point."""


@dataclasses.dataclass(frozen=True)
class MemberResult:
    """How one member ended: its last accepted point, the loss after every iteration,
    the `STOP_REASONS` key and the iterations taken."""

    point: Point
    history: np.ndarray
    reason: str
    n_steps: int

    @property
    def converged(self) -> bool:
        return self.reason in STATIONARY


STATIONARY = ("exact", "gradient", "step_se", "step", "ftol")
JOIN_DISTANCE, JOIN_SE = 10.0, 1.0
"""A multistart member joins a converged start's optimum when it is within
`JOIN_DISTANCE` standard errors of it and the optimum its Gauss--Newton step predicts
lies within `JOIN_SE` standard errors of it (`joins`)."""


def joins(p: Point, optima) -> int | None:
    """Index of the optimum in `optima` (`Point`s where members converged) that `p` is
    heading to, else None: `p` within `JOIN_DISTANCE` of it and the optimum predicted
    by `p`'s Gauss--Newton step within `JOIN_SE`, both in that optimum's standard errors
    (at `p` itself the residuals, hence the standard errors, may be far larger)."""
    if p.gn_target is None:
        return None
    for k, q in enumerate(optima):
        if q.stderr is None or not np.all(q.stderr > 0):
            continue
        near = np.max(np.abs(p.z - q.z) / q.stderr) <= JOIN_DISTANCE
        if near and np.max(np.abs(p.gn_target - q.z) / q.stderr) <= JOIN_SE:
            return k
    return None


@functools.lru_cache(maxsize=64)
def jitted(opt):
    """`init` and `update` of an optax transformation, jitted once per optimiser."""
    return jax.jit(opt.init), jax.jit(opt.update)


def has_own_line_search(opt) -> bool:
    """True for transformations that need `value_fn` in `update` (optax's zoom and
    backtracking line searches store the value and gradient in their state)."""
    state = opt.init(np.zeros(1))
    return bool(optax.tree_utils.tree_get_all_with_path(state, "value")) and bool(
        optax.tree_utils.tree_get_all_with_path(state, "grad")
    )


def line_search(point: Point, direction: np.ndarray):
    """Strong-Wolfe line search from `point` along a descent `direction`.

    A generator: yields trial `z`, is sent their `Point`s, returns the accepted `Point`
    (the Wolfe point, else the lowest trial with sufficient decrease) or None when no
    trial decreased the loss within `MAX_EVALS` evaluations.
    """
    f0, slope0 = point.value, float(point.grad @ direction)
    evals, best = 0, None
    if not slope0 < 0:  # not a descent direction (or a zero gradient): nothing to find
        return None

    def trial(alpha):
        return point.z + alpha * direction

    def sufficient(p, alpha):
        return np.isfinite(p.value) and p.value <= f0 + C1 * alpha * slope0

    def zoom(lo, p_lo, hi, p_hi):
        nonlocal evals, best
        while evals < MAX_EVALS:
            alpha = _interpolate(lo, p_lo, hi, p_hi, direction)
            p = yield trial(alpha)
            evals += 1
            if not sufficient(p, alpha) or p.value >= p_lo.value:
                hi, p_hi = alpha, p
                continue
            best = p if best is None or p.value < best.value else best
            slope = float(p.grad @ direction)
            if abs(slope) <= -C2 * slope0:
                return p
            if slope * (hi - lo) >= 0:
                hi, p_hi = lo, p_lo
            lo, p_lo = alpha, p
        return best

    prev, p_prev, alpha = 0.0, point, 1.0
    while evals < MAX_EVALS:
        p = yield trial(alpha)
        evals += 1
        if not sufficient(p, alpha) or (prev > 0 and p.value >= p_prev.value):
            return (yield from zoom(prev, p_prev, alpha, p))
        best = p if best is None or p.value < best.value else best
        slope = float(p.grad @ direction)
        if abs(slope) <= -C2 * slope0:
            return p
        if slope >= 0:
            return (yield from zoom(alpha, p, prev, p_prev))
        prev, p_prev, alpha = alpha, p, 2.0 * alpha
    return best


def _interpolate(lo, p_lo, hi, p_hi, direction):
    """Minimiser of the cubic through the two ends (values and slopes along
    `direction`), kept inside the middle 80 % of the bracket; the midpoint when the
    cubic is not defined (an infinite end)."""
    a, b = min(lo, hi), max(lo, hi)
    mid = 0.5 * (lo + hi)
    if not (np.isfinite(p_lo.value) and np.isfinite(p_hi.value)):
        return lo + 0.5 * (hi - lo) if np.isfinite(p_lo.value) else mid
    if hi == lo:
        return mid
    d_lo, d_hi = float(p_lo.grad @ direction), float(p_hi.grad @ direction)
    d1 = d_lo + d_hi - 3.0 * (p_lo.value - p_hi.value) / (lo - hi)
    disc = d1 * d1 - d_lo * d_hi
    if disc < 0:
        return mid
    d2 = np.sign(hi - lo) * np.sqrt(disc)
    denom = d_hi - d_lo + 2.0 * d2
    if denom == 0:
        return mid
    alpha = hi - (hi - lo) * (d_hi + d2 - d1) / denom
    margin = 0.1 * (b - a)
    if not np.isfinite(alpha) or alpha < a + margin or alpha > b - margin:
        return mid
    return float(alpha)


def member(start: Point, opt, *, line_search_on: bool, steps: int, gtol: float,
           ftol: float, se_tol: float, xtol: float, on_iteration=None, optima=None):
    """One optimisation from `start` (already evaluated): a generator for `drive`.

    Each iteration takes optax's update at the current point as the direction; with
    `line_search_on` a strong-Wolfe search sets the step (a failed search tries the
    Gauss--Newton step, then restarts the L-BFGS memory once, then ends the member),
    else the update is the step.
    After every accepted step the convergence tests of `STOP_REASONS` run, in order;
    with `optima` (a list, filled by the caller as other members converge) a member
    heading to one of them ends as `"joined"` (`joins`).

    **Returns** (as the generator's value) a `MemberResult`.
    """
    init, update = jitted(opt)
    point, history = start, [start.value]
    state = init(point.z)
    reason, n, stalls = "max_steps", 0, 0
    for k in range(int(steps)):
        n = k + 1
        updates, new_state = update(point.grad, state, point.z)
        direction = np.asarray(updates)
        if line_search_on:
            if not float(point.grad @ direction) < 0:  # memory lost positive curvature
                state = init(point.z)
                updates, new_state = update(point.grad, state, point.z)
                direction = np.asarray(updates)
            new = yield from line_search(point, direction)
            if new is None and point.gn_target is not None:
                # Along a poorly scaled quasi-Newton direction the decrease can drown in
                # the solver's noise; the Gauss-Newton step is scaled by J itself.
                new = yield from line_search(point, point.gn_target - point.z)
                new_state = init(point.z)
            if new is None:
                history.append(point.value)
                if stalls == 0 and k > 0:  # retry once from a fresh memory
                    stalls, state = 1, init(point.z)
                    continue
                reason = _stationary(point, gtol, se_tol, xtol) or "stall"
                break
        else:
            new = yield point.z + direction
        stalls, state = 0, new_state
        old, point = point.value, new
        history.append(point.value)
        if on_iteration is not None:
            on_iteration(point.value)
        reason = _tests(point, old, gtol, ftol, se_tol, xtol)
        if reason is None and optima and joins(point, optima) is not None:
            reason = "joined"
        if reason is not None:
            break
        reason = "max_steps"
    return MemberResult(point=point, history=np.asarray(history), reason=reason, n_steps=n)


def _stationary(p: Point, gtol, se_tol, xtol):
    v = p.value
    if v == 0:
        return "exact"
    if np.isfinite(v) and np.max(np.abs(p.grad), initial=0.0) <= gtol * max(v, 1e-300):
        return "gradient"
    if p.gn_distance <= se_tol:
        return "step_se"
    if p.gn_step <= xtol:
        return "step"
    return None


def _tests(p: Point, old, gtol, ftol, se_tol, xtol):
    found = _stationary(p, gtol, se_tol, xtol)
    if found is not None:
        return found
    decrease = old - p.value
    if 0 < decrease <= ftol * max(abs(old), 1e-300):
        return "ftol"
    if not np.isfinite(p.value):
        return "nonfinite"
    return None


def drive(members, evaluate, *, max_active=None, stop=None):
    """Run member generators to their end, evaluating their requests together.

    **Arguments:** `members` a list of un-started generators; `evaluate(requests)`
    with `requests` a list of `(member index, z)`, returning their `Point`s; at most
    `max_active` members run at a time, started in list order; `stop(i, result)`
    True ends the job as soon as member `i` ends (running members are abandoned,
    later ones never start).

    **Returns:** the `MemberResult` of every member, None for those that did not end.
    """
    results = [None] * len(members)
    queue = list(range(len(members)))
    pending = {}
    limit = len(members) if max_active is None else max(1, int(max_active))
    stopped = False

    def end(i, value):
        nonlocal stopped
        results[i] = value
        if stop is not None and stop(i, value):
            stopped = True

    def launch():
        while queue and not stopped and len(pending) < limit:
            i = queue.pop(0)
            try:
                pending[i] = next(members[i])
            except StopIteration as done:
                end(i, done.value)

    launch()
    while pending and not stopped:
        index = list(pending)
        points = evaluate([(i, pending[i]) for i in index])
        for i, p in zip(index, points, strict=True):
            try:
                pending[i] = members[i].send(p)
            except StopIteration as done:
                del pending[i]
                end(i, done.value)
                if stopped:
                    break
        launch()
    for i in pending:
        members[i].close()
    return results


def thread_evaluator(point_of, workers: int):
    """`evaluate` for `drive` on a pool of `workers` threads (1: in this thread).

    `point_of(i, z)` evaluates one request; the compiled model releases the GIL while
    it runs, so the threads share the cores.
    """
    pool = ThreadPoolExecutor(max_workers=workers) if workers > 1 else None

    def evaluate(requests):
        if pool is None or len(requests) == 1:
            return [point_of(i, z) for i, z in requests]
        return list(pool.map(lambda req: point_of(*req), requests))

    evaluate.close = (lambda: pool.shutdown(wait=True)) if pool else (lambda: None)
    return evaluate
