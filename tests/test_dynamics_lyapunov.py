"""Lyapunov spectra against known values: Lorenz, linear systems, a limit cycle, [P14]."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tendax
from tendax.dynamics import lyapunov_spectrum
from tendax.string import StringParams, vector_field


def lorenz(t, y, args):
    sigma, rho, beta = args
    return jnp.stack([
        sigma * (y[1] - y[0]), y[0] * (rho - y[2]) - y[1], y[0] * y[1] - beta * y[2]
    ])


@pytest.fixture(scope="module")
def lorenz_spectrum():
    # All three exponents from the QR ("qr"), so their sum is an independent check of
    # Liouville's formula (tr J = -(sigma + 1 + beta) everywhere).
    return lyapunov_spectrum(
        lorenz, jnp.ones(3), (10.0, 28.0, 8.0 / 3.0), t_transient=10.0, t1=210.0,
        n_qr=200, rtol=1e-6, atol=1e-8, last_exponent="qr",
    )


def test_lorenz_spectrum(lorenz_spectrum):
    lam = np.asarray(lorenz_spectrum.exponents)
    # Reference 0.9056 (Sprott, "Chaos and time-series analysis", 2003). A finite-time
    # estimate over 200 time units scatters by about 1% about it; 2.5% allows that.
    assert abs(lam[0] - 0.9056) < 0.025 * 0.9056
    # The flow direction's exponent is exactly 0; its finite-time value decays ~ 1/T.
    assert abs(lam[1]) < 0.02
    # Sum = <tr J> = -(10 + 1 + 8/3); the QR sum differs only by the tangent
    # integration error (rtol 1e-6 per step over ~1e4 steps).
    assert abs(lam.sum() + 41.0 / 3.0) < 1e-3
    assert abs(float(lorenz_spectrum.mean_trace) + 41.0 / 3.0) < 1e-12


def linear_field(t, y, args):
    (a,) = args
    return a @ y


def non_normal(eigenvalues, seed):
    # A = S diag(eigenvalues) S^-1 with a non-orthogonal S: the exponents are the
    # eigenvalues, but the frame has to turn into the (non-orthogonal) eigenbasis.
    s = np.eye(3) + 0.6 * np.random.default_rng(seed).standard_normal((3, 3))
    return s @ np.diag(eigenvalues) @ np.linalg.inv(s)


@pytest.fixture(scope="module")
def linear_spectra():
    eig = np.array([
        [-0.2, -0.7, -1.5],
        [-0.4, -1.4, -3.0],  # 2 A over half the time: A over [0, 200] time-rescaled
        [-0.5, -1.0, -1.0e6],  # stiff: the last exponent only from the trace
    ])
    a = non_normal(eig[0], 1)
    mats = jnp.asarray(np.stack([a, 2 * a, non_normal(eig[2], 2)]))
    t1 = jnp.array([200.0, 100.0, 200.0])
    # throw=False under the transform: a failure gives NaN (the comparison then fails) and
    # the program holds no host callback, so the persistent cache keeps it across runs.
    run = jax.vmap(lambda a, t1: lyapunov_spectrum(
        linear_field, jnp.ones(3), (a,), t_transient=0.0, t1=t1, n_qr=100,
        rtol=1e-8, atol=1e-12, throw=False,
    ))
    return eig, run(mats, t1)


def test_linear_exponents_are_eigenvalues(linear_spectra):
    eig, spec = linear_spectra
    lam = np.asarray(spec.exponents)
    assert lam.shape == (3, 3)
    # The finite-time error is log(conditioning of the eigenbasis) / T ~ 1/200.
    np.testing.assert_allclose(lam[0], eig[0], atol=0.02)
    np.testing.assert_allclose(lam[2, :2], eig[2, :2], atol=0.02)
    # Vmapped over a parameter and t1: 2 A over [0, 100] is A over [0, 200] in time
    # s = 2 t, QR times included, so its exponents are exactly twice A's (up to the
    # solver tolerance, rtol 1e-8, accumulated over ~1e3 steps).
    np.testing.assert_allclose(lam[1], 2 * lam[0], rtol=1e-5)


def test_stiff_exponent_from_trace(linear_spectra):
    eig, spec = linear_spectra
    lam = np.asarray(spec.exponents)[2]
    # -1e6 1/s: a QR of the stiff tangent vector would see exp(-1e6 * 2 s) = 0; the
    # trace gives it to the accuracy of the other two (0.02 absolute).
    assert abs(lam[2] - eig[2, 2]) < 0.05
    assert abs(float(spec.mean_trace[2]) - eig[2].sum()) < 1e-6 * 1e6


def hopf(t, y, args):
    # z' = (mu + i omega) z - (1 + i b) |z|^2 z: r' = mu r - r^3, theta' = omega - b r^2.
    mu, omega, b = args
    x, v = y[0], y[1]
    r2 = x**2 + v**2
    return jnp.stack([mu * x - omega * v - r2 * (x - b * v),
                      omega * x + mu * v - r2 * (b * x + v)])


def test_hopf_limit_cycle_has_a_zero_exponent():
    # On the cycle r = sqrt(mu) the exponents are 0 (phase) and -2 mu (radial),
    # analytically; b = 1 adds shear so the Floquet vectors are not orthogonal.
    spec = lyapunov_spectrum(
        hopf, jnp.array([0.3, 0.0]), (1.0, 2.0, 1.0), t_transient=20.0, t1=120.0,
        n_qr=100, rtol=1e-8, atol=1e-10, last_exponent="qr",
    )
    lam = np.asarray(spec.exponents)
    # Finite-time error ~ log(frame misalignment) / T with T = 100.
    assert abs(lam[0]) < 0.01
    assert abs(lam[1] + 2.0) < 0.02
    # Mean trace 2 mu - 4 r^2 = -2 mu on the cycle.
    assert abs(float(spec.mean_trace) + 2.0) < 1e-6


N_STRING = 20


@pytest.fixture(scope="module")
def string_spectra():
    p = StringParams()
    freqs = jnp.array([1.5, 2.0])

    def one(f):
        # throw=False as in `tendax.string.lyapunov_sweep`: the same compiled solve, which
        # the CLI test below reuses (the tests check the result codes instead).
        return lyapunov_spectrum(
            vector_field, jnp.zeros(4), (p, f, "additive"), t_transient=5.0 / f,
            t1=(5.0 + N_STRING) / f, n_qr=N_STRING, saves_per_interval=16, throw=False,
        )

    return p, freqs, jax.vmap(one)(freqs)


def test_string_stiff_exponent_is_minus_beta(string_spectra):
    p, _, spec = string_spectra
    assert np.all(np.asarray(spec.result == diffrax.RESULTS.successful))
    beta = float(p.beta)
    # tr J = -beta exactly ([P14, eq. 17]: only dX3'/dX3 on the diagonal).
    np.testing.assert_allclose(spec.mean_trace, -beta, rtol=1e-12)
    # The stiff exponent: -beta plus the slow ones, which are O(0.1) 1/s.
    np.testing.assert_allclose(spec.exponents[:, 3], -beta, rtol=1e-7)
    assert np.all(np.abs(np.asarray(spec.exponents[:, :3])) < 1.0)


def test_string_slow_volume_rate_matches_reduced_model(string_spectra):
    # With beta >> everything, X1' = X3 relaxes onto the slow manifold
    # beta X3 = -alpha (X2 X1 + W X1^3 + z0) [P14, eq. 17], whose 3-D flow in
    # (X1, X2, X4) has divergence -(alpha/beta)(X2 + 3 W X1^2). The three QR
    # exponents measure the growth of 3-volumes, so over any window after the frame
    # has aligned their sum rate equals the time average of that divergence.
    p, freqs, spec = string_spectra
    alpha, beta, w = float(p.alpha), float(p.beta), float(p.W)
    half = N_STRING // 2
    for b in range(len(freqs)):
        t = np.asarray(spec.ts_qr[b])
        logsum = np.asarray(spec.running[b, :, :3].sum(axis=1)) * (t - t[0] + t[1] - t[0])
        rate = (logsum[-1] - logsum[half - 1]) / (t[-1] - t[half - 1])
        ys = np.asarray(spec.ys[b])
        window = ys[half * 16 :]  # saves of the second half (16 per interval)
        divergence = -(alpha / beta) * np.mean(window[:, 1] + 3 * w * window[:, 0] ** 2)
        # The sampled mean (16 points per forcing period) and the frame's O(0.2)
        # slaved-metric factor at the window ends bound the mismatch by ~1e-3 1/s.
        assert abs(rate - divergence) < 2e-3 + 0.05 * abs(divergence), (rate, divergence)


def test_bad_input_raises():
    with pytest.raises(ValueError, match="t_transient"):
        lyapunov_spectrum(lorenz, jnp.ones(3), (10.0, 28.0, 8 / 3), t_transient=5.0,
                          t1=1.0)
    with pytest.raises(ValueError, match="n_exponents"):
        lyapunov_spectrum(lorenz, jnp.ones(3), (10.0, 28.0, 8 / 3), t_transient=0.0,
                          t1=1.0, n_exponents=4)
    with pytest.raises(ValueError, match="last_exponent"):
        lyapunov_spectrum(lorenz, jnp.ones(3), (10.0, 28.0, 8 / 3), t_transient=0.0,
                          t1=1.0, last_exponent="svd")
    with pytest.raises(ValueError, match="y0"):
        lyapunov_spectrum(lorenz, jnp.ones((3, 1)), (10.0, 28.0, 8 / 3),
                          t_transient=0.0, t1=1.0)


def test_out_of_steps_raises():
    with pytest.raises(tendax.SolverError, match="max_steps"):
        lyapunov_spectrum(lorenz, jnp.ones(3), (10.0, 28.0, 8 / 3), t_transient=0.0,
                          t1=10.0, n_qr=200, rtol=1e-6, atol=1e-8, last_exponent="qr",
                          max_steps=2)


def test_cli_lyapunov_table_and_files(tmp_path):
    import argparse
    import json

    from tendax.cli._lyapunov import add_lyapunov_parser

    parser = argparse.ArgumentParser()
    string = parser.add_subparsers().add_parser("string")
    add_lyapunov_parser(string.add_subparsers())
    # Same static solve settings as `string_spectra` (20 intervals, 16 saves, batched
    # times), so the vmapped solve can reuse its compilation.
    args = parser.parse_args([
        "string", "lyapunov", "--freqs", "1.5,2", "--window", "10", "--transient", "3",
        "--intervals", str(N_STRING), "--saves", "16", "--max-steps", "100000",
        "--batch", "2", "--out", str(tmp_path),
    ])
    assert args.func(args) == 0
    data = json.loads((tmp_path / "lyapunov.json").read_text())
    beta = float(StringParams().beta)
    assert [r["freq"] for r in data["results"]] == [1.5, 2.0]
    for r in data["results"]:
        assert abs(r["exponents"][3] / -beta - 1) < 1e-7
        assert 0.0 <= r["rho"] < 1.0
        # Two independent reads of f_free / f: the section's rotation number, lifted,
        # and the X2 spectral peak off the forcing harmonics (bin 1/window = 0.1 Hz,
        # interpolated to a fraction of a bin: 0.05 in f_free/f is ~1 bin).
        spectral = np.load(tmp_path / "lyapunov.npz")["free_peak_ratio"]
        assert np.all(np.abs(spectral - [x["free_ratio"] for x in data["results"]]) < 0.05)
    from tendax.cli._lyapunov import LEGEND

    # header, rule, two rows; a blank line and the legend of the columns
    assert (tmp_path / "lyapunov.md").read_text().count("\n") == 5 + len(LEGEND)
    assert (tmp_path / "lyapunov.png").stat().st_size > 10_000


def test_undecided_sign_warns_naming_the_window():
    """`lyapunov_sweep` warns where its window cannot judge the sign of lambda1 (a
    20 s window: bias 2/T = 0.1 1/s > 5 % of f), and is silent where it can."""
    import warnings

    from tendax import PlausibilityWarning
    from tendax._internal._verdict import warn_if_undecided

    def rows(window, spread, lam1):
        return dict(freqs=np.array([1.0, 1.5, 2.0]),
                    exponents=np.array([[lam1, -0.1, -0.2, -3.0]] * 3),
                    spread=np.full((3, 4), spread), window=np.full(3, window))

    with pytest.warns(PlausibilityWarning, match=r"The window \(20 s, 20-40 forcing periods\) "
                      r"is too short to judge the sign of λ1 at every frequency.*longer "
                      r"`window`: more than 40 forcing periods"):
        warn_if_undecided(rows(20.0, 0.02, 0.08))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_if_undecided(rows(400.0, 1e-4, 0.001))  # decided: no warning
        warn_if_undecided(rows(20.0, 0.001, 0.5))  # clearly chaotic: no warning
