"""The host-side optimiser of `tendax.calibrate`: the strong-Wolfe line search, the
L-BFGS member, the multistart job (threads, vmap, `until="fit_ok"`), and a fit in a
process pinned to one core (a nested host callback deadlocked there)."""

import os
import subprocess
import sys
import textwrap

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from tendax import calibrate as cal
from tendax.calibrate._optimizer import C1, C2, Point, line_search


def _rosenbrock(z):
    x, y = z
    value = (1 - x) ** 2 + 100 * (y - x * x) ** 2
    grad = np.array([-2 * (1 - x) - 400 * x * (y - x * x), 200 * (y - x * x)])
    return Point(np.array(z, dtype=float), float(value), grad)


def _run_search(f, point, direction):
    gen = line_search(point, direction)
    n, req = 0, next(gen)
    try:
        while True:
            n += 1
            req = gen.send(f(req))
    except StopIteration as done:
        return done.value, n


def test_line_search_meets_the_strong_wolfe_conditions():
    start = _rosenbrock([-1.2, 1.0])
    d = -start.grad / np.linalg.norm(start.grad)
    p, n = _run_search(_rosenbrock, start, d)
    alpha = float((p.z - start.z) @ d)
    slope0 = float(start.grad @ d)
    assert p.value <= start.value + C1 * alpha * slope0  # sufficient decrease
    assert abs(float(p.grad @ d)) <= -C2 * slope0  # curvature
    assert n <= 10


def test_line_search_backs_off_from_failing_points():
    def f(z):  # the model "fails" (infinite loss) beyond x = 0.3
        return Point(np.array(z), np.inf, np.zeros(1)) if z[0] > 0.3 else Point(
            np.array(z), float((z[0] - 1) ** 2), np.array([2 * (z[0] - 1)]))

    start = f(np.array([0.0]))
    p, _ = _run_search(f, start, np.array([2.0]))  # alpha = 1 lands at x = 2
    assert 0 < p.z[0] <= 0.3 and p.value < start.value


def test_line_search_reports_no_decrease():
    flat = Point(np.zeros(1), 1.0, np.array([-1.0]))  # claims descent, but is flat
    p, n = _run_search(lambda z: Point(np.array(z), 1.0, np.array([0.0])), flat,
                       np.array([1.0]))
    assert p is None and n >= 5


class Wave(eqx.Module):
    w: float = 3.0


def wave(p, d):
    return jnp.sin(p.w * d["t"]) - d["y"]


T = np.linspace(0.0, 10.0, 200)
NOISE = 0.05
DATA = {"t": T, "y": (np.sin(3.0 * T) + NOISE * np.random.default_rng(1).normal(size=T.size))
        / NOISE}


def wave_scaled(p, d):
    return (jnp.sin(p.w * d["t"]) / NOISE) - d["y"]


@pytest.fixture(scope="module")
def all_starts():
    return cal.multistart(wave_scaled, Wave(w=1.2), DATA, free=("w",), n_starts=12,
                          bounds={"w": (1.0, 4.0)}, noise_known=True, progress=False)


def test_multistart_threads_and_vmap_agree():
    kw = dict(free=("w",), n_starts=12, bounds={"w": (1.0, 4.0)}, noise_known=True,
              join=False, progress=False)
    th = cal.multistart(wave_scaled, Wave(w=1.2), DATA, **kw)
    vm = cal.multistart(wave_scaled, Wave(w=1.2), DATA, parallel="vmap", **kw)
    # Same starts, same optimiser, every start to its end: the same optima up to the
    # batch's round-off.
    np.testing.assert_allclose(vm.start_losses, th.start_losses, rtol=1e-8)
    assert vm.best_start == th.best_start and "joined" not in set(th.start_reasons)
    assert float(vm.params.w) == pytest.approx(float(th.params.w), rel=1e-10)


def test_starts_join_an_optimum_already_found(all_starts):
    reasons = list(all_starts.start_reasons)
    assert "joined" in reasons  # 12 starts, several in the basin of w = 3
    assert all_starts.converged and all_starts.start_reasons[all_starts.best_start] != "joined"
    alone = cal.multistart(wave_scaled, Wave(w=1.2), DATA, free=("w",), n_starts=12,
                           bounds={"w": (1.0, 4.0)}, noise_known=True, join=False,
                           progress=False)
    se = float(alone.uncertainty.stderr[0])
    assert abs(float(all_starts.params.w) - float(alone.params.w)) <= 2e-3 * se
    # A joined start stopped within 10 se of an optimum another start converged to
    # (the best or a side lobe): its loss at most ~0.5 * 10^2 above that one's
    # (chi^2 = 2 * loss, noise known).
    joined = all_starts.start_reasons == "joined"
    found = all_starts.start_losses[~joined]
    for loss in all_starts.start_losses[joined]:
        assert np.min(np.abs(loss - found)) <= 60.0, (loss, found)


