"""Record fits without a stated noise level (issue 25), on a cheap oscillatory record.

A lightly damped oscillator `x'' + c x' + k x = 0`, observed as `(x, v)` over ~17
periods, has the phase-multimodal loss in `k` of the string record
(`test_calibrate_shooting.py`) at a fraction of its cost. Without a noise level each
channel is scaled by its RMS; multiple shooting then has to find the truth from a 2x bad
start (both sides), estimate each channel's noise (here they differ 7x, as in the
string record), and say honestly whether the fit explains the data: an exact fit of
noise-free data reads exact, a side lobe reads a misfit.
"""

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from tendax import calibrate as cal

TRUTH = 30.0  # k (1/s^2): omega = 5.48 rad/s, 17 periods in 20 s
DAMPING = 0.1
K_SE = 4.0  # |fit - truth| <= 4 se: a false failure has probability ~6e-5
NOISE = (0.01, 0.07)  # noise sd as a fraction of each channel's RMS: 7x apart


class Oscillator(eqx.Module):
    k: float = TRUTH
    c: float = DAMPING


def _solve(p, t0, t1, y0, ts):
    """States `(x, v)` `(len(ts), 2)` at `ts` from `y0` at `t0`, in closed form (the
    underdamped solution), so the test costs compilation of no ODE solver."""
    del t1
    tau = ts - t0
    wd = jnp.sqrt(p.k - 0.25 * p.c**2)
    x0, v0 = y0[0], y0[1]
    b = (v0 + 0.5 * p.c * x0) / wd
    e, cs, sn = jnp.exp(-0.5 * p.c * tau), jnp.cos(wd * tau), jnp.sin(wd * tau)
    x = e * (x0 * cs + b * sn)
    v = -0.5 * p.c * x + e * (-x0 * wd * sn + b * wd * cs)
    return jnp.stack([x, v], axis=-1)


@dataclasses.dataclass(frozen=True)
class OscillatorResiduals(cal.AbstractShootingResiduals):
    """`(x, v)` residuals divided by the channel scales; the data layout of
    `StringResiduals` (`ts`, `obs` `(N, 2)`, `scale` `(2,)`, `y0`, `t1`)."""

    jac_mode = "forward"
    n_channels = 2

    def __call__(self, p, data):
        pred = _solve(p, 0.0, data["t1"], data["y0"], data["ts"])
        return ((pred - data["obs"]) / data["scale"][None, :]).reshape(-1)

    def observed(self, data):
        return (data["obs"] / data["scale"][None, :]).reshape(-1)

    def record(self, data):
        return data

    def window(self, data, n):
        return dict(data, ts=data["ts"][:n], obs=data["obs"][:n], t1=data["ts"][n - 1])

    def segment(self, p, data, t0, t1, y0, ts):
        ys = _solve(p, t0, t1, y0, ts)
        return ys, ys

    def shooting_guess(self, p, data, idx):
        return np.asarray(data["obs"])[np.asarray(idx)]  # the state is observed


RES = OscillatorResiduals()
TS = np.linspace(0.0, 20.0, 201)


def _record(noise, seed=0, model_error=0.0):
    clean = np.asarray(_solve(Oscillator(), 0.0, 20.0, jnp.array([1.0, 0.0]), TS))
    # A smooth error far below what the verdict calls exact (REL_RMS_EXACT = 1e-4 of
    # the signal), as an ODE solver's at rtol 1e-7: the string fit's case.
    clean = clean * (1.0 + model_error * np.sin(0.3 * TS))[:, None]
    sig = np.asarray(noise) * np.sqrt(np.mean(clean**2, axis=0))
    obs = clean + sig * np.random.default_rng(seed).normal(size=clean.shape)
    scale = np.sqrt(np.mean(obs**2, axis=0))  # no noise level: each channel's RMS
    return {"ts": jnp.asarray(TS), "obs": jnp.asarray(obs), "scale": jnp.asarray(scale),
            "y0": jnp.array([1.0, 0.0]), "t1": jnp.asarray(20.0)}, sig


def _fit(data, k0, method="shooting"):
    return cal._shooting.fit_shooting(RES, Oscillator(k=k0), data, free=("k",),
                                      method=method, n_segments=12, noise_known=False,
                                      progress=False)


@pytest.fixture(scope="module")
def noisy():
    return _record(NOISE)


@pytest.mark.parametrize("k0", [TRUTH / 2, 2 * TRUTH])
def test_no_noise_level_finds_the_truth_from_a_2x_bad_start(noisy, k0):
    data, sig = noisy
    res = _fit(data, k0)
    assert res.method == "multiple shooting" and res.converged and res.fit_ok, res.summary()
    assert abs(res.values[0] - TRUTH) <= K_SE * res.uncertainty.stderr[0], res.summary()
    # Judged in each channel's RMS, as every fit without a noise level: the relative
    # RMS is the noise's (sqrt of the mean of 1 % and 7 % squared, 5.0 %), not ~1 in
    # units of the estimated noise (0.97 before).
    rel = np.sqrt(np.mean(np.square(NOISE)))
    assert abs(res.verdict.rel_rms / rel - 1) < 0.15, res.summary()
    assert not res.verdict.noise_known and res.verdict.chi2 is None
    # The noise each channel was weighed by, estimated from the shooting misfit: within
    # 15 % of the truth (200 samples per channel: the sd of an sd estimate is 5 %).
    np.testing.assert_allclose(res.noise, sig, rtol=0.15)
    assert "noise sd estimated per channel" in res.summary()


def test_no_noise_level_on_noise_free_data_reads_exact():
    # The shooting stage's misfit is the "noise" the final fit is weighted by; the
    # verdict must still see an exact fit (the string fit of a noise-free record read
    # "a misfit, not noise" at the exact truth: relative RMS 0.0131 of that "noise").
    data, _ = _record((0.0, 0.0), model_error=1e-6)
    res = _fit(data, TRUTH / 2)
    assert res.converged and abs(res.values[0] / TRUTH - 1) < 1e-5, res.summary()
    assert res.fit_ok and "exact" in res.verdict.reason, res.summary()
    assert res.verdict.rel_rms < cal._verdict.REL_RMS_EXACT


def test_no_noise_level_side_lobe_reads_a_misfit(noisy):
    # Single shooting from half the truth stops in a side lobe: stationary, and said
    # to be a bad fit.
    data, _ = noisy
    res = _fit(data, TRUTH / 2, method="single")
    assert res.converged and not res.fit_ok, res.summary()
    assert abs(res.values[0] - TRUTH) > 10 * res.uncertainty.stderr[0], res.summary()
    assert "misfit" in res.verdict.reason
