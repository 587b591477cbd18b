"""xarray views and the `sweep.npz` round trip of small results (pure data layout).

The results are built from known arrays (no solve), so every value can be traced to
where the view must put it; the grid's own view is tested in test_grid*.py.
"""

import diffrax
import numpy as np
import pytest
from helpers import result_codes

from tendax.dynamics import LyapunovSpectrum
from tendax.mtu import ContractionResult
from tendax.string import SteadyState, StringParams, SweepResult, load_sweep, save_sweep
from tendax.tendon import StressStrain

B, F, T, P = 2, 3, 9, 2  # batch, frequencies, samples, Poincaré points


_codes = result_codes


@pytest.fixture
def sweep():
    rng = np.random.default_rng(0)
    freqs = np.array([1.0, 2.0, 4.0])
    ts = np.broadcast_to(np.arange(T) / 4 / freqs[:, None], (B, F, T))
    ys = rng.normal(size=(B, F, T, 4))
    return SweepResult(freqs=np.broadcast_to(freqs, (B, F)), ts=ts, ys=ys,
                       poincare=ys[:, :, 4:8:2], num_steps=np.arange(B * F).reshape(B, F),
                       result=_codes([[0, 0, 1], [0, 0, 0]]), n_transient=1, n_periods=P,
                       samples_per_period=4)


def test_sweep_view_puts_values_on_named_dims(sweep):
    params = StringParams(E=np.array([1e7, 2e7]))
    ds = sweep.to_xarray(params)
    assert ds.X2.dims == ("batch0", "freq", "sample") and ds.freq.attrs["units"] == "Hz"
    np.testing.assert_array_equal(ds.X2.values, sweep.ys[..., 1])
    np.testing.assert_array_equal(ds.poincare.sel(state="X1_dot").values,
                                  sweep.poincare[..., 2])
    np.testing.assert_array_equal(ds.result.values, [[0, 0, 1], [0, 0, 0]])
    assert ds.attrs["params_E"] == [1e7, 2e7] and ds.attrs["n_periods"] == P
    np.testing.assert_array_equal(ds.X1.sel(freq=2.0).values, sweep.ys[:, 1, :, 0])


def test_save_load_round_trips_a_batched_sweep(sweep, tmp_path):
    params = StringParams(E=np.array([1e7, 2e7]))
    path = save_sweep(tmp_path / "sweep.npz", sweep, params, solver="kvaerno5")
    saved = load_sweep(path)
    assert not isinstance(saved, dict) and saved["X1"].shape == (B, F, T)  # the plots' view
    res = saved.result
    for name in ("freqs", "ts", "ys", "poincare", "num_steps"):
        np.testing.assert_array_equal(getattr(res, name), getattr(sweep, name), err_msg=name)
    np.testing.assert_array_equal(res.result, [[0, 0, 1], [0, 0, 0]])
    assert (res.n_transient, res.n_periods, res.samples_per_period) == (1, P, 4)
    np.testing.assert_array_equal(saved.params.E, [1e7, 2e7])
    assert saved.params.Z == StringParams().Z and saved.settings["solver"] == "kvaerno5"
    # z0 = Z cos(2 pi f t) [P14, eq. 16]
    np.testing.assert_allclose(saved["z0"], StringParams().Z * np.cos(
        2 * np.pi * sweep.freqs[..., None] * sweep.ts), rtol=0, atol=1e-15)
    assert saved.to_xarray().X1.dims == ("batch0", "freq", "sample")


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04truncated", b"not a zip file"])
def test_load_of_a_damaged_file_names_it(tmp_path, content):
    path = tmp_path / "sweep.npz"
    path.write_bytes(content)
    with pytest.raises(ValueError, match="not a readable tendax sweep file") as err:
        load_sweep(path)
    assert str(path) in str(err.value)


def test_stress_strain_view_has_the_strain_coordinate():
    eps = np.broadcast_to(np.array([-0.01, 0.02, 0.04]), (2, 3))
    vals = {k: np.arange(6.0).reshape(2, 3) + i for i, k in enumerate(
        ("sigma_t", "sigma_f", "E_f", "E_t", "crimp_amplitude", "collagen_strain"))}
    ss = StressStrain(eps=eps, num_steps=np.ones((2, 3), int), **vals)
    ds = ss.to_xarray()
    assert ds.E_t.dims == ("batch0", "strain") and ds.E_t.attrs["units"] == "Pa"
    np.testing.assert_array_equal(ds.strain.values, [-0.01, 0.02, 0.04])
    assert float(ds.sigma_t.sel(strain=0.02).isel(batch0=1)) == vals["sigma_t"][1, 1]


