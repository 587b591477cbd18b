"""`tendax.sweep_grid` (the string model through `tendax.grid.run_grid`): against scipy,
zarr store layout, resume, xarray view, CLI."""

import argparse

import numpy as np
import pytest
from helpers import string_reference

import tendax
from tendax.cli._grid import add_grid_parser
from tendax.grid._spec import STAT_NAMES
from tendax.string import StringParams

# Short trajectories (t1 = 3 periods - 1 sample, 0.7-1.4 s) keep the module fast.
AXES = {"freq": [2.0, 3.0, 4.0], "E": [10e6, 20e6], "eta": [1e8, 2e8]}
# max_steps is ~6x what these members take (~800 steps) and lets the CLI test reach a
# failure with the same compiled solve.
KW = dict(n_transient=1, n_periods=2, samples_per_period=4, rtol=1e-6, atol=1e-9,
          max_steps=5000, progress=False)
RESULT_NAMES = ("poincare",) + STAT_NAMES + ("num_steps", "result", "chunk", "done")


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    path = tmp_path_factory.mktemp("grid") / "grid.zarr"
    return path, tendax.sweep_grid(None, AXES, out=path, chunk_size=4, **KW)


def _assert_same(a, b, rtol):
    for name in RESULT_NAMES:
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=rtol,
                                   atol=0, err_msg=name)


