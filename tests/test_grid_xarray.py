"""xarray views and the `sweep.npz` round trip of small results (pure data layout).

The results are built from known arrays (no solve), so every value can be traced to
where the view must put it; the grid's own view is tested in test_grid*.py.
"""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tendax.mtu import FECResult
from tendax.string import StringParams, SweepResult, load_sweep, save_sweep
from tendax.tendon import StressStrain

B, F, T, P = 2, 3, 9, 2  # batch, frequencies, samples, Poincaré points


def _codes(codes):
    items = {0: diffrax.RESULTS.successful, 1: diffrax.RESULTS.max_steps_reached}
    flat = [items[int(c)] for c in np.ravel(codes)]
    stacked = jax.tree.map(lambda *v: jnp.stack(v), *flat)
    return jax.tree.map(lambda v: v.reshape(np.shape(codes)), stacked)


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


def test_fec_view_is_over_time():
    ts = np.linspace(0, 1, 5)
    force = np.outer([1.0, 2.0], ts)
    r = FECResult(ts=np.broadcast_to(ts, (2, 5)), force=force, elastic_force=force,
                  muscle_length=force, muscle_velocity=force, n_e=force, n_a=force,
                  tendon_elongation=force, num_steps=np.array([3, 4]),
                  result=_codes([0, 1]))
    ds = r.to_xarray()
    assert ds.force.dims == ("batch0", "time") and ds.time.attrs["units"] == "s"
    assert float(ds.force.sel(time=0.5).isel(batch0=1)) == 1.0
    np.testing.assert_array_equal(ds.result.values, [0, 1])
