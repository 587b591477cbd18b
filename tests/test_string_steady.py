"""Steady-state helpers: `tendax.string.steady_state` against exact and analytic answers.

1. A synthetic record (mean + fundamental + harmonics + a decaying transient) whose fit is
   known exactly, including the residual the harmonics leave.
2. The linear limit of [P14, eq. 17]: for small Z, `X1'' + beta X1' = -alpha Z cos(w t)`
   (the X2 X1 and W X1^3 terms are O(Z^3)), so `X1` has amplitude
   `alpha Z / (w sqrt(w^2 + beta^2))` and phase `atan2(beta, w)` relative to `z0`, and
   `X2' ' + w_n^2 X2 = -w_n^2 W X1^2` has mean `-W A1^2 / 2`.
3. A real sweep at the [P14, Table 1] values: the X1 fit residual is small, X1 and z0 are
   in quadrature at 1.75 Hz ([P14]; docs/string.md result 4) and the sweep and
   single-trajectory paths agree.
"""

import jax.numpy as jnp
import numpy as np
import pytest

import tendax
from tendax.string import StringSolution, steady_state

F, SPP = 1.3, 16


def _synthetic(batch=()):
    ts = np.arange(12 * SPP + 1) / (SPP * F)
    w = 2 * np.pi * F
    A1, p1, m1, A2, p2, m2 = 2e-3, 0.7, -1e-4, 5e-5, -2.5, -3e-4
    x1 = (m1 + A1 * np.cos(w * ts + p1) + 0.3 * A1 * np.cos(2 * w * ts + 0.4)
          + 0.1 * A1 * np.cos(3 * w * ts) + 5 * A1 * np.exp(-20 * ts))
    x2 = m2 + A2 * np.cos(w * ts + p2)
    ys = np.stack([x1, x2, 0 * ts, 0 * ts], -1)
    ys = np.broadcast_to(ys, batch + ys.shape) * (1 + np.arange(int(np.prod(batch)))).reshape(
        batch + (1, 1))
    sol = StringSolution(ts=jnp.asarray(ts), ys=jnp.asarray(ys), num_steps=jnp.asarray(0),
                         result=None)
    return sol, (A1, p1, m1, A2, p2, m2)


def test_synthetic_fit_is_exact():
    sol, (A1, p1, m1, A2, p2, m2) = _synthetic()
    # 1.9 periods of transient: the fit starts at the next period boundary, 2 / F.
    ss = steady_state(sol, F, transient_time=1.9 / F)
    assert float(ss.t_start) == pytest.approx(2 / F, rel=1e-14)
    assert int(ss.n_periods) == 10
    np.testing.assert_allclose(
        [ss.x1_mean, ss.x1_amplitude, ss.x1_phase, ss.x2_mean, ss.x2_amplitude, ss.x2_phase],
        [m1, A1, p1, m2, A2, p2], rtol=1e-11, atol=1e-15)
    # The harmonics are what the fit leaves: rms sqrt((0.3 A)^2 / 2 + (0.1 A)^2 / 2).
    assert float(ss.x1_residual) == pytest.approx(A1 * np.sqrt(0.1 / 2), rel=1e-10)
    assert float(ss.x2_residual) < 1e-16
    # Same window from whole periods; fewer periods on request.
    ss2 = steady_state(sol, F, transient_periods=2, n_periods=4)
    assert int(ss2.n_periods) == 4
    np.testing.assert_allclose(ss2.x1_amplitude, A1, rtol=1e-11)


def test_synthetic_batch():
    sol, (A1, *_) = _synthetic(batch=(3,))
    ss = steady_state(sol, F, transient_periods=3)
    assert ss.x1_amplitude.shape == (3,)
    np.testing.assert_allclose(ss.x1_amplitude, A1 * np.arange(1, 4), rtol=1e-11)