def _assert_equivalent(a, b):
    """`a` ran the members of `b` in other batches (devices, chunks, order).

    A member's arithmetic does not depend on its batch-mates, but XLA vectorises
    batches of other sizes differently, and the adaptive step control can amplify
    the roundoff up to the solver tolerance (seen: 1e-7 of the amplitude): allow
    10 rtol of each quantity's amplitude over the grid. A misplaced member would be
    off by O(1).
    """
    tol = 10 * KW["rtol"]
    amp = np.max(np.abs(b.poincare), axis=(0, 1))
    assert np.all(np.abs(a.poincare - b.poincare) <= tol * amp), "poincare"
    for name in STAT_NAMES:
        x, y = getattr(a, name), getattr(b, name)
        amp = np.max(np.abs(b.x1_max if name.startswith("x1") else b.x2_min))
        assert np.all(np.abs(x - y) <= tol * amp), name
    np.testing.assert_allclose(a.num_steps, b.num_steps, rtol=0.1)  # same step budget
    for name in ("result", "done"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("member", [0, 11])
def test_grid_matches_scipy(grid, member):
    # Members 0 and 11 are opposite corners (2 Hz, 10 MPa, 1e8 and 4 Hz, 20 MPa,
    # 2e8). Error at most 2e-5 of each component's amplitude against
    # Radau at rtol 1e-11: rtol = 1e-6 per step over ~800 steps (seen: <= 2.3e-6).
    _, res = grid
    f, E, eta = (float(res.point(k)[member]) for k in ("freq", "E", "eta"))
    ts = (1 + np.arange(2 * 4) / 4) / f
    ref = string_reference(StringParams(E=E, eta=eta), f, ts[-1], ts)
    amp = np.max(np.abs(ref), axis=0)
    err = np.max(np.abs(res.poincare[member] - ref[::4]), axis=0) / amp
    assert np.all(err <= 2e-5), err
    x1, x2 = ref[:, 0], ref[:, 1]
    for name, want, scale in (
        ("x1_max", x1.max(), amp[0]), ("x1_min", x1.min(), amp[0]),
        ("x1_mean", x1.mean(), amp[0]), ("x2_max", x2.max(), amp[1]),
        ("x2_min", x2.min(), amp[1]), ("x2_mean", x2.mean(), amp[1]),
    ):
        assert abs(getattr(res, name)[member] - want) <= 2e-5 * scale, name
    assert res.result[member] == 0 and res.num_steps[member] > 0


def test_store_holds_result_and_layout(grid):
    import zarr

    path, res = grid
    g = zarr.open_group(str(path), mode="r")
    names = {k for k, _ in g.arrays()}
    assert names == {"order", "done", "poincare", *STAT_NAMES, "num_steps", "result"}
    # One zarr chunk per run chunk along the member axis.
    assert g["poincare"].chunks == (4, 2, 4) and g["done"].chunks == (4,)
    assert g.attrs["tendax_grid"]["axes"]["E"] == AXES["E"]
    loaded = tendax.GridResult.load(path)
    _assert_same(loaded, res, rtol=0)  # the store is the result, bit for bit
    assert loaded.meta == res.meta and loaded.shape == (3, 2, 2)
    assert res.poincare.shape == (12, 2, 4) and res.done.all()
    # 12 members in chunks of 4: chunk ids 0, 1, 2, four members each.
    np.testing.assert_array_equal(np.bincount(res.chunk), [4, 4, 4])
    # C-order flattening: reshape puts axis values back on their grid index.
    np.testing.assert_array_equal(res.reshape(res.point("E"))[:, 1, :], 20e6)
    np.testing.assert_array_equal(res.reshape(res.point("freq"))[2], 4.0)


def test_xarray_view_has_axes_units_and_outputs(grid):
    path, res = grid
    ds = tendax.grid.open(path)
    assert ds.sizes["freq"] == 3 and ds.sizes["E"] == 2 and ds.sizes["eta"] == 2
    assert ds.freq.attrs["units"] == "Hz" and ds.E.attrs["units"] == "Pa"
    assert ds.x2_mean.attrs["units"] == "m"
    np.testing.assert_array_equal(ds.poincare.values, res.reshape(res.poincare))
    # Selection by value picks the member at that grid point.
    sel = ds.x2_mean.sel(E=19e6, method="nearest").sel(freq=3.0, eta=2e8)
    i = np.flatnonzero((res.point("E") == 20e6) & (res.point("freq") == 3.0)
                       & (res.point("eta") == 2e8))[0]
    assert float(sel) == res.x2_mean[i]
    assert list(ds.state.values) == ["X1", "X2", "X1_dot", "X2_dot"]


def test_unsorted_run_gives_same_members_and_sort_groups_by_cost(grid):
    _, res = grid
    plain = tendax.sweep_grid(None, AXES, out=None, chunk_size=4, sort=False, **KW)
    _assert_equivalent(plain, res)
    # Grid order: members 0-3, 4-7, 8-11 form the chunks.
    np.testing.assert_array_equal(plain.chunk, np.arange(12) // 4)
    # Sorted: chunks follow the expected cost t1 alpha / beta^0.3 ~ E / (eta^0.3 f)
    # (the benchmark measures what this saves).
    cost = res.point("E") * res.point("eta") ** -0.3 / res.point("freq")
    np.testing.assert_array_equal(res.chunk[np.argsort(cost, kind="stable")],
                                  np.arange(12) // 4)


def test_complete_file_is_not_rerun_and_shows_progress(grid, capsys):
    path, res = grid
    again = tendax.sweep_grid(None, AXES, out=path, chunk_size=4, **{**KW,
                                                                      "progress": True})
    _assert_same(again, res, rtol=0)
    assert "12/12" in capsys.readouterr().err


@pytest.mark.parametrize("change", [{"axes": {**AXES, "E": [10e6, 30e6]}},
                                    {"rtol": 1e-7}, {"n_periods": 3}])
def test_resume_with_other_grid_raises(grid, change):
    path, _ = grid
    kw = {**KW, **{k: v for k, v in change.items() if k != "axes"}}
    with pytest.raises(ValueError, match="different grid"):
        tendax.sweep_grid(None, change.get("axes", AXES), out=path, **kw)


def test_resume_from_foreign_file_raises(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, x=np.zeros(3))
    with pytest.raises(ValueError, match="not a tendax grid store"):
        tendax.sweep_grid(None, AXES, out=path, **KW)
    assert np.load(path)["x"].shape == (3,)  # untouched


@pytest.mark.parametrize("axes, kw, match", [
    ({"E": [1e7]}, {}, "freq"),
    ({"freq": [1.0], "K": [1.0]}, {}, "unknown grid axis"),
    ({"freq": [1.0, -2.0]}, {}, "freq"),
    ({"freq": []}, {}, "non-empty"),
    ({"freq": [1.0], "E": [-1.0]}, {}, "StringParams.E"),
    ({"freq": [1.0]}, {"chunk_size": 0}, "chunk_size"),
    ({"freq": [1.0]}, {"n_periods": 0}, "n_periods"),
    ({"freq": [1.0]}, {"forcing": "both"}, "forcing"),
    ({"freq": [1.0]}, {"params": StringParams(E=np.array([1e7, 2e7]))}, "scalar"),
])
def test_bad_input_raises(axes, kw, match):
    params = kw.pop("params", None)
    with pytest.raises(ValueError, match=match):
        tendax.sweep_grid(params, axes, out=None, progress=False, **kw)


def test_several_devices_are_refused():
    import jax

    with pytest.raises(ValueError, match="executor=dask"):
        tendax.sweep_grid(None, AXES, out=None, devices=[jax.devices()[0]] * 2, **KW)


def test_max_chunks_then_resume_matches_full_run(grid, tmp_path):
    path, res = grid
    part = tmp_path / "part.zarr"
    first = tendax.sweep_grid(None, AXES, out=part, chunk_size=4, max_chunks=1, **KW)
    assert first.done.sum() == 4 and np.all(np.isnan(first.x1_max[~first.done]))
    again = tendax.sweep_grid(None, AXES, out=part, chunk_size=4, **KW)
    _assert_same(again, res, rtol=0)  # same chunks, same compiled solve: bit for bit


def test_cli_grid_reports_failed_members(grid, tmp_path, capsys):
    parser = argparse.ArgumentParser()
    add_grid_parser(parser.add_subparsers(dest="action", required=True))
    out = tmp_path / "cli.zarr"
    # The module's settings (one compiled solve). 1 mHz means t1 = 1750 s, ~6000
    # periods of the 3.46 Hz longitudinal mode: far more than max_steps = 5000 allow
    # any accurate solver, while 4 Hz takes ~500-800 steps.
    args = parser.parse_args([
        "grid", "--freqs", "0.001,4", "--E", "10e6:20e6:10e6", "--axis", "Z=0.01",
        "--periods", "2", "--transient", "1", "--samples", "4", "--chunk", "4",
        "--max-steps", "5000", "--out", str(out), "--no-progress",
    ])
    with pytest.warns(RuntimeWarning, match="2 of 4 members failed"):
        assert args.func(args) == 0
    assert "grid 2x2x1 (freq, E, Z): 4/4 done, 2 failed" in capsys.readouterr().out
    res = tendax.GridResult.load(out)
    np.testing.assert_array_equal(res.axes["E"], [10e6, 20e6])
    assert res.meta["settings"]["max_steps"] == 5000
    # Failed members are flagged and NaN, never silently wrong numbers.
    slow = res.point("freq") == 0.001
    assert np.all(res.result[slow] != 0) and np.all(np.isnan(res.x1_max[slow]))
    # The 4 Hz members match the module grid's (same settings; roundoff as in
    # _assert_equivalent).
    _, ref = grid
    i = [int(np.flatnonzero((ref.point("freq") == 4.0) & (ref.point("E") == E)
                            & (ref.point("eta") == 2e8))[0]) for E in (10e6, 20e6)]
    np.testing.assert_allclose(res.x1_max[~slow], ref.x1_max[i], rtol=10 * KW["rtol"])


def test_compile_chunk_is_the_grid_solve(grid):
    import zarr

    path, res = grid
    kw = {k: v for k, v in KW.items() if k != "progress"}
    # The module grid's chunk size and settings: the same cached program, not a new compile.
    compiled = tendax.grid.compile_chunk(4, **kw)
    # The chunk solve sweep_grid runs (members x (X1, X2, X1', X2') Poincaré points),
    # compiled ahead of time; its memory use is what sizes chunk_size.
    assert compiled.memory_analysis().temp_size_in_bytes > 0
    model = tendax.grid.string_model(**kw)
    idx = np.asarray(zarr.open_group(str(path), mode="r")["order"][:4])  # the first chunk
    values = tendax.grid._run.member_values(model, AXES, idx)
    out = compiled(model.params, values)
    assert out["poincare"].shape == (4, KW["n_periods"], 4) and np.all(out["result"] == 0)
    # Run on the first chunk's members it gives what the grid stored for them, bit for bit.
    np.testing.assert_array_equal(out["poincare"], res.poincare[idx])
    np.testing.assert_array_equal(out["num_steps"], res.num_steps[idx])


def test_lyapunov_grid_trace_is_minus_beta_of_each_member():
    # The Jacobian of [P14, eq. 17] has trace -beta(eta) everywhere, so the mean trace
    # that lyapunov_spectrum integrates along each member's trajectory must be
    # -beta of that member's eta: checks that the axis values reach the solve. The
    # identity holds over any window, so one period, no transient, two QR intervals
    # (the cost is the one compile, ~1 s of solving).
    model = tendax.grid.lyapunov_model(n_periods=1, transient=0.0, n_qr=2, rtol=1e-6,
                                       atol=1e-9)
    res = tendax.grid.run_grid(model, {"freq": [2.0, 3.0], "eta": [1e8, 2e8]},
                               chunk_size=4, progress=False)
    assert np.all(res.result == 0)
    beta = np.asarray(StringParams(eta=res.point("eta")).beta)
    np.testing.assert_allclose(res.mean_trace, -beta, rtol=1e-9)
    # The exponents sum to the mean trace (the last one comes from it, [P14, eq. 17]).
    np.testing.assert_allclose(res.exponents.sum(axis=1), res.mean_trace, rtol=1e-12)
    # Finite-time estimates over 1 period: not converged, so only finiteness here.
    assert res.exponents.shape == (4, 4) and np.all(np.isfinite(res.exponents))
    ds = res.to_xarray()
    assert ds.exponents.dims == ("freq", "eta", "exponent")


def test_tidy_dataframe_has_one_row_per_member_and_state_units(grid):
    path, res = grid
    ds = tendax.grid.open(path)
    assert list(ds.state_units.values) == ["m", "m", "m/s", "m/s"]
    frame = res.to_dataframe()
    # member scalars once per member, not repeated over the Poincaré section axes
    assert len(frame) == res.size and list(frame.index.names) == list(res.axes)
    assert "poincare" not in frame.columns and "x2_mean" in frame.columns
    row = frame.loc[(3.0, 20e6, 2e8)]
    i = np.flatnonzero((res.point("E") == 20e6) & (res.point("freq") == 3.0)
                       & (res.point("eta") == 2e8))[0]
    assert row["x2_mean"] == res.x2_mean[i] and bool(row["done"])
    long = res.to_dataframe("poincare")
    assert len(long) == res.size * res.poincare.shape[1] * 4
    assert list(long.index.names) == [*res.axes, "section", "state"]
    with pytest.raises(ValueError, match="unknown output 'nope'"):
        res.to_dataframe("nope")
