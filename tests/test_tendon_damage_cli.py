"""Fibril damage around the library: the figure (`tendax.plot.plot_damage`), the command
`tendax tendon failure`, the rupture grid (`tendax.grid.rupture_model`) and the
pathology presets, each checked by number against `tendax.tendon`'s functions.

One small tendon (human patellar, default Weibull failure), 61 strains and one
load-unload-reload cycle, computed once per module; the command runs once, in-process.
"""

import json
import types

import matplotlib.pyplot as plt
import numpy as np
import pytest
from test_figures_layout import layout_problems

from tendax.tendon import (
    TendonParams,
    WeibullFailure,
    damage_curve,
    damage_cycle,
    rupture_force,
    rupture_strain,
)

POINTS = 61
CYCLE = (0.065, 0.0, 0.1)


@pytest.fixture(scope="module")
def lib():
    """The library's numbers for the inputs the command gets (same shapes: the command
    reuses these compiled solves)."""
    from tendax.cli._tendon import _cycle_path

    p, f = TendonParams.human_patellar(), WeibullFailure()
    complete = float(rupture_strain(p, f, 0.999))
    eps = np.linspace(0.0, 1.15 * complete, POINTS)
    ts, path = _cycle_path(CYCLE, POINTS)
    return types.SimpleNamespace(
        params=p, failure=f, eps=eps, curve=damage_curve(p, f, eps),
        cycle=damage_cycle(p, f, path, ts), strain=float(rupture_strain(p, f)),
        force=float(rupture_force(p, f)), complete=complete)


# -- the figure ------------------------------------------------------------------


def _line(ax, start):
    return next(line for line in ax.get_lines() if line.get_label().startswith(start))


def test_figure_shows_the_softer_reload_and_the_rupture_point(lib):
    from tendax.plot import plot_damage

    stress = lib.force / lib.params.A_t
    fig = plot_damage(lib.curve, lib.cycle, rupture=(lib.strain, stress))
    top, bottom = fig.axes
    ve, vs = _line(top, "virgin").get_data()
    re, rs = _line(top, "unload").get_data()
    np.testing.assert_allclose(ve, 100 * lib.eps)  # strain in %, stress in MPa
    np.testing.assert_allclose(vs, np.asarray(lib.curve.sigma_t) / 1e6)
    # The reload lies below the virgin curve at the same strain (the damaged path).
    ok = np.isfinite(rs) & (re > 0.5)
    assert ok.sum() > 20
    assert np.all(rs[ok] < np.interp(re[ok], ve, vs) - 0.5)
    # The marked rupture point is rupture_strain, and its stress F / A_t, at D = 0.5.
    x, y = _line(top, "rupture").get_data()
    np.testing.assert_allclose([x[0], y[0]], [100 * lib.strain, stress / 1e6], rtol=1e-12)
    assert "D = 0.5" in _line(top, "rupture").get_label()
    dx, dy = bottom.get_lines()[2].get_data()  # virgin, cycle, rupture marker
    np.testing.assert_allclose([dx[0], dy[0]], [100 * lib.strain, 0.5])
    # The peak marker is the largest stress of the virgin path.
    px, py = _line(top, "peak").get_data()
    assert py[0] == pytest.approx(vs.max()) and "MPa" in top.get_ylabel()
    assert "%" in bottom.get_xlabel() and "damage" in bottom.get_ylabel()
    assert not layout_problems(fig)
    plt.close(fig)


# -- the command -----------------------------------------------------------------


@pytest.fixture(scope="module")
def cli(tmp_path_factory, lib):
    from tendax.cli import main

    out = tmp_path_factory.mktemp("failure")
    assert main(["tendon", "failure", "--out", str(out), "--points", str(POINTS)]) == 0
    summary = json.loads((out / "failure_summary.json").read_text())
    return out, summary, dict(np.load(out / "failure_curve.npz"))


def test_failure_files_written(cli):
    out, _, _ = cli
    for name, size in (("failure_curve.npz", 5000), ("failure_summary.json", 500),
                       ("failure.png", 20000)):
        assert (out / name).stat().st_size > size, name


