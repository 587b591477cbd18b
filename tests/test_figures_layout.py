"""Figure regression: every public `tendax.plot` function, drawn with Agg on small
synthetic inputs (no solves), has labelled axes, no offset text, no overlapping labels,
all text inside the figure, and leaves `matplotlib.rcParams` alone."""

import itertools
import re
import types

import matplotlib
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

import tendax.plot as tp

MM = 1e-3


def _visible_text(t) -> bool:
    return t.get_visible() and bool(t.get_text().strip())


def _tick_labels(axis):
    """The drawn major tick labels: those inside the view interval."""
    lo, hi = sorted(axis.get_view_interval())
    tol = 1e-9 * (hi - lo)
    return [t for tick in axis.get_major_ticks() if lo - tol <= tick.get_loc() <= hi + tol
            for t in (tick.label1, tick.label2) if _visible_text(t)]


def _axes_list(fig):
    return [ax for ax in fig.axes if ax.get_visible()]


def layout_problems(fig) -> list[str]:
    """Everything that makes `fig` hard to read, one line per problem (empty: fine)."""
    FigureCanvasAgg(fig)  # draw with Agg whatever the backend
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    box = fig.bbox
    problems, labels = [], []
    for n, ax in enumerate(_axes_list(fig)):
        names = ("x", "y", "z") if hasattr(ax, "zaxis") else ("x", "y")
        for name in names:
            axis = getattr(ax, f"{name}axis")
            ticks = _tick_labels(axis)
            offset = axis.get_offset_text()
            if offset.get_visible() and offset.get_text():
                problems.append(f"axes {n} {name}: offset text {offset.get_text()!r}")
            if ticks and not axis.label.get_text().strip():
                problems.append(f"axes {n} {name}: tick labels but no axis label")
            extents = [(t.get_text(), t.get_window_extent(r)) for t in ticks]
            for (a, ea), (b, eb) in itertools.combinations(extents, 2):
                if ea.overlaps(eb):
                    problems.append(f"axes {n} {name}: tick labels {a!r} and {b!r} overlap")
            if not hasattr(ax, "zaxis"):
                labels += [(f"axes {n} {name} tick {t.get_text()!r}", t) for t in ticks]
                labels.append((f"axes {n} {name}label", axis.label))
        for t in (ax.title, ax._left_title, ax._right_title):
            labels.append((f"axes {n} title", t))
    if fig._suptitle is not None:
        labels.append(("suptitle", fig._suptitle))
    labels = [(name, t, t.get_window_extent(r)) for name, t in labels if _visible_text(t)]
    for name, _, e in labels:
        if e.x0 < box.x0 - 1 or e.y0 < box.y0 - 1 or e.x1 > box.x1 + 1 or e.y1 > box.y1 + 1:
            problems.append(f"{name} runs off the figure")
    for (a, _, ea), (b, _, eb) in itertools.combinations(labels, 2):
        if ea.overlaps(eb) and not (" tick " in a and " tick " in b and a[:8] == b[:8]):
            problems.append(f"{a} overlaps {b}")
    return problems


def assert_readable(fig):
    import matplotlib.pyplot as plt

    problems = layout_problems(fig)
    plt.close(fig)
    assert not problems, "\n".join(problems)


def fake_sweep(freqs=(1.0, 1.5, 1.625, 1.75, 1.875, 2.0), spp=16, n_tr=2, n_p=8):
    """A dict shaped like `tendax.string.load_sweep`'s, with the old fig09's trouble:
    X1 sections scattered by 1e-10 m about X1' = -45.9 mm/s."""
    rng = np.random.default_rng(0)
    freqs = np.asarray(freqs)
    n = (n_tr + n_p) * spp + 1
    ts = np.stack([np.arange(n) / (spp * f) for f in freqs])
    w = 2 * np.pi * freqs[:, None]
    amp = 0.0459 / w
    X1, X1d = -amp * np.sin(w * ts), -amp * w * np.cos(w * ts)
    X2 = 1e-3 * (np.cos(0.3 * w * ts) - 1.0)
    X2d = -0.3e-3 * w * np.sin(0.3 * w * ts)
    k = np.arange(n_tr, n_tr + n_p) * spp
    poincare = np.stack([X1[:, k], X2[:, k], X1d[:, k], X2d[:, k]], axis=-1)
    poincare = poincare + 1e-10 * rng.standard_normal(poincare.shape)
    t_low = np.linspace(0.0, 32.0, 257)
    return dict(
        freqs=freqs, ts=ts, X1=X1, X2=X2, X1_dot=X1d, X2_dot=X2d,
        z0=0.01 * np.cos(w * ts), poincare=poincare, poincare_ts=ts[:, k],
        n_transient=np.asarray(n_tr), n_periods=np.asarray(n_p),
        samples_per_period=np.asarray(spp), params_L=np.asarray(0.15),
        low_freq=np.asarray(0.125), low_ts=t_low, low_z0=0.01 * np.cos(0.25 * np.pi * t_low),
        low_X1=0.058 * np.sin(0.25 * np.pi * t_low),
        low_X2=-0.028 * (1 - np.cos(0.5 * np.pi * t_low)),
    )


