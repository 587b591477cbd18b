"""Figures of the string-model sweep, after [P14] Figs 2-10.

Every `plot_*` function takes the dict of arrays that `tendax.string.load_sweep`
returns (names in the docstring of `tendax/string/_io.py`; `sweep_data` builds it
from a `tendax.string.sweep` result), returns one matplotlib
`Figure` and saves it when given a path; `write_sweep_figures` writes all of them.
matplotlib is imported inside the functions, so `import tendax` stays light, and
the backend is left to the caller. Lengths are plotted in millimetres.
"""

from __future__ import annotations

import pathlib

import numpy as np

from ._layout import axes_title, caption, figure, plain_ticks, save, subplots

MM = 1e3  # plots in millimetres
BEATING_FREQS = (1.5, 1.625, 1.75, 1.875, 2.0)
"""Frequencies (Hz) of [P14] Fig. 5, the 0.125 Hz-resolution look at 1.5-2 Hz."""
QUADRATURE_FREQ = 1.75
"""Frequency (Hz) of [P14] Fig. 6."""
NAMES = {"X1": "X1, tendon transverse mode", "X2": "X2, mass position"}
PHYSICS = {"X1": "transverse vibration X1 of the tendon", "X2": "position X2 of the mass"}
"""What `X1` and `X2` are, in the words of the figure titles."""


def sweep_data(result, params, low=None) -> dict:
    """The dict the `plot_*` functions take, from a `tendax.string.sweep` result.

    The arrays `save_sweep` writes (`tendax.string.load_sweep` reads them back), made
    by the same function, so a notebook need not save first.

    **Arguments:**

    - `result`: an unbatched `SweepResult` (`ys` of shape `(F, T, 4)`).
    - `params`: the `StringParams` it was run with.
    - `low`: optional one-frequency `SweepResult` for `plot_low_frequency`.

    **Returns:** a dict of NumPy arrays (names: `tendax/string/_io.py`).

    **Raises:** `ValueError` for a batched result.
    """
    from ..string import sweep_arrays

    if np.ndim(result.ys) != 3:
        raise ValueError("sweep_data takes an unbatched SweepResult (ys of shape (F, T, 4)).")
    return sweep_arrays(result, params, low=low)


def _index(data, freq) -> int:
    i = int(np.argmin(np.abs(data["freqs"] - freq)))
    if abs(data["freqs"][i] - freq) > 1e-9:
        raise ValueError(f"frequency {freq} Hz is not in the sweep ({data['freqs']}).")
    return i


def _has(data, freq) -> bool:
    return bool(np.any(np.abs(data["freqs"] - freq) < 1e-9))


def _grid_indices(data, step=0.25):
    """Indices of the frequencies on the 0.25 Hz grid of [P14] Figs 7-10.

    All frequencies when none lies on the grid (e.g. `--freqs 1.1`).
    """
    f = data["freqs"]
    on = np.abs(f / step - np.round(f / step)) < 1e-9
    idx = np.flatnonzero(on & (f >= step - 1e-12))
    return idx if idx.size else np.arange(f.size)


def _kept(data):
    """The samples after the transient."""
    start = int(data["n_transient"]) * int(data["samples_per_period"])
    return slice(start, None)