def test_sweep_view_has_time_and_cycle_coordinates_and_state_units(sweep):
    ds = sweep.to_xarray()
    # t is a coordinate (each frequency its own times), cycle the shared periods
    assert "t" in ds.coords and ds.t.dims == ("freq", "sample") and ds.t.attrs["units"] == "s"
    np.testing.assert_array_equal(ds.t.values, sweep.ts[0])
    np.testing.assert_array_equal(ds.cycle.values, np.arange(T) / 4)
    # cycle = t f: the same for every frequency of this sweep (ts = k / (4 f))
    np.testing.assert_allclose(ds.t.values * sweep.freqs[0][:, None],
                               np.broadcast_to(ds.cycle.values, (F, T)), rtol=1e-15)
    one = ds.X1.isel(batch0=0).sel(freq=2.0).swap_dims(sample="t")
    assert float(one.sel(t=sweep.ts[0, 1, 3])) == sweep.ys[0, 1, 3, 0]
    assert str(ds.poincare.sel(state="X1_dot").state_units.values) == "m/s"
    assert list(ds.state_units.values) == ["m", "m", "m/s", "m/s"]
    frame = ds[["X1"]].isel(batch0=0).to_dataframe()
    assert "t" in frame.columns and len(frame) == F * T


def test_sweep_view_keeps_member_times_when_they_differ(sweep):
    other = SweepResult(freqs=sweep.freqs, ts=sweep.ts * np.array([1.0, 2.0])[:, None, None],
                        ys=sweep.ys, poincare=sweep.poincare, num_steps=sweep.num_steps,
                        result=sweep.result, n_transient=1, n_periods=P,
                        samples_per_period=4)
    ds = other.to_xarray()
    assert ds.t.dims == ("batch0", "freq", "sample")
    np.testing.assert_array_equal(ds.t.values[1], 2 * sweep.ts[1])


def test_contraction_view_is_over_time_with_units():
    ts = np.linspace(0, 0.5, 4)
    f = np.outer([10.0, 20.0], ts)
    r = ContractionResult(ts=np.broadcast_to(ts, (2, 4)), tendon_force=f, fiber_length=f,
                          fiber_velocity=f, pennation=f, tendon_length=f, mtu_length=f,
                          activation=f, state=f[..., None], num_steps=np.array([5, 6]),
                          result=_codes([0, 0]))
    ds = r.to_xarray()
    assert ds.tendon_force.dims == ("batch0", "time") and ds.pennation.attrs["units"] == "rad"
    assert float(ds.tendon_force.sel(time=ts[2]).isel(batch0=1)) == f[1, 2]
    frame = ds.isel(batch0=0).to_dataframe()
    assert frame.index.name == "time" and len(frame) == 4
    np.testing.assert_array_equal(frame["fiber_velocity"].values, f[0])
    named = r.to_xarray(muscles=("soleus", "gastroc"))  # the muscle axis, by name
    assert named.tendon_force.dims == ("muscle", "time")
    np.testing.assert_array_equal(named.tendon_force.sel(muscle="gastroc").values, f[1])
    with pytest.raises(ValueError, match="3 names for a result of batch shape"):
        r.to_xarray(muscles=("a", "b", "c"))


def test_steady_state_view_over_frequencies_and_named_dims():
    freqs = np.broadcast_to(np.array([1.0, 1.5, 2.0]), (2, 3))
    vals = {k: np.arange(6.0).reshape(2, 3) + i for i, k in enumerate(
        ("t_start", "n_periods", "x1_mean", "x1_amplitude", "x1_phase", "x1_residual",
         "x2_mean", "x2_amplitude", "x2_phase", "x2_residual"))}
    st = SteadyState(freqs=freqs, **vals)
    ds = st.to_xarray()
    assert ds.x2_amplitude.dims == ("batch0", "freq") and ds.freq.attrs["units"] == "Hz"
    assert float(ds.x1_amplitude.sel(freq=1.5).isel(batch0=1)) == vals["x1_amplitude"][1, 1]
    assert ds.x1_phase.attrs["units"] == "rad"
    # a batched one-frequency solve: name the axes; differing frequencies stay a variable
    one = SteadyState(freqs=np.array([1.0, 2.0]), **{k: v[0, :2] for k, v in vals.items()})
    ds1 = one.to_xarray(dims=("member",))
    assert "freq" not in ds1.coords and ds1.freqs.dims == ("member",)
    with pytest.raises(ValueError, match="dims"):
        one.to_xarray(dims=("a", "b"))


def test_lyapunov_view_has_qr_times_and_units():
    m, n_qr = 4, 5
    running = np.arange(n_qr * m, dtype=float).reshape(n_qr, m)
    ls = LyapunovSpectrum(exponents=running[-1], running=running,
                          ts_qr=np.arange(1, n_qr + 1) * 0.5, mean_trace=np.asarray(-1.0),
                          ts=np.arange(1, n_qr + 1) * 0.5, ys=np.zeros((n_qr, m)),
                          num_steps=np.asarray(10), result=diffrax.RESULTS.successful)
    ds = ls.to_xarray()
    assert ds.exponents.attrs["units"] == "1/s" and ds.running.dims == ("qr", "exponent")
    np.testing.assert_array_equal(ds.t_qr.values, ls.ts_qr)
    np.testing.assert_array_equal(ds.running.isel(qr=-1).values, ls.exponents)