def test_failure_summary_against_the_library(cli, lib):
    _, s, d = cli
    assert s["preset"] == "human_patellar" and s["failure"]["distribution"] == "WeibullFailure"
    np.testing.assert_allclose(s["rupture_strain"], lib.strain, rtol=1e-13)
    np.testing.assert_allclose(s["rupture_force_N"], lib.force, rtol=1e-13)
    np.testing.assert_allclose(s["complete_rupture_strain"], lib.complete, rtol=1e-13)
    k = int(np.argmax(lib.curve.sigma_t))
    np.testing.assert_allclose([s["peak_stress_Pa"], s["peak_strain"]],
                               [float(lib.curve.sigma_t[k]), lib.eps[k]], rtol=1e-13)
    # The curve file: the virgin path and the cycle as the library computes them.
    np.testing.assert_allclose(d["sigma_t"], lib.curve.sigma_t, rtol=1e-13)
    np.testing.assert_allclose(d["damage"], lib.curve.damage, rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(d["cycle_sigma_t"], lib.cycle.sigma_t, rtol=1e-13)
    np.testing.assert_allclose(d["cycle_eps"].max(), CYCLE[-1])
    assert s["rupture_force_gradient_units"] == {"V_f": "N", "r_a": "N", "L_o": "N/m",
                                                 "r_f": "N/m", "E_hat": "N/Pa"}


def test_failure_gradient_against_central_differences(cli, lib):
    import equinox as eqx

    _, s, _ = cli
    for name, grad in s["rupture_force_gradient"].items():
        x = float(getattr(lib.params, name))
        h = 1e-4 * x

        def force(v, name=name):
            return float(rupture_force(eqx.tree_at(lambda p: getattr(p, name), lib.params, v),
                                       lib.failure))

        fd = (force(x + h) - force(x - h)) / (2 * h)
        assert grad == pytest.approx(fd, rel=1e-5, abs=1e-9 * lib.force / x), name


def test_failure_csv_and_other_weibull(tmp_path):
    """The csv format, another fraction and failure (a Weibull: the compiled solves of
    the module are reused; the Gaussian options are checked without a solve below)."""
    from tendax.cli import main

    argv = ["tendon", "failure", "--out", str(tmp_path), "--points", str(POINTS),
            "--scale", "0.05", "--shape", "8", "--fraction", "0.3", "--cycle", "none",
            "--format", "csv", "--no-figures"]
    assert main(argv) == 0
    s = json.loads((tmp_path / "failure_summary.json").read_text())
    f = WeibullFailure(scale=0.05, shape=8.0)
    np.testing.assert_allclose(s["rupture_force_N"],
                               float(rupture_force(TendonParams.human_patellar(), f, 0.3)),
                               rtol=1e-13)
    assert s["failure"] == {"distribution": "WeibullFailure", "option": "weibull",
                            "scale": 0.05, "shape": 8.0}
    table = np.loadtxt(tmp_path / "failure_curve.csv", delimiter=",", skiprows=1)
    assert table.shape == (POINTS, 6) and not (tmp_path / "failure.png").exists()
    assert (tmp_path / "failure_cycle.csv").read_text().startswith("t_s,eps,")


@pytest.mark.parametrize("argv, kind, fields", [
    (["--failure", "gaussian", "--mean", "0.05"], "GaussianFailure",
     {"mean": 0.05, "std": 0.008}),
    (["--failure", "patellar-posterior"], "WeibullFailure", {"scale": 0.08, "shape": 14.7}),
])
def test_failure_options_build_the_distribution(argv, kind, fields):
    from tendax.cli import build_parser
    from tendax.cli._tendon import _tendon_and_failure

    preset, params, failure = _tendon_and_failure(
        build_parser().parse_args(["tendon", "failure", *argv]))
    assert preset == "human_patellar" and type(failure).__name__ == kind
    assert {k: float(getattr(failure, k)) for k in fields} == fields


@pytest.mark.parametrize("argv, option", [
    (["--fraction", "1.5"], "--fraction"), (["--scale", "4.5"], "--scale"),
    (["--shape", "-1"], "--shape"), (["--cycle", "6.5,0,10"], "--cycle"),
    (["--failure", "cauchy"], "--failure"),
])
def test_bad_option_names_the_option(argv, option, capsys):
    from tendax.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["tendon", "failure", *argv])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and f"argument {option}" in err, err


@pytest.mark.parametrize("argv, option", [
    (["--failure", "gaussian", "--scale", "0.05"], "--scale"),
    (["--failure", "patellar-anterior", "--preset", "cat_soleus"], "--preset"),
    (["--points", "2"], "--points"),
])
def test_option_that_does_not_fit_names_the_option(argv, option, capsys, tmp_path):
    from tendax.cli import main

    assert main(["tendon", "failure", "--out", str(tmp_path), *argv]) == 2
    assert option in capsys.readouterr().err