def test_errors_say_what_to_change():
    sol, _ = _synthetic()
    with pytest.raises(ValueError, match="too short"):
        steady_state(sol, F, transient_periods=12)
    with pytest.raises(ValueError, match="too short"):
        steady_state(sol, F, transient_periods=2, n_periods=11)
    with pytest.raises(ValueError, match="pass freq="):
        steady_state(sol, transient_periods=2)
    with pytest.raises(ValueError, match="transient_periods= .* or transient_time="):
        steady_state(sol, F)
    with pytest.raises(ValueError, match="not both"):
        steady_state(sol, F, transient_periods=1, transient_time=1.0)
    with pytest.raises(ValueError, match="whole forcing periods"):
        steady_state(sol, 1.1 * F, transient_periods=1)  # 16/1.1 samples per period
    uneven = StringSolution(ts=sol.ts ** 1.01, ys=sol.ys, num_steps=sol.num_steps, result=None)
    with pytest.raises(ValueError, match="uniformly"):
        steady_state(uneven, F, transient_periods=1)
    shifted = StringSolution(ts=sol.ts + 0.3 / (SPP * F), ys=sol.ys, num_steps=sol.num_steps,
                             result=None)
    with pytest.raises(ValueError, match="period boundary"):
        steady_state(shifted, F, transient_periods=1)
    repeated = StringSolution(ts=sol.ts.at[1].set(0.0), ys=sol.ys, num_steps=sol.num_steps,
                              result=None)
    with pytest.raises(ValueError, match="uniformly"):
        steady_state(repeated, F, transient_periods=1)
    with pytest.raises(TypeError, match="SweepResult or StringSolution"):
        steady_state(np.zeros(3), F, transient_periods=1)


FREQS = np.array([0.75, 1.75])
ZS = np.array([1e-3, 1e-2])  # linear limit, [P14, Table 1] value


@pytest.fixture(scope="module")
def sweep():
    params = tendax.StringParams.human_tendon(Z=ZS)
    return params, tendax.string.sweep(params, FREQS, n_transient=4, n_periods=16,
                                       samples_per_period=32)


def test_linear_limit_closed_form(sweep):
    params, res = sweep
    ss = steady_state(res)
    assert ss.x1_amplitude.shape == (2, 2)
    p = tendax.StringParams.human_tendon(Z=ZS[0])
    alpha, beta, W = float(p.alpha), float(p.beta), float(p.W)
    w = 2 * np.pi * FREQS
    amp = alpha * ZS[0] / (w * np.sqrt(w**2 + beta**2))
    np.testing.assert_allclose(ss.x1_amplitude[0], amp, rtol=1e-4)
    np.testing.assert_allclose(ss.x1_phase[0], np.arctan2(beta, w), atol=1e-4)
    # X2's mean is the static response to <X1^2>; the undamped X2 free oscillation
    # (about 3.5 Hz) leaks into a finite window by at most ~2 / (w_n T) ~ 1e-2 of its
    # amplitude; measured 2e-4 at 0.75 Hz (at 1.75 Hz, 2 f = f_n: beating, not tested).
    np.testing.assert_allclose(ss.x2_mean[0, 0], -W * amp[0] ** 2 / 2, rtol=2e-3)


def test_real_sweep_consistent(sweep):
    params, res = sweep
    ss = steady_state(res)
    # X1 at the Table 1 values is a clean sinusoid: the fit leaves < 1e-3 of its amplitude.
    rel = np.asarray(ss.x1_residual[1] / ss.x1_amplitude[1])
    assert np.all(rel < 1e-3), rel
    # z0 and X1 in quadrature at 1.75 Hz: 90 deg +- 1 deg.
    assert abs(np.degrees(float(ss.x1_phase[1, 1])) - 90) < 1.0
    # A row of the sweep as a StringSolution gives the same numbers.
    row = StringSolution(ts=res.ts[1, 1], ys=res.ys[1, 1], num_steps=res.num_steps[1, 1],
                         result=None)
    one = steady_state(row, FREQS[1], transient_periods=res.n_transient)
    for name in ("x1_mean", "x1_amplitude", "x1_phase", "x2_mean", "x2_amplitude"):
        np.testing.assert_allclose(getattr(one, name), getattr(ss, name)[1, 1], rtol=1e-9,
                                   err_msg=name)
    # The default transient of a sweep is its own n_transient.
    np.testing.assert_allclose(ss.t_start, res.n_transient / FREQS)
    assert np.all(np.asarray(ss.n_periods) == res.n_periods)