def fake_tendon_curves():
    """A dict shaped like `tendax.tendon.figure_curves`'s (monotone toy curves)."""
    eps = np.linspace(-0.02, 0.12, 141)
    names = ["reference", "trained", "slides E_c=0.2 GPa", "slides E_c=0.5 GPa",
             "slides E_c=1 GPa", "slides diseased V_f=0.25"]
    scale = np.array([1.0, 1.3, 0.2, 0.5, 1.0, 0.5])[:, None]
    e = np.maximum(eps, 0.0)
    sigma = scale * 2e8 * e**2 / (e + 0.02)
    force = np.linspace(0.0, 10.0, 51)
    etas = np.linspace(0.0, 8.0, 17)
    vf = np.linspace(0.25, 0.5, 6)
    loop_t = np.linspace(0.0, 0.35, 101)
    loop_strain = 0.06 * np.sin(np.pi * loop_t / 0.35) ** 2
    return dict(
        eps=eps, set_names=np.array(names), sigma_t=sigma, E_t=np.gradient(sigma, eps, axis=1),
        k_lin=np.full(6, 21.84e3), fs_force=force,
        fs_stiffness=np.stack([1e3 + 1.5e3 * force * s for s in (1.0, 1.2, 1.4)]),
        fs_names=np.array(["reference", "V_f 35 %", "V_f 65 %"]),
        vf_values=vf, vf_stress=np.array([1e6, 3e6, 6e6]),
        vf_increase=np.stack([120 * (0.5 - vf) * s for s in (1.0, 0.8, 1.2)], axis=1),
        loop_t=loop_t, loop_strain=loop_strain, loop_stress=4e6 * loop_strain / 0.06,
        loop_force=10 * loop_strain / 0.06, loop_eta=np.asarray(4.0),
        loop_hysteresis=np.asarray(0.21), eta_values=etas, eta_hysteresis=0.045 * etas,
        toe_end=np.asarray(0.039), heel_end=np.asarray(0.065), toe_strain=np.asarray(0.0555),
    )


def fake_fec(scale=1.0):
    ts = np.linspace(0.0, 1.0, 201)
    rise = scale * (1 - np.exp(-ts / 0.05)) * (ts < 0.5)
    n_e = (ts < 0.5) * 1.0
    return types.SimpleNamespace(
        ts=ts, tendon_force=35 * rise, fiber_length=0.0408 - 0.004 * rise,
        fiber_velocity=np.gradient(-0.004 * rise, ts), activation=rise,
        state=np.stack([1.0 - 0.1 * rise, n_e, rise], axis=-1))


class FakeTable:
    A_t = 1.5e-6

    def stress(self, eps):
        return 2e8 * eps**2 / (eps + 0.02)


@pytest.fixture(scope="module")
def sweep():
    return fake_sweep()


STRING_PLOTS = [
    ("plot_low_frequency", {}), ("plot_surface", {"component": "X1"}),
    ("plot_surface", {"component": "X2", "kind": "surface"}), ("plot_beating", {}),
    ("plot_quadrature", {}), ("plot_phase", {"component": "X1"}),
    ("plot_phase", {"component": "X2"}), ("plot_poincare", {"component": "X1"}),
    ("plot_poincare", {"component": "X2"}),
]


@pytest.mark.parametrize("name, kwargs", STRING_PLOTS)
def test_string_figures_are_readable(sweep, name, kwargs):
    assert_readable(getattr(tp, name)(sweep, **kwargs))