# -- the rupture grid --------------------------------------------------------------


def test_rupture_grid_equals_rupture_force_member_by_member(lib):
    import equinox as eqx

    from tendax.grid import run_grid, rupture_model

    axes = {"V_f": [0.3, 0.5, 0.7], "r_a": [0.05, 0.1]}
    res = run_grid(rupture_model(lib.params, lib.failure), axes, chunk_size=6,
                   progress=False)
    force, strain = res.reshape(res.rupture_force), res.reshape(res.rupture_strain)
    assert force.shape == (3, 2) and np.all(res.result == 0)
    for i, v in enumerate(axes["V_f"]):
        for j, r in enumerate(axes["r_a"]):
            p = eqx.tree_at(lambda q: (q.V_f, q.r_a), lib.params, (v, r))
            np.testing.assert_allclose(force[i, j], float(rupture_force(p, lib.failure)),
                                       rtol=1e-10)
            np.testing.assert_allclose(strain[i, j], float(rupture_strain(p, lib.failure)),
                                       rtol=1e-10)
    ds = res.to_xarray()
    assert ds.rupture_force.attrs.get("units", ds.rupture_force.attrs.get("unit")) == "N"
    assert force[2, 0] > force[1, 0] > force[0, 0]  # more collagen, more force


def test_rupture_grid_of_yielding_fibrils_equals_rupture_force(lib):
    """A `YieldingFailure` grids over its own fields and its parts' (dotted), member by
    member the same solve as `rupture_force`; its fields keep their own domains."""
    import equinox as eqx

    from tendax.grid import run_grid, rupture_model
    from tendax.tendon import YieldingFailure

    fail = YieldingFailure(rupture=lib.failure, hardening=0.2)
    model = rupture_model(lib.params, fail)
    assert model.args["failure.hardening"] == ("-", 0.2)
    assert model.args["failure.rupture.shape"] == ("-", float(lib.failure.shape))
    axes = {"failure.hardening": [0.0, 0.5], "failure.rupture.scale": [0.04, 0.06]}
    res = run_grid(model, axes, chunk_size=4, progress=False)
    force = res.reshape(res.rupture_force)
    assert np.all(res.result == 0)
    for i, h in enumerate(axes["failure.hardening"]):
        for j, c in enumerate(axes["failure.rupture.scale"]):
            f = eqx.tree_at(lambda q: (q.hardening, q.rupture.scale), fail, (h, c))
            np.testing.assert_allclose(force[i, j], float(rupture_force(lib.params, f)),
                                       rtol=1e-10)
    assert force[1, 0] > force[0, 0]  # hardening fibrils carry more past their yield
    with pytest.raises(ValueError, match="hardening"):
        run_grid(model, {"failure.hardening": [1.5]}, progress=False)


def test_rupture_grid_axes_include_the_failure_fields():
    from tendax.grid import rupture_model

    model = rupture_model()
    assert model.unit("failure.scale") == "-" and model.unit("V_f") == "-"
    assert model.args["failure.shape"] == ("-", 6.0)
    with pytest.raises(ValueError, match="fraction"):
        rupture_model(fraction=1.2)


# -- pathology presets -------------------------------------------------------------


def test_pathology_presets_change_the_rupture_force_as_stated(lib):
    from tendax.tendon import PATHOLOGY_CHANGES, pathological_tendon, tendon_conditions

    tendons = tendon_conditions(lib.params)
    assert set(tendons) == {"healthy", "trained", *PATHOLOGY_CHANGES}
    for name, change in PATHOLOGY_CHANGES.items():
        p = tendons[name]
        for field, factor in change["factors"].items():
            assert float(getattr(p, field)) == pytest.approx(
                factor * float(getattr(lib.params, field)), rel=1e-15)
        force = float(rupture_force(p, lib.failure))  # the module's compiled solve
        assert change["rupture_force"] == "lower" and force < 0.99 * lib.force, name
        assert change["source"]
    # The slides' Ehlers-Danlos-like tissue: V_f 50 % -> 25 %.
    assert float(tendons["low_collagen"].V_f) == 0.25
    # Crimp loss: the fibrils straighten, and so break, at a smaller tissue strain.
    assert float(rupture_strain(tendons["crimp_loss"], lib.failure)) < lib.strain - 0.01
    with pytest.raises(ValueError, match="condition"):
        pathological_tendon(lib.params, "tendinosis")
