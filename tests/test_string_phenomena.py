"""The phenomena 1-7 that [P14] reports (MODELS.md §1), each with a stated threshold."""

import math

import numpy as np
import pytest

from tendax.dynamics import count_distinct, section_spread
from tendax.string import StringParams, simulate, sweep

P = StringParams.human_tendon()
F_N = math.sqrt(float(P.omega_n2)) / (2 * math.pi)  # 3.455 Hz
SPP = 64
MID = np.array([1.5, 1.625, 1.75, 1.875, 2.0, 3.0])
LOW = np.array([0.25, 0.5, 1.0])


@pytest.fixture(scope="module")
def mid():
    # 40 periods at 1.75 Hz (22.9 s) cover one beat period 1/|2f - f_n| = 22 s.
    return sweep(P, MID, n_periods=40, n_transient=5, samples_per_period=SPP)


@pytest.fixture(scope="module")
def low():
    return sweep(P, LOW, n_periods=16, n_transient=4, samples_per_period=SPP)


def _kept(res, i):
    start = res.n_transient * SPP
    return np.asarray(res.ts[i][start:]), np.asarray(res.ys[i][start:])


def test_1_low_frequency_displacement_is_unphysiological():
    # f = 0.125 Hz: |X2| about an order of magnitude above Z = 1 cm and of the order of
    # L = 15 cm; the small-slope assumption |dx1/dz| = pi |X1| / L << 1 fails.
    ts = np.linspace(0, 16.0, 1025)
    ys = np.asarray(simulate(P, 0.125, 16.0, ts=ts).ys)
    x2max = np.max(np.abs(ys[:, 1]))
    assert x2max >= 5 * float(P.Z)  # measured 5.65 Z
    assert x2max >= 0.3 * float(P.L)  # measured 0.38 L
    assert math.pi * np.max(np.abs(ys[:, 0])) / float(P.L) >= 1.0  # measured 1.23


def test_2_frequency_shift_between_forcing_and_mass(low, mid):
    # X2's dominant frequency is not the forcing frequency: X1^2 drives it at 2f (or f_n).
    for res, freqs in ((low, LOW), (mid, MID)):
        for i, f in enumerate(freqs):
            t, y = _kept(res, i)
            x = y[:, 1] - y[:, 1].mean()
            spec = np.abs(np.fft.rfft(x * np.hanning(x.size)))
            peak = np.fft.rfftfreq(x.size, t[1] - t[0])[np.argmax(spec)]
            bin_width = 1.0 / (t[-1] - t[0])
            # >= 10 % of f and >= 3 bins away from f (at 3 Hz the peak is f_n = 3.45 Hz)
            assert abs(peak - f) >= max(0.1 * f, 3 * bin_width), (f, peak)
            near = min(abs(peak - 2 * f), abs(peak - F_N))
            assert near <= 2 * bin_width, (f, peak)


def _modulation_depth(res, i):
    _, y = _kept(res, i)
    periods = y[: (y.shape[0] // SPP) * SPP, 1].reshape(-1, SPP)
    amp = np.ptp(periods, axis=1)
    return (amp.max() - amp.min()) / amp.max()


def test_3_x2_beats_between_1p5_and_2_hz(low, mid):
    # Beating: the per-period amplitude of X2 is modulated by >= 60 % over 1.5-2 Hz
    # (measured 0.64-0.95), strongest where 2f is closest to f_n (1.75 Hz), and weakly
    # (<= 25 %) away from the 2f ~ f_n resonance (measured 0.01-0.2).
    depth_mid = [_modulation_depth(mid, i) for i in range(len(MID))]
    depth_low = [_modulation_depth(low, i) for i in range(len(LOW))]
    for f, d in zip(MID[:5], depth_mid[:5], strict=True):
        assert d >= 0.6, (f, d)
    assert int(np.argmax(depth_mid)) == 2  # 1.75 Hz
    assert max(depth_low) <= 0.25 and depth_mid[-1] <= 0.25


def test_4_z0_and_x1_in_quadrature_at_1p75_hz(mid):
    # Phase of X1's fundamental against z0 = Z cos(2 pi f t): 90 deg within 1 deg.
    t, y = _kept(mid, 2)
    w = 2 * math.pi * 1.75
    c1 = np.sum(y[:, 0] * np.exp(-1j * w * t))
    c0 = np.sum(np.cos(w * t) * np.exp(-1j * w * t))
    phase = math.degrees(np.angle(c1 / c0))
    assert abs(abs(phase) - 90.0) <= 1.0, phase


def test_5_x2_is_mostly_negative(low, mid):
    # Mean X2 < 0 and X2 < 0 more than half of the time at every frequency (measured
    # 52-91 %); at f <= 1 Hz at least 70 % of the time.
    for res, freqs in ((low, LOW), (mid, MID)):
        for i, f in enumerate(freqs):
            _, y = _kept(res, i)
            assert y[:, 1].mean() < 0, f
            frac = np.mean(y[:, 1] < 0)
            assert frac > 0.5, (f, frac)
            if f <= 1.0:
                assert frac >= 0.7, (f, frac)


def test_6_x1_poincare_points_cluster_sub_millimetre(low, mid):
    # Single closed X1 orbit: Poincaré spread of X1 below 0.1 mm (paper: sub-mm),
    # while X1 itself swings by millimetres.
    for res in (low, mid):
        spread = np.asarray(section_spread(res.poincare))[:, 0]
        amplitude = np.ptp(np.asarray(res.ys)[:, :, 0], axis=1)
        assert np.all(spread <= 1e-4), spread
        assert np.all(amplitude >= 2e-3), amplitude


def _conic_singular_values(points):
    x, y = points[:, 0], points[:, 1]
    x = (x - x.mean()) / x.std()
    y = (y - y.mean()) / y.std()
    design = np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)], axis=1)
    return np.linalg.svd(design, compute_uv=False)


def test_7_x2_poincare_points_lie_on_a_closed_curve(low, mid):
    # Torus, not chaos: at 1.5-2 Hz the 40 (X2, X2') section points are all distinct and
    # lie on one ellipse: the smallest singular value of the conic design matrix is
    # <= 2 % of the largest (measured 0.05-0.6 %) while the next one is >= 10 %
    # (a single conic, not a degenerate line pair). At 0.25 Hz the X2 orbit is nearly
    # closed: section spread <= 1 % of the X2 swing (measured 0.4 %).
    for i, f in enumerate(MID[:5]):
        pts = np.asarray(mid.poincare[i])[:, [1, 3]]
        s = _conic_singular_values(pts)
        assert s[-1] / s[0] <= 0.02 and s[-2] / s[0] >= 0.1, (f, s / s[0])
        if f in (1.5, 1.75):  # not locked: every point distinct at 1e-6 m, 1e-5 m/s
            assert count_distinct(pts, tol=[1e-6, 1e-5]) == 40
    spread = float(np.ptp(np.asarray(low.poincare[0])[:, 1]))
    swing = float(np.ptp(np.asarray(low.ys[0])[:, 1]))
    assert spread <= 0.01 * swing, (spread, swing)