def test_poincare_is_on_a_physical_scale(sweep):
    fig = tp.plot_poincare(sweep, component="X1", layout="panels")
    ax = fig.axes[0]
    # 1e-10 m of scatter; the axes span >= 10 % of the orbit (X1: 2 * amp mm).
    amp = 45.9 / (2 * np.pi * sweep["freqs"][0])
    assert np.ptp(ax.get_xlim()) >= 0.1 * 2 * amp * 0.99
    assert "spread" in ax.get_title() and "single point" in fig._suptitle.get_text()
    assert_readable(fig)


def test_one_frequency_sweep(tmp_path):
    data = fake_sweep(freqs=(1.0, 1.625, 1.875))
    fig = tp.plot_phase(data)
    assert len(_axes_list(fig)) == 1 and len(fig.axes) == 1  # no empty 4-wide grid
    assert_readable(fig)
    lines = []
    paths = tp.write_sweep_figures(data, tmp_path, report=lines.append)
    assert sum(line.startswith("skipped") for line in lines) == 1
    assert any("fig06" in line and "1.75 Hz" in line for line in lines)
    assert len(paths) == 8 and all(p.stat().st_size > 5000 for p in paths)


def test_lyapunov_figure_is_readable():
    f = np.array([1.0, 1.5, 2.0])
    rows = dict(freqs=f, exponents=np.array([[0.0, -0.1, -0.2, -3.0]] * 3),
                spread=np.full((3, 4), 0.01), rho=np.array([0.1, 0.2, 0.5]),
                locked_period=np.array([0, 2, 0]))
    assert_readable(tp.plot_lyapunov_sweep(rows, types.SimpleNamespace(beta=3.0,
                                                                       omega_n2=40.0)))


@pytest.mark.parametrize("name", ["plot_stress_strain", "plot_force_stiffness",
                                  "plot_hysteresis", "plot_slides", "plot_training"])
def test_tendon_figures_are_readable(name):
    assert_readable(getattr(tp, name)(fake_tendon_curves()))


def test_mtu_figures_are_readable():
    from tendax.muscle import MuscleParams

    assert_readable(tp.plot_fec({"linear tendon": fake_fec(), "multiscale": fake_fec(0.9)}))
    assert_readable(tp.plot_muscle_curves(MuscleParams.cat_soleus()))
    assert_readable(tp.plot_tendon_tables({"linear": FakeTable()}, 0.0068))


def test_checker_catches_offset_text_and_crowded_ticks():
    """The check itself can fail: the old fig09 panel (autoscaled 1e-10 m scatter)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(2.5, 2))
    ax.plot(1e-7 * np.arange(5), -45.935224 + 1e-7 * np.arange(5), "o")
    ax.set_xticks(1e-7 * np.arange(5), [f"{x:.7f}" for x in 1e-7 * np.arange(5)])
    problems = layout_problems(fig)
    plt.close(fig)
    assert any("offset text" in p for p in problems)
    assert any("overlap" in p for p in problems)
    assert any("no axis label" in p for p in problems)


def test_user_style_is_kept_and_rcparams_untouched(sweep):
    import matplotlib.pyplot as plt

    before = dict(matplotlib.rcParams)
    with matplotlib.rc_context({"font.size": 20, "lines.linewidth": 3.0}):
        big = tp.plot_beating(sweep)
    small = tp.plot_beating(sweep)
    assert big.axes[0].yaxis.label.get_size() > small.axes[0].yaxis.label.get_size()
    assert big.axes[0].yaxis.label.get_size() == 20
    plt.close(big)
    plt.close(small)
    assert dict(matplotlib.rcParams) == before


def test_sweep_data_from_a_sweep_result(sweep):
    """A notebook's `tendax.string.sweep` result plots without saving first."""
    from tendax.string import StringParams

    ys = np.stack([sweep[k] for k in ("X1", "X2", "X1_dot", "X2_dot")], axis=-1)
    import diffrax

    n_freqs = len(sweep["freqs"])
    result = types.SimpleNamespace(freqs=sweep["freqs"], ts=sweep["ts"], ys=ys,
                                   poincare=sweep["poincare"], n_transient=2, n_periods=8,
                                   samples_per_period=16, num_steps=np.zeros(n_freqs),
                                   result=diffrax.RESULTS.successful)
    data = tp.sweep_data(result, StringParams())
    np.testing.assert_allclose(data["z0"], sweep["z0"], rtol=1e-12, atol=1e-15)
    assert float(data["params_Z"]) == 0.01 and data["X2_dot"].shape == sweep["X2"].shape
    # the arrays save_sweep writes, from the same function
    assert data["poincare_ts"].shape == sweep["poincare"].shape[:2]
    assert_readable(tp.plot_poincare(data, component="X2"))