def plot_low_frequency(data, path=None):
    """[P14] Fig. 2: X1, X2 and z0 against time at f = 0.125 Hz (the `low_*` arrays).

    The y-axis spans the data (10 % margin); the tendon length is drawn as the
    line `-L` when it falls inside, else a red arrow at the bottom edge and the
    legend say that `-L` lies below the axis.

    **Arguments:** `data` the dict of `load_sweep`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    freq = float(data["low_freq"])
    t = data["low_ts"]
    L = float(data["params_L"]) * MM
    curves = [data[k] * MM for k in ("low_z0", "low_X1", "low_X2")]
    fig, ax = subplots(figsize=(8.5, 4.6))
    ax.plot(t, curves[0], "k:", label="z0, muscle command")
    ax.plot(t, curves[1], label=NAMES["X1"])
    ax.plot(t, curves[2], label=NAMES["X2"])
    lo, hi = _data_limits(np.concatenate(curves))
    ax.set_ylim(lo, hi)
    if -L >= lo:
        ax.axhline(-L, color="C3", lw=0.8, ls="--", label="-L, tendon length")
    else:  # off the scale: an arrow at the bottom edge, and the legend says where
        ax.plot([0.985], [0.015], "v", color="C3", ms=8, transform=ax.transAxes,
                clip_on=False, label=f"-L = {-L:.0f} mm, tendon length: below the axis")
    ax.set(xlabel="time t (s)", ylabel="displacement (mm)")
    fig.legend(fontsize="small", loc="outside lower center", ncols=4 if -L >= lo else 2)
    x2 = float(np.max(np.abs(data["low_X2"]))) * MM
    z = float(data["params_Z"]) * MM if "params_Z" in data else float(
        np.max(np.abs(curves[0])))
    times = f"{x2 / z:.1f} times the command amplitude Z, " if z > 0 else ""
    caption(fig, f"Slow forcing, f = {freq:g} Hz: the mass moves up to {x2:.0f} mm, "
                 f"{times}{x2 / L:.0%} of the tendon length L [P14 Fig. 2]")
    return save(fig, path)


def _data_limits(values, margin=0.1):
    """`(lo, hi)`: the finite range of `values` widened by `margin` of it each side."""
    lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
    pad = margin * (hi - lo) if hi > lo else max(abs(hi), 1.0) * margin
    return lo - pad, hi + pad


def plot_surface(data, path=None, component="X1", *, t_max=20.0, kind="map"):
    """[P14] Figs 3-4: `X1` or `X2` against time and frequency.

    `kind="map"` (default) draws the surface seen from above: one row per forcing
    frequency, each run's own samples coloured by the displacement (a diverging,
    symmetric-log colour scale, so that the millimetre response of one frequency
    and the tenth of a millimetre of another both show), with the end of the
    transient marked; nothing overplots. `kind="lines"` draws every frequency's
    samples as a line in 3-D; `kind="surface"` a 3-D surface on the time span all
    runs share, resampled at 24 points per period of the highest frequency.

    **Arguments:**

    - `data`: the dict of `load_sweep`; `path`: PNG path or None.
    - `component`: `"X1"` or `"X2"`.
    - `t_max`: last time shown (s); None: the longest run.
    - `kind`: `"map"`, `"lines"` or `"surface"`.

    **Returns:** the matplotlib `Figure`.

    **Raises:** `ValueError` for an unknown `kind`.
    """
    import matplotlib as mpl

    if kind not in ("map", "lines", "surface"):
        raise ValueError(f"kind must be 'map', 'lines' or 'surface', got {kind!r}.")
    freqs, ts, z = data["freqs"], data["ts"], data[component]
    ends = np.array([t[-1] for t in ts])
    t_max = float(ends.max() if t_max is None else t_max)
    fig_no = 3 if component == "X1" else 4
    what = PHYSICS[component]
    title = f"{what[0].upper()}{what[1:]} against time and forcing frequency [P14 Fig. {fig_no}]"
    if kind == "map":
        fig = _time_frequency_map(data, component, t_max)
        caption(fig, title)
        return save(fig, path)
    fig = figure(figsize=(8.5, 6.2))
    ax = fig.add_subplot(projection="3d")
    cmap = mpl.colormaps["viridis"]
    if kind == "lines":
        for k, i in enumerate(np.argsort(freqs)):
            keep = ts[i] <= t_max + 1e-12
            ax.plot(ts[i][keep], np.full(int(keep.sum()), freqs[i]), z[i][keep] * MM,
                    lw=0.6, color=cmap(k / max(1, freqs.size - 1)))
    else:
        t1 = min(t_max, ends.min())
        t = np.linspace(0.0, t1, max(200, int(np.ceil(24 * t1 * freqs.max())) + 1))
        order = np.argsort(freqs)
        grid = np.stack([np.interp(t, ts[i], z[i]) for i in order]) * MM
        T, F = np.meshgrid(t, freqs[order])
        ax.plot_surface(T, F, grid, cmap=cmap, rcount=grid.shape[0], ccount=grid.shape[1],
                        linewidth=0, antialiased=True)
    ax.set(xlabel="time t (s)", ylabel="forcing frequency f (Hz)",
           zlabel=f"{component} (mm)")
    ax.view_init(elev=32, azim=-58)
    ax.set_box_aspect((1.5, 1.25, 0.75), zoom=0.95)  # depth for the frequencies
    caption(fig, title)
    return save(fig, path)


def _row_edges(values):
    """Cell edges around sorted `values`: midway between neighbours, half a step out."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5 * max(abs(v[0]), 1.0) * 0.1,
                         v[0] + 0.5 * max(abs(v[0]), 1.0) * 0.1])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def _time_frequency_map(data, component, t_max):
    """The `kind="map"` figure of `plot_surface` (no caption)."""
    from matplotlib.colors import SymLogNorm
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    freqs, ts, z = data["freqs"], data["ts"], data[component]
    order = np.argsort(freqs)
    f_edges = _row_edges(freqs[order])
    rows = [z[i][ts[i] <= t_max + 1e-12] * MM for i in order]
    amps = np.array([np.nanmax(np.abs(r)) if r.size else 0.0 for r in rows])
    top = float(np.nanmax(amps)) if np.any(amps > 0) else 1.0
    small = float(np.nanmin(amps[amps > 0])) if np.any(amps > 0) else top
    linthresh = 10.0 ** np.floor(np.log10(max(small, 1e-6 * top)))
    norm = SymLogNorm(linthresh=linthresh, linscale=1.0, vmin=-top, vmax=top, base=10)
    fig, ax = subplots(figsize=(9, 5.6))
    ax.set_facecolor("0.88")
    mesh = None
    n_tr = int(data["n_transient"]) if "n_transient" in data else 0
    for k, i in enumerate(order):
        keep = ts[i] <= t_max + 1e-12
        t = ts[i][keep]
        if t.size < 2:
            continue
        t_edges = _row_edges(t)
        mesh = ax.pcolormesh(t_edges, f_edges[k : k + 2], rows[k][None, :], cmap="RdBu_r",
                             norm=norm, shading="flat", rasterized=True)
        if n_tr and n_tr / freqs[i] <= t[-1]:
            ax.plot([n_tr / freqs[i]] * 2, f_edges[k : k + 2], color="k", lw=1.2)
    ax.set(xlabel="time t (s)", ylabel="forcing frequency f (Hz)",
           xlim=(0.0, min(t_max, max(t[-1] for t in ts))), ylim=(f_edges[0], f_edges[-1]))
    ax.set_yticks(freqs[order], [f"{f:g}" for f in freqs[order]], fontsize="small")
    if mesh is not None:
        bar = fig.colorbar(mesh, ax=ax, pad=0.01)
        bar.set_label(f"{component} (mm), symmetric-log scale, linear within "
                      f"±{linthresh:g} mm")
    handles = [Patch(facecolor="0.88", label="after the end of the run")]
    if n_tr:
        handles.insert(0, Line2D([], [], color="k", lw=1.2,
                                 label=f"end of the transient ({n_tr} forcing periods)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles),
               fontsize="small")
    return fig


def plot_beating(data, path=None, freqs=BEATING_FREQS):
    """[P14] Fig. 5: beating of X2 over 1.5-2 Hz at 0.125 Hz resolution.

    **Arguments:** `data` the dict of `load_sweep`; `path` PNG path or None;
    `freqs` the frequencies to show (those in the sweep are drawn).

    **Returns:** the matplotlib `Figure`.

    **Raises:** `ValueError` if none of `freqs` is in the sweep.
    """
    shown = [f for f in freqs if _has(data, f)]
    if not shown:
        raise ValueError(f"none of the frequencies {list(freqs)} Hz is in the sweep.")
    fig, axes = subplots(len(shown), 1, figsize=(8, 1.5 * len(shown) + 1.4), sharex=True,
                         squeeze=False)
    for ax, f in zip(axes[:, 0], shown, strict=True):
        i = _index(data, f)
        ax.plot(data["ts"][i], data["X2"][i] * MM, lw=0.7)
        ax.set_ylabel("X2 (mm)")
        ax.set_title(f"f = {f:g} Hz", loc="right", fontsize="small")
    axes[-1, 0].set_xlabel("time t (s)")
    caption(fig, "Beating of the mass position X2 over 1.5-2 Hz, where 2f nears the natural "
                 "frequency of the mass: a slow modulation of the envelope [P14 Fig. 5]")
    return save(fig, path)


def _phase_lag(t, z0, x1, freq) -> float:
    """Phase lag (degrees, in (-180, 180]) of the fundamental of `x1` behind `z0`."""
    e = np.exp(-2j * np.pi * freq * t)  # s = A cos(2 pi f t + phi): sum(s e) ~ A e^{i phi}
    return float(np.degrees(np.angle(np.sum(z0 * e) * np.conj(np.sum(x1 * e)))))


def plot_quadrature(data, path=None, freq=QUADRATURE_FREQ):
    """[P14] Fig. 6: z0 and X1 in quadrature at f = 1.75 Hz (time and Lissajous).

    The last three forcing periods; the title gives the phase lag of the
    fundamental of X1 behind z0 over them.

    **Arguments:** `data` the dict of `load_sweep`; `path` PNG path or None; `freq`
    a frequency of the sweep (Hz).

    **Returns:** the matplotlib `Figure`.

    **Raises:** `ValueError` if `freq` is not in the sweep.
    """
    i = _index(data, freq)
    spp = int(data["samples_per_period"])
    last = slice(-3 * spp, None)  # three whole periods
    t, z0, x1 = data["ts"][i][last], data["z0"][i][last], data["X1"][i][last]
    lag = _phase_lag(t, z0, x1, freq)
    fig, (a, b) = subplots(1, 2, figsize=(10, 4.2))
    a.plot(t, z0 / np.max(np.abs(z0)), label="z0 / max|z0|")
    a.plot(t, x1 / np.max(np.abs(x1)), label="X1 / max|X1|")
    a.set(xlabel="time t (s)", ylabel="normalised displacement (-)", ylim=(-1.1, 1.65))
    a.legend(fontsize="small", loc="upper center", ncols=2)
    axes_title(a, "last three forcing periods")
    b.plot(z0 * MM, x1 * MM)
    b.set(xlabel="z0 (mm)", ylabel="X1 (mm)")
    axes_title(b, "Lissajous figure: an upright ellipse is quadrature")
    how = f"lags z0 by {lag:.1f}°" if lag >= 0 else f"leads z0 by {-lag:.1f}°"
    caption(fig, f"Muscle command z0 and tendon vibration X1 in quadrature at f = {freq:g} Hz: "
                 f"X1 {how} [P14 Fig. 6]")
    return save(fig, path)


def _per_frequency(data, title, draw, legend=(), *, limits=None):
    """One panel per frequency of the 0.25 Hz grid, drawn by `draw(ax, i)`.

    The grid has as many columns as panels, up to 4. `limits`, `((x0, x1), (y0, y1))`
    or None: every panel on these axis limits, tick labels on the outer panels only.
    """
    idx = _grid_indices(data)
    n = idx.size
    cols = min(4, n)
    rows = int(np.ceil(n / cols))
    fig, axes = subplots(rows, cols, figsize=(max(3.2 * cols, 5.5), 2.9 * rows + 1.3),
                         squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for k, (ax, i) in enumerate(zip(axes.flat, idx, strict=False)):
        draw(ax, i)
        ax.tick_params(labelsize="small")
        if limits is not None:
            ax.set_xlim(*limits[0])
            ax.set_ylim(*limits[1])
            if k + cols < n:  # a panel below carries the x tick labels
                ax.tick_params(labelbottom=False)
                ax.set_xlabel("")
            if k % cols:
                ax.tick_params(labelleft=False)
                ax.set_ylabel("")
    if legend:
        fig.legend(handles=list(legend), loc="outside lower center", ncols=len(legend),
                   fontsize="small")
    caption(fig, title)
    return fig


def _shared_limits(x, y, margin=0.06):
    """`((x0, x1), (y0, y1))` containing every sample of the lists `x`, `y` (+ margin)."""
    return (_data_limits(np.concatenate(x), margin), _data_limits(np.concatenate(y), margin))


def plot_phase(data, path=None, component="X1", *, shared=None):
    """[P14] Figs 7-8: phase diagrams X1-X1' or X2-X2' for each frequency.

    The trajectory after the transient, and the origin (0, 0) as a red dot, as
    [P14] highlights it. With `shared` every panel has the same axis limits (those
    of all trajectories together), so the fall of the amplitude with the frequency
    reads off the panels' shapes; else each panel is scaled to its own trajectory.

    **Arguments:** `data` the dict of `load_sweep`; `path` PNG path or None;
    `component` `"X1"` or `"X2"`; `shared` True, False, or None: shared for `X1`
    (one orbit whose width falls as 1/f), own scales for `X2` (whose amplitude spans
    two decades, so that most orbits would shrink to a dot on a shared scale).

    **Returns:** the matplotlib `Figure`.
    """
    from matplotlib.lines import Line2D

    key_v = f"{component}_dot"
    k = _kept(data)
    shared = component == "X1" if shared is None else bool(shared)

    def draw(ax, i):
        ax.plot(data[component][i][k] * MM, data[key_v][i][k] * MM, lw=0.5, color="C0")
        ax.plot([0], [0], ".", color="C3", ms=7)
        ax.set_xlabel(f"{component} (mm)", fontsize="small")
        ax.set_ylabel(f"{component}' (mm/s)", fontsize="small")
        ax.set_title(f"f = {data['freqs'][i]:g} Hz", fontsize="small")
        plain_ticks(ax)

    limits = None
    if shared:
        idx = _grid_indices(data)
        limits = _shared_limits([data[component][i][k] * MM for i in idx] + [np.zeros(1)],
                                [data[key_v][i][k] * MM for i in idx] + [np.zeros(1)])
    fig_no = 7 if component == "X1" else 8
    legend = (Line2D([], [], color="C0", lw=1,
                     label=f"trajectory after {int(data['n_transient'])} transient periods"),
              Line2D([], [], color="C3", marker=".", ms=7, ls="",
                     label="origin (0, 0), highlighted as in [P14]"))
    scale = "all panels on one scale" if shared else "each panel on its own scale"
    what = PHYSICS[component]
    fig = _per_frequency(data, f"Phase diagrams of the {what}, {component}' against "
                               f"{component} ({scale}) [P14 Fig. {fig_no}]", draw, legend,
                         limits=limits)
    return save(fig, path)


def _limits(points, orbit, min_span):
    """Axis limits: the points' range, widened to `min_span` of the orbit's range."""
    lo, hi = np.nanmin(points), np.nanmax(points)
    span = max(hi - lo, min_span * float(np.nanmax(orbit) - np.nanmin(orbit)))
    span = span if span > 0 else max(abs(hi), 1.0) * 1e-3
    mid = 0.5 * (lo + hi)
    return mid - 0.6 * span, mid + 0.6 * span


def plot_poincare(data, path=None, component="X1", *, min_span=0.1, layout=None):
    """[P14] Figs 9-10: Poincaré sections (state once per forcing period).

    `layout="spread"` (the default for `X1`, whose sections are single points): one
    panel for all frequencies, the distance of each section point from its
    section's mean in `component` on a log scale, beside the orbit's amplitude,
    and a table of the spreads (peak-to-peak range of each section in
    `component`). `layout="panels"` (the default for `X2`, whose sections are
    closed curves): one panel per frequency of the 0.25 Hz grid on a physical
    scale: each axis spans at least `min_span` of the range the orbit covers after
    the transient (so a sub-millimetre scatter is one dot, not an autoscaled
    cloud), and each panel prints its spread.

    **Arguments:**

    - `data`: the dict of `load_sweep`; `path`: PNG path or None.
    - `component`: `"X1"` or `"X2"`.
    - `min_span`: the smallest axis span of `layout="panels"`, as a fraction of the
      orbit's range.
    - `layout`: `"spread"`, `"panels"` or None (by `component`, as above).

    **Returns:** the matplotlib `Figure`.

    **Raises:** `ValueError` for an unknown `layout`.
    """
    layout = ("spread" if component == "X1" else "panels") if layout is None else layout
    if layout not in ("spread", "panels"):
        raise ValueError(f"layout must be 'spread' or 'panels', got {layout!r}.")
    fig = (_poincare_spread if layout == "spread" else _poincare_panels)(data, component,
                                                                          min_span)
    return save(fig, path)


def poincare_spreads(data, component="X1") -> dict:
    """Per frequency: the spread of the Poincaré section and the orbit's amplitude.

    **Arguments:** `data` the dict of `load_sweep`; `component` `"X1"` or `"X2"`.

    **Returns:** a dict of NumPy arrays over the frequencies of `data` (in its
    order): `freqs` (Hz); `spread` (m), the peak-to-peak range of the section in
    `component`; `amplitude` (m), half the peak-to-peak range of `component` after
    the transient; `ratio` = spread / (2 amplitude); `deviation` (F, P) (m), each
    section point's distance from its section's mean in `component`.
    """
    j = 0 if component == "X1" else 1
    pts = np.asarray(data["poincare"])[..., j]
    k = _kept(data)
    orbit = np.stack([np.ptp(x[k]) for x in np.asarray(data[component])])
    spread = np.nanmax(pts, axis=1) - np.nanmin(pts, axis=1)
    deviation = np.abs(pts - np.nanmean(pts, axis=1, keepdims=True))
    return dict(freqs=np.asarray(data["freqs"]), spread=spread, amplitude=0.5 * orbit,
                ratio=spread / np.where(orbit > 0, orbit, np.nan), deviation=deviation)


def _poincare_spread(data, component, min_span):
    """`plot_poincare(layout="spread")`: one log-scale panel and a table of spreads."""
    from matplotlib.lines import Line2D

    rows = poincare_spreads(data, component)
    order = np.argsort(rows["freqs"])
    f = rows["freqs"][order]
    fig, (ax, tab) = subplots(1, 2, figsize=(10.5, 5.4), width_ratios=(2.3, 1))
    dev = rows["deviation"][order] * MM
    positive = dev[np.isfinite(dev) & (dev > 0)]
    floor = float(positive.min()) / 3 if positive.size else 1e-9
    for fi, d in zip(f, dev, strict=True):  # one point set per frequency
        ax.plot(np.full(d.size, fi), np.clip(d, floor, None), "o", ms=3.5, color="C0",
                alpha=0.6, gid="section")
    ax.plot(f, rows["spread"][order] * MM, "_", ms=14, mew=2, color="C3")
    ax.plot(f, rows["amplitude"][order] * MM, "s-", ms=4, color="k", lw=1)
    if "atol" in data:
        ax.axhline(float(data["atol"]) * MM, color="0.5", ls=":", lw=1)
    ax.set_yscale("log")
    ax.set(xlabel="forcing frequency f (Hz)",
           ylabel=f"distance in {component} (mm, log scale)")
    ax.grid(True, which="major", axis="y", lw=0.4, color="0.85")
    handles = [Line2D([], [], color="C0", marker="o", ls="", ms=4,
                      label=f"section points: |{component} - section mean|"),
               Line2D([], [], color="C3", marker="_", ls="", ms=12, mew=2,
                      label="spread: peak-to-peak of the section"),
               Line2D([], [], color="k", marker="s", ms=4, lw=1,
                      label=f"orbit amplitude: half the range of {component}")]
    if "atol" in data:
        handles.append(Line2D([], [], color="0.5", ls=":",
                              label=f"solver tolerance atol = {float(data['atol']):.0e} m"))
    fig.legend(handles=handles, fontsize="small", loc="outside lower center", ncols=2)
    tab.set_axis_off()
    tab.set(xticks=[], yticks=[])  # no tick labels behind the table
    cells = [[f"{fi:g}", f"{s * MM * 1e3:.2g}", f"{r:.1e}"]
             for fi, s, r in zip(f, rows["spread"][order], rows["ratio"][order], strict=True)]
    table = tab.table(cellText=cells, colLabels=["f (Hz)", "spread (µm)", "spread / range"],
                      loc="center", cellLoc="right")
    table.auto_set_font_size(False)
    table.set_fontsize(8.5)
    table.auto_set_column_width([0, 1, 2])
    table.scale(1.0, 1.25)
    tab.set_title("spread of each section; range: the\norbit's peak-to-peak range in "
                  f"{component}", fontsize="small")
    worst = float(np.nanmax(rows["spread"])) * MM if np.isfinite(rows["spread"]).any() \
        else float("nan")
    ratio = float(np.nanmax(rows["ratio"])) if np.isfinite(rows["ratio"]).any() \
        else float("nan")
    fig_no = 9 if component == "X1" else 10
    if ratio < min_span:
        reading = (f"each is a single point, its spread at most {worst:.2g} mm, "
                   f"≤ {ratio:.0e} of the orbit's range")
    else:
        reading = f"spreads up to {worst:.2g} mm, {ratio:.0%} of the orbit's range"
    caption(fig, f"Poincaré sections of the {PHYSICS[component]} (one point per forcing "
                 f"period): {reading} [P14 Fig. {fig_no}]")
    return fig


def _poincare_panels(data, component, min_span):
    """`plot_poincare(layout="panels")`: one panel per frequency on a physical scale."""
    j = 0 if component == "X1" else 1
    key_v = f"{component}_dot"
    k = _kept(data)
    spreads, ratios = [], []

    def draw(ax, i):
        pts = data["poincare"][i][:, [j, j + 2]] * MM
        ax.plot(pts[:, 0], pts[:, 1], "o", ms=3)
        spread = float(np.nanmax(pts[:, 0]) - np.nanmin(pts[:, 0])) \
            if np.isfinite(pts).any() else float("nan")
        if np.isfinite(pts).any():
            orbit = (data[component][i][k] * MM, data[key_v][i][k] * MM) \
                if key_v in data else (pts[:, 0], pts[:, 1])
            ax.set_xlim(*_limits(pts[:, 0], orbit[0], min_span))
            ax.set_ylim(*_limits(pts[:, 1], orbit[1], min_span))
            ratios.append(spread / max(float(np.nanmax(orbit[0]) - np.nanmin(orbit[0])),
                                       1e-300))
        spreads.append(spread)
        ax.set_xlabel(f"{component} (mm)", fontsize="small")
        ax.set_ylabel(f"{component}' (mm/s)", fontsize="small")
        ax.set_title(f"f = {data['freqs'][i]:g} Hz\nspread {spread:.2g} mm", fontsize="small")
        plain_ticks(ax, nbins=4)

    fig_no = 9 if component == "X1" else 10
    fig = _per_frequency(data, "", draw)
    worst = float(np.nanmax(spreads)) if np.isfinite(spreads).any() else float("nan")
    if ratios and max(ratios) < min_span:
        reading = f"every section is a single point at this scale (spread ≤ {worst:.2g} mm)"
    else:
        reading = f"spread in {component} up to {worst:.2g} mm"
    caption(fig, f"Poincaré sections of the {PHYSICS[component]} (one point per forcing "
                 f"period): {reading} [P14 Fig. {fig_no}]")
    return fig


def _sweep_jobs(data):
    """`(file name, plot, args, reason)`: reason None when the sweep allows the figure."""
    beat = [f for f in BEATING_FREQS if _has(data, f)]
    return [
        ("fig02_f0125.png", plot_low_frequency, (),
         None if "low_ts" in data else "the sweep has no 0.125 Hz run (low_* arrays)"),
        ("fig03_X1_time_frequency.png", plot_surface, ("X1",), None),
        ("fig04_X2_time_frequency.png", plot_surface, ("X2",), None),
        ("fig05_X2_beating.png", plot_beating, (),
         None if beat else "needs one of 1.5, 1.625, 1.75, 1.875, 2 Hz"),
        ("fig06_quadrature_f175.png", plot_quadrature, (),
         None if _has(data, QUADRATURE_FREQ) else "needs f = 1.75 Hz among the frequencies"),
        ("fig07_phase_X1.png", plot_phase, ("X1",), None),
        ("fig08_phase_X2.png", plot_phase, ("X2",), None),
        ("fig09_poincare_X1.png", plot_poincare, ("X1",), None),
        ("fig10_poincare_X2.png", plot_poincare, ("X2",), None),
    ]


def write_sweep_figures(data, out, *, report=None) -> list[pathlib.Path]:
    """Write every [P14] figure that the frequencies of `data` allow, as PNGs.

    Each figure is closed once saved (pyplot would keep them all alive). A figure
    the sweep cannot draw (Fig. 6 without 1.75 Hz, say) is skipped, and `report`
    says why.

    **Arguments:**

    - `data`: the dict of `tendax.string.load_sweep`.
    - `out`: output folder (created if missing).
    - `report`: None, or a function called with one line of text per figure
      written or skipped (the command line passes `print`).

    **Returns:** the paths written, among `fig02_f0125.png` ... `fig10_poincare_X2.png`.
    """
    import matplotlib.pyplot as plt

    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, plot, args, reason in _sweep_jobs(data):
        if reason is not None:
            if report is not None:
                report(f"skipped {out / name}: {reason}")
            continue
        plt.close(plot(data, out / name, *args))
        paths.append(out / name)
        if report is not None:
            report(f"wrote {out / name}")
    return paths
