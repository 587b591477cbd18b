"""Multiple shooting on the record where a plain fit fails: the string model's `X2`
rings at its natural frequency, so over 8 s a 20 % error in `E` drifts the phase by
~3 cycles and the single-shooting loss is full of side lobes. Data from the independent
scipy reference (Radau, rtol 1e-10) with 1 % noise."""

import dataclasses

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import string_reference

import tendax
from tendax import calibrate as cal
from tendax._internal._errors import runtime_checks

TRUTH_E = 24e6
FREQ = 1.25
K_SE = 4.0  # |fit - truth| <= 4 se: a false failure has probability ~6e-5


@pytest.fixture(scope="module")
def record():
    ts = np.linspace(0.0, 8.0, 201)
    clean = string_reference(tendax.StringParams(E=TRUTH_E), FREQ, 8.0, ts, rtol=1e-10,
                             atol=1e-13)[:, :2]
    sig = 0.01 * np.sqrt(np.mean(clean**2, axis=0))
    obs = clean + sig * np.random.default_rng(0).normal(size=clean.shape)
    return {"t": ts, "X1": obs[:, 0], "X2": obs[:, 1]}, sig


# From 20 MPa the plain fit's line search happens to land in the truth's basin; from
# 16 MPa it stops in the side lobe near 25.9 MPa (measured: also from 21 MPa).
SIDE_LOBE_START = tendax.StringParams(E=16e6)


@pytest.fixture(scope="module")
def shooting_fit(record):
    # One multiple-shooting fit (the default method) from the side-lobe start, shared
    # by the two tests below: each fit of the 8 s record costs about a minute.
    data, sig = record
    return cal.fit_string(data, SIDE_LOBE_START, free=("E",), freq=FREQ, noise=sig,
                          progress=False)


def test_single_shooting_is_reported_bad(record, shooting_fit):
    data, sig = record
    res = cal.fit_string(data, SIDE_LOBE_START, free=("E",), freq=FREQ, noise=sig,
                         method="single", progress=False)
    # A stationary point (the side lobe), reported as such, and a bad fit.
    assert res.method == "single shooting" and res.converged and not res.fit_ok
    assert res.verdict.reduced_chi2 > 10 and res.verdict.runs_p < 1e-3
    assert abs(res.values[0] - TRUTH_E) > 10 * res.uncertainty.stderr[0]
    # Multiple shooting from the same start finds the truth.
    ms = shooting_fit
    assert ms.method == "multiple shooting" and ms.converged and ms.fit_ok, ms.summary()
    assert abs(ms.values[0] - TRUTH_E) <= K_SE * ms.uncertainty.stderr[0], ms.summary()


def test_multiple_shooting_finds_the_truth(shooting_fit):
    # From the start where single shooting fails (above), not an easier one.
    res = shooting_fit
    assert res.method == "multiple shooting"  # the default for a record this long
    assert res.converged and res.fit_ok, res.summary()
    assert abs(res.values[0] - TRUTH_E) <= K_SE * res.uncertainty.stderr[0], res.summary()
    # The shooting stage already reached the basin of the truth (10 %).
    stage = res.stages[0]
    assert abs(float(stage.params.model.E) / TRUTH_E - 1) < 0.1
    # chi^2 consistent with the noise: reduced chi^2 within 4 sd of 1 (sd sqrt(2/dof)).
    assert abs(res.verdict.reduced_chi2 - 1) < 4 * np.sqrt(2 / (res.verdict.n - res.verdict.p))


def test_without_a_noise_level_finds_the_truth(record):
    # Most users do not know their noise level. Without it the shooting stage once
    # weighed continuity 100x above the data and stopped at 20.70 +- 0.03 MPa (-104 se)
    # from 12 MPa; now it finds the truth and estimates each channel's noise.
    data, sig = record
    res = cal.fit_string(data, tendax.StringParams(E=12e6), free=("E",), freq=FREQ,
                         progress=False)
    assert res.method == "multiple shooting" and res.converged and res.fit_ok, res.summary()
    assert abs(res.values[0] - TRUTH_E) <= K_SE * res.uncertainty.stderr[0], res.summary()


class Oscillator(eqx.Module):
    k: float = 30.0
    c: float = 0.4


@dataclasses.dataclass(frozen=True)
class OscillatorRecord(cal.AbstractShootingResiduals):
    """`x'' + c x' + k x = 0` observed as `(x, k x^2)`: an observation that depends on
    the params and a state that is not observed whole, the general case of
    `fit_shooting`'s record interface (the MTU's force is such an observation)."""

    def segment(self, p, data, t0, t1, y0, ts):
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(lambda t, y, q: jnp.stack([y[1], -q.c * y[1] - q.k * y[0]])),
            diffrax.Tsit5(), t0, t1, 0.01, y0, args=p, saveat=diffrax.SaveAt(ts=ts),
            stepsize_controller=diffrax.PIDController(rtol=1e-8, atol=1e-10),
            adjoint=diffrax.ForwardMode(),
        )
        return jnp.stack([sol.ys[:, 0], p.k * sol.ys[:, 0] ** 2], axis=-1), sol.ys

    def __call__(self, p, data):  # single shooting: not used by this test
        raise NotImplementedError

    def record(self, data):
        return data

    def window(self, data, n):
        raise NotImplementedError

    def shooting_guess(self, p, data, idx):
        return np.tile([0.5, -1.0], (len(idx), 1))


def test_block_jacobian_equals_dense_forward_mode():
    """The block-structured J of multiple shooting against jax.jacfwd of the residuals
    (3 segments, at a point off the optimum in every coordinate)."""
    from tendax.calibrate import _shooting as sh
    from tendax.calibrate import _transforms as tr

    ts = np.linspace(0.0, 2.0, 31)
    obs = np.stack([np.cos(5 * ts), 30 * np.cos(5 * ts) ** 2], axis=1)
    data = {"ts": jnp.asarray(ts), "obs": jnp.asarray(obs), "scale": jnp.asarray([1.0, 30.0]),
            "y0": jnp.asarray([1.0, 0.0]), "t1": jnp.asarray(2.0)}
    base, start = OscillatorRecord(), Oscillator()
    sd = sh.shooting_data(base, start, data, 3)
    sp = sh.ShootingParams(model=start, delta=jnp.full_like(sd["s_guess"], 0.3))
    spec = tr.make_spec(sp, ("model.k", "model.c", "delta"),
                        {"model.k": "positive", "model.c": "positive", "delta": "real"})
    scales = tr.real_scales(sp, spec)
    z = tr.pack(sp, spec, scales)
    res = sh.ShootingResiduals(base)

    def to_params(zz):
        return tr.unpack(zz, sp, spec, scales)

    # Traced with the checks as NaN (as a fit traces its residuals): the two programs
    # then hold no host callback and the persistent cache keeps them across runs.
    with runtime_checks(False):
        r, jac = jax.jit(lambda zz: res.residuals_and_jacobian(zz, to_params, sd))(z)
        dense = jax.jit(jax.jacfwd(lambda zz: res(to_params(zz), sd)))(z)
        plain = res(to_params(z), sd)
    assert np.all(np.isfinite(r)) and np.all(np.isfinite(jac))
    np.testing.assert_allclose(r, plain, rtol=0, atol=1e-9 * np.max(abs(r)))
    np.testing.assert_allclose(jac, dense, rtol=0, atol=1e-9 * np.max(np.abs(dense)))
    assert jac.shape == (r.size, 2 + 2 * 2)