# ---- the figures say what they show (issue 22): properties checked by number ----------


def _data_axes(fig):
    """The visible axes that draw data lines (not a table or a colour bar)."""
    return [ax for ax in _axes_list(fig) if ax.lines]


def test_phase_X1_panels_share_one_scale_that_holds_every_orbit(sweep):
    fig = tp.plot_phase(sweep, component="X1")
    axes = _data_axes(fig)
    grid = np.flatnonzero(np.isclose(sweep["freqs"] % 0.25, 0.0))  # 1, 1.5, 1.75, 2 Hz
    assert len(axes) == grid.size == 4
    xlims = {tuple(np.round(ax.get_xlim(), 12)) for ax in axes}
    ylims = {tuple(np.round(ax.get_ylim(), 12)) for ax in axes}
    assert len(xlims) == 1 and len(ylims) == 1  # one scale for all panels
    (x0, x1), (y0, y1) = xlims.pop(), ylims.pop()
    kept = slice(int(sweep["n_transient"]) * int(sweep["samples_per_period"]), None)
    x = sweep["X1"][grid, kept] * 1e3
    v = sweep["X1_dot"][grid, kept] * 1e3
    assert x0 <= x.min() and x.max() <= x1 and y0 <= v.min() and v.max() <= y1
    # tight: the widest orbit fills the shared range (within the margin)
    assert np.ptp(x) >= 0.8 * (x1 - x0) and np.ptp(v) >= 0.8 * (y1 - y0)
    assert_readable(fig)
    own = tp.plot_phase(sweep, component="X1", shared=False)  # the option still works
    assert len({tuple(np.round(ax.get_xlim(), 12)) for ax in _data_axes(own)}) > 1
    assert_readable(own)


def test_low_frequency_ylim_follows_the_data_and_notes_minus_L(sweep):
    fig = tp.plot_low_frequency(sweep)
    ax = fig.axes[0]
    data = np.concatenate([sweep[k] for k in ("low_z0", "low_X1", "low_X2")]) * 1e3
    lo, hi = ax.get_ylim()
    assert lo <= data.min() and data.max() <= hi
    assert hi - lo <= 1.3 * np.ptp(data)  # not stretched to -L = -150 mm
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "-L = -150 mm" in legend and "below the axis" in legend
    assert_readable(fig)
    inside = dict(sweep, params_L=np.asarray(0.05))  # -L = -50 mm lies within the data
    fig = tp.plot_low_frequency(inside)
    assert any(np.allclose(line.get_ydata(), -50.0) for line in fig.axes[0].lines)
    assert_readable(fig)


def test_poincare_X1_is_one_panel_with_one_point_set_per_frequency(sweep):
    fig = tp.plot_poincare(sweep, component="X1")
    axes = _data_axes(fig)
    assert len(axes) == 1 and axes[0].get_yscale() == "log"
    sets = [line for line in axes[0].lines if line.get_gid() == "section"]
    assert len(sets) == sweep["freqs"].size
    for line, f in zip(sets, np.sort(sweep["freqs"]), strict=True):
        assert np.allclose(line.get_xdata(), f) and len(line.get_xdata()) == 8
    # the table beside it: a header and one row per frequency, the spread in µm
    table = next(ax for ax in fig.axes if ax.tables).tables[0]
    rows = {r for r, _ in table.get_celld()}
    assert len(rows) == sweep["freqs"].size + 1
    spreads = tp.poincare_spreads(sweep, "X1")
    assert table.get_celld()[(1, 1)].get_text().get_text() == f"{spreads['spread'][0] * 1e6:.2g}"
    assert "single point" in fig._suptitle.get_text()
    assert_readable(fig)