def test_until_fit_ok_stops_at_the_first_good_start(all_starts):
    assert all_starts.fit_ok and abs(float(all_starts.params.w) - 3.0) < 1e-3
    assert set(all_starts.start_reasons) <= set(cal.STOP_REASONS) - {"skipped"}
    quick = cal.multistart(wave_scaled, Wave(w=1.2), DATA, free=("w",), n_starts=12,
                           bounds={"w": (1.0, 4.0)}, noise_known=True, until="fit_ok",
                           workers=1, progress=False)
    assert quick.fit_ok
    # The same optimum, to the convergence test's 1e-3 standard errors (twice).
    se = float(all_starts.uncertainty.stderr[0])
    assert abs(float(quick.params.w) - float(all_starts.params.w)) <= 2e-3 * se
    # One worker: starts run one at a time in order of their initial loss, and the
    # job ends at the first fit_ok one; every later start is skipped.
    skipped = quick.start_reasons == "skipped"
    assert 1 <= skipped.sum() <= 11 and np.all(np.isnan(quick.start_losses[skipped]))
    assert quick.start_reasons[quick.best_start] in ("step_se", "step", "gradient", "ftol")


def test_optimizer_with_its_own_line_search_is_refused():
    with pytest.raises(ValueError, match="own line search"):
        cal.fit(wave, Wave(), {"t": T, "y": np.sin(3 * T)}, free=("w",),
                optimizer=optax.lbfgs(), progress=False)
    with pytest.raises(ValueError, match="parallel must be"):
        cal.multistart(wave, Wave(), {"t": T, "y": np.sin(3 * T)}, free=("w",),
                       parallel="gpu", progress=False)
    with pytest.raises(ValueError, match="memory_size must be"):
        cal.default_optimizer(memory_size=0)
    # One start, as a vmapped batch: start 0 is params0, evaluated once.
    one = cal.multistart(wave, Wave(w=2.9), {"t": T, "y": np.sin(3 * T)}, free=("w",),
                         n_starts=1, parallel="vmap", progress=False)
    assert abs(float(one.params.w) - 3.0) < 1e-6 and one.start_losses.shape == (1,)
    with pytest.raises(ValueError, match="workers must be"):
        cal.multistart(wave, Wave(), {"t": T, "y": np.sin(3 * T)}, free=("w",),
                       workers=0, progress=False)


def test_line_search_off_takes_the_update_as_the_step():
    # Plain gradient descent with a fixed step on a convex quadratic in w.
    data = {"t": T, "y": 2.0 * T}

    def line(p, d):
        return p.w * d["t"] - d["y"]

    res = cal.fit(line, Wave(w=1.0), data, free=("w",), kinds={"w": "real"},
                  optimizer=optax.sgd(0.3), steps=200, progress=False)
    assert float(res.params.w) == pytest.approx(2.0, rel=1e-6) and res.converged


PINNED = textwrap.dedent(
    """
    import os
    os.sched_setaffinity(0, {0})
    import jax
    jax.config.update("jax_enable_x64", True)
    import equinox as eqx, jax.numpy as jnp, numpy as np
    from tendax import calibrate as cal

    class Amp(eqx.Module):
        A: float = 1.0

    # 200k samples: large enough that XLA splits the model's kernels over its thread
    # pool, which a host callback running on that pool's only thread would block.
    t = np.linspace(0.0, 1.0, 200_000)
    def loss(p, d):
        return jnp.mean((p.A * jnp.sin(7 * d["t"]) - d["y"]) ** 2)
    res = cal.fit(loss, Amp(), {"t": t, "y": 2.0 * np.sin(7 * t)}, free=("A",),
                  kinds={"A": "real"}, progress=False)
    assert cal.available_cores() == 1
    assert abs(float(res.params.A) - 2.0) < 1e-6 and res.converged, res.summary()
    print("ok")
    """
)


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs CPU affinity")
def test_fit_finishes_in_a_process_pinned_to_one_core():
    out = subprocess.run([sys.executable, "-c", PINNED], capture_output=True, text=True,
                         timeout=180, env={**os.environ, "JAX_PLATFORMS": "cpu"})
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]


class Amplified(eqx.Module):
    w: float = 3.0
    a: float = 1.0  # held fixed: an unbatched field beside the batched starts


class Nested(eqx.Module):
    model: Amplified
    delta: jnp.ndarray


def nested(p, d):
    r = p.model.a * jnp.sin(p.model.w * d["t"]) / NOISE - d["y"]
    return jnp.concatenate([r, p.delta])


def test_explicit_starts_with_fixed_and_nested_fields(all_starts):
    # The shape of a multiple-shooting multistart: nested params, a field held fixed,
    # the free ones batched (start 0 is params0 in the design; here every start given).
    ws = all_starts.start_values[:, 0]
    p0 = Nested(model=Amplified(w=1.2), delta=jnp.zeros(2))
    starts = Nested(model=Amplified(w=jnp.asarray(ws)), delta=jnp.full((ws.size, 2), 0.1))
    res = cal.multistart(nested, p0, DATA, free=("model.w", "delta"),
                         kinds={"delta": "real"}, starts=starts, noise_known=True,
                         progress=False)
    assert res.start_values.shape == (ws.size, 3)
    np.testing.assert_allclose(res.start_values[:, 0], ws, rtol=1e-12)
    se = float(all_starts.uncertainty.stderr[0])
    assert abs(float(res.params.model.w) - float(all_starts.params.w)) <= 2e-3 * se
    assert np.max(np.abs(np.asarray(res.params.delta))) < 2e-3  # its se is 1
    with pytest.raises(ValueError, match="leading batch axis"):
        cal.multistart(nested, p0, DATA, free=("model.w", "delta"),
                       kinds={"delta": "real"}, starts=p0, progress=False)