def test_time_frequency_map_does_not_overplot(sweep):
    from matplotlib.collections import QuadMesh

    fig = tp.plot_surface(sweep, component="X2")
    ax = fig.axes[0]
    meshes = [c for c in ax.collections if isinstance(c, QuadMesh)]
    assert len(meshes) == sweep["freqs"].size  # one row of cells per frequency
    rows = sorted((m.get_coordinates()[:, 0, 1].min(), m.get_coordinates()[:, 0, 1].max())
                  for m in meshes)
    for (_, top), (bottom, _) in itertools.pairwise(rows):
        assert top <= bottom + 1e-12  # rows abut, never overlap
    for (a, b), f in zip(rows, np.sort(sweep["freqs"]), strict=True):
        assert a < f < b
    assert any("X2 (mm)" in a.get_ylabel() for a in fig.axes[1:])  # the colour bar
    assert_readable(fig)


def _lyapunov_rows(window, spread, lam1):
    f = np.array([1.0, 1.5, 2.0])
    exponents = np.array([[lam1, -0.1, -0.2, -3.0]] * 3)
    return dict(freqs=f, exponents=exponents, spread=np.full((3, 4), spread),
                window=np.full(3, window), rho=np.array([0.1, 0.2, 0.5]),
                locked_period=np.array([0, 2, 0]))


def _figure_text(fig):
    return " ".join(t.get_text() for t in fig.findobj(matplotlib.text.Text))


def test_lyapunov_caveat_when_the_window_is_too_short():
    from tendax.plot._lyapunov import undecided_sign

    params = types.SimpleNamespace(beta=3.0, omega_n2=40.0)
    short = _lyapunov_rows(window=20.0, spread=0.02, lam1=0.08)  # 20-40 forcing periods
    assert undecided_sign(short).all()
    fig = tp.plot_lyapunov_sweep(short, params)
    text = _figure_text(fig)
    assert "too short to judge the sign of λ1" in text and "20 s, 20-40 forcing periods" in text
    assert_readable(fig)
    long = _lyapunov_rows(window=400.0, spread=1e-4, lam1=0.001)  # 400-800 periods
    assert not undecided_sign(long).any()
    fig = tp.plot_lyapunov_sweep(long, params)
    assert "too short" not in _figure_text(fig)
    assert_readable(fig)
    # a clearly positive exponent, outside its band, is judged even in a short window
    assert not undecided_sign(_lyapunov_rows(window=20.0, spread=0.001, lam1=0.5)).any()
    # the band 3 spread + 2/T against 5 % of f: 2/T = 0.06 < 0.075 at 1.5 Hz only
    mixed = undecided_sign(_lyapunov_rows(window=2 / 0.06, spread=0.0, lam1=0.0))
    assert mixed.tolist() == [True, False, False]


def test_corner_and_profile_values_carry_units():
    import tendax.calibrate as cal
    from tendax.string import StringParams

    rng = np.random.default_rng(1)
    draws = np.stack([20e6 + 1e5 * rng.normal(size=(2, 40)),
                      0.15 + 1e-3 * rng.normal(size=(2, 40))], axis=-1)
    post = cal.Posterior(names=["E", "L"], samples=draws, z_samples=draws, r_hat=np.ones(2),
                         ess=np.full(2, 80.0), divergences=0, accept_prob=0.9,
                         known_noise=True)
    fig = tp.plot_corner(post, units=StringParams())
    labels = [ax.get_xlabel() for ax in fig.axes] + [ax.get_ylabel() for ax in fig.axes]
    assert "E (MPa)" in labels and "L (mm)" in labels  # prefixed: no offset text
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert len(titles) == 2 and re.fullmatch(r"E = (19|20)\.\d+ ± 0\.\d+ MPa", titles[0])
    assert re.fullmatch(r"L = 1[45]\d\.\d+ ± [01]\.\d+ mm", titles[1])
    assert_readable(fig)
    bare = tp.plot_corner(post)  # no units given: names only, as before
    assert "E" in [ax.get_xlabel() for ax in bare.axes]
    grid = np.linspace(0.14, 0.16, 5)
    prof = cal.Profile(name="L", value=0.15, grid=grid, statistic=1e4 * (grid - 0.15) ** 2,
                       others=np.zeros((5, 2)), threshold=3.84, interval=(0.141, 0.159),
                       gn_interval=(0.141, 0.159), min_lower=0.0)
    result = cal.ProfileResult(profiles={"L": prof}, level=0.95, sigma2=1.0, known_noise=True,
                               dof=10)
    fig = tp.plot_profile(result, units={"L": "m"})
    assert fig.axes[0].get_xlabel() == "L (mm)"
    assert_readable(fig)
    import matplotlib.pyplot as plt

    plt.close(bare)
