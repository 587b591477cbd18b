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


def sweep_data(result, params, low=None) -> dict:
    """The dict the `plot_*` functions take, from a `tendax.string.sweep` result.

    The same arrays as `tendax.string.load_sweep` of the file `save_sweep` would
    write (so a notebook need not save first).

    **Arguments:**

    - `result`: an unbatched `SweepResult` (`ys` of shape `(F, T, 4)`).
    - `params`: the `StringParams` it was run with.
    - `low`: optional one-frequency `SweepResult` for `plot_low_frequency`.

    **Returns:** a dict of NumPy arrays (names: `tendax/string/_io.py`).

    **Raises:** `ValueError` for a batched result.
    """
    import dataclasses

    from ..string._model import muscle_command

    ys = np.asarray(result.ys)
    if ys.ndim != 3:
        raise ValueError("sweep_data takes an unbatched SweepResult (ys of shape (F, T, 4)).")
    freqs, ts = np.asarray(result.freqs), np.asarray(result.ts)
    data = dict(freqs=freqs, ts=ts, X1=ys[..., 0], X2=ys[..., 1], X1_dot=ys[..., 2],
                X2_dot=ys[..., 3], poincare=np.asarray(result.poincare),
                z0=np.asarray(muscle_command(params, freqs[:, None], ts)),
                n_transient=np.asarray(result.n_transient),
                n_periods=np.asarray(result.n_periods),
                samples_per_period=np.asarray(result.samples_per_period))
    for field in dataclasses.fields(params):
        data[f"params_{field.name}"] = np.asarray(getattr(params, field.name), dtype=float)
    if low is not None:
        f_low, t_low, y_low = (np.asarray(low.freqs)[0], np.asarray(low.ts)[0],
                               np.asarray(low.ys)[0])
        data.update(low_freq=f_low, low_ts=t_low, low_X1=y_low[:, 0], low_X2=y_low[:, 1],
                    low_z0=np.asarray(muscle_command(params, f_low, t_low)))
    return data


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

    **Arguments:** `data` the dict of `load_sweep`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    freq = float(data["low_freq"])
    t = data["low_ts"]
    L = float(data["params_L"]) * MM
    fig, ax = subplots(figsize=(8.5, 4.6))
    ax.plot(t, data["low_z0"] * MM, "k:", label="z0, muscle command")
    ax.plot(t, data["low_X1"] * MM, label=NAMES["X1"])
    ax.plot(t, data["low_X2"] * MM, label=NAMES["X2"])
    ax.axhline(-L, color="C3", lw=0.8, ls="--", label="-L, tendon length")
    ax.set(xlabel="time t (s)", ylabel="displacement (mm)")
    fig.legend(fontsize="small", loc="outside lower center", ncols=4)
    x2 = float(np.max(np.abs(data["low_X2"]))) * MM
    caption(fig, f"Response at f = {freq:g} Hz: |X2| reaches {x2:.0f} mm, {x2 / L:.0%} of "
                 f"the tendon length L [P14 Fig. 2]")
    return save(fig, path)


def plot_surface(data, path=None, component="X1", *, t_max=20.0, kind="lines"):
    """[P14] Figs 3-4: `X1` or `X2` against time and frequency in 3-D.

    `kind="lines"` draws every frequency's own samples (no resampling, so nothing
    aliases, and each run shows its whole time span up to `t_max`);
    `kind="surface"` a surface on the time span all runs share, resampled at 24
    points per period of the highest frequency and drawn without downsampling.

    **Arguments:**

    - `data`: the dict of `load_sweep`; `path`: PNG path or None.
    - `component`: `"X1"` or `"X2"`.
    - `t_max`: last time shown (s); None: the longest run.
    - `kind`: `"lines"` or `"surface"`.

    **Returns:** the matplotlib `Figure`.

    **Raises:** `ValueError` for an unknown `kind`.
    """
    import matplotlib as mpl

    if kind not in ("lines", "surface"):
        raise ValueError(f"kind must be 'lines' or 'surface', got {kind!r}.")
    freqs, ts, z = data["freqs"], data["ts"], data[component]
    ends = np.array([t[-1] for t in ts])
    t_max = float(ends.max() if t_max is None else t_max)
    fig = figure(figsize=(8.5, 6.2))
    ax = fig.add_subplot(projection="3d")
    cmap = mpl.colormaps["viridis"]
    if kind == "lines":
        for k, i in enumerate(np.argsort(freqs)):
            keep = ts[i] <= t_max + 1e-12
            ax.plot(ts[i][keep], np.full(int(keep.sum()), freqs[i]), z[i][keep] * MM,
                    lw=0.6, color=cmap(k / max(1, freqs.size - 1)))
        span = f"t ≤ {min(t_max, ends.max()):g} s; a run ends at (transient + periods)/f"
    else:
        t1 = min(t_max, ends.min())
        t = np.linspace(0.0, t1, max(200, int(np.ceil(24 * t1 * freqs.max())) + 1))
        order = np.argsort(freqs)
        grid = np.stack([np.interp(t, ts[i], z[i]) for i in order]) * MM
        T, F = np.meshgrid(t, freqs[order])
        ax.plot_surface(T, F, grid, cmap=cmap, rcount=grid.shape[0], ccount=grid.shape[1],
                        linewidth=0, antialiased=True)
        span = f"t ≤ {t1:g} s, the span every run covers"
    ax.set(xlabel="time t (s)", ylabel="forcing frequency f (Hz)",
           zlabel=f"{component} (mm)")
    ax.view_init(elev=32, azim=-58)
    ax.set_box_aspect((1.5, 1.25, 0.75), zoom=0.95)  # depth for the frequencies
    fig_no = 3 if component == "X1" else 4
    caption(fig, f"{NAMES[component]} against time and forcing frequency ({span}) "
                 f"[P14 Fig. {fig_no}]")
    return save(fig, path)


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
    caption(fig, "Beating of the mass position X2 over 1.5-2 Hz: a slow modulation of the "
                 "envelope [P14 Fig. 5]")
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
    caption(fig, f"Quadrature of the command z0 and X1 at f = {freq:g} Hz: over the last "
                 f"three periods the fundamental of X1 {how} [P14 Fig. 6]")
    return save(fig, path)


def _per_frequency(data, title, draw, legend=()):
    """One panel per frequency of the 0.25 Hz grid, drawn by `draw(ax, i)`.

    The grid has as many columns as panels, up to 4.
    """
    idx = _grid_indices(data)
    n = idx.size
    cols = min(4, n)
    rows = int(np.ceil(n / cols))
    fig, axes = subplots(rows, cols, figsize=(max(3.2 * cols, 5.5), 2.9 * rows + 1.3),
                         squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, i in zip(axes.flat, idx, strict=False):
        draw(ax, i)
        ax.tick_params(labelsize="small")
    if legend:
        fig.legend(handles=list(legend), loc="outside lower center", ncols=len(legend),
                   fontsize="small")
    caption(fig, title)
    return fig


def plot_phase(data, path=None, component="X1"):
    """[P14] Figs 7-8: phase diagrams X1-X1' or X2-X2' for each frequency.

    The trajectory after the transient, and the origin (0, 0) as a red dot, as
    [P14] highlights it.

    **Arguments:** `data` the dict of `load_sweep`; `path` PNG path or None;
    `component` `"X1"` or `"X2"`.

    **Returns:** the matplotlib `Figure`.
    """
    from matplotlib.lines import Line2D

    key_v = f"{component}_dot"
    k = _kept(data)

    def draw(ax, i):
        ax.plot(data[component][i][k] * MM, data[key_v][i][k] * MM, lw=0.5, color="C0")
        ax.plot([0], [0], ".", color="C3", ms=7)
        ax.set_xlabel(f"{component} (mm)", fontsize="small")
        ax.set_ylabel(f"{component}' (mm/s)", fontsize="small")
        ax.set_title(f"f = {data['freqs'][i]:g} Hz", fontsize="small")
        plain_ticks(ax)

    fig_no = 7 if component == "X1" else 8
    legend = (Line2D([], [], color="C0", lw=1,
                     label=f"trajectory after {int(data['n_transient'])} transient periods"),
              Line2D([], [], color="C3", marker=".", ms=7, ls="",
                     label="origin (0, 0), highlighted as in [P14]"))
    fig = _per_frequency(data, f"Phase diagrams of {NAMES[component]}: {component}' "
                               f"against {component} [P14 Fig. {fig_no}]", draw, legend)
    return save(fig, path)


def _limits(points, orbit, min_span):
    """Axis limits: the points' range, widened to `min_span` of the orbit's range."""
    lo, hi = np.nanmin(points), np.nanmax(points)
    span = max(hi - lo, min_span * float(np.nanmax(orbit) - np.nanmin(orbit)))
    span = span if span > 0 else max(abs(hi), 1.0) * 1e-3
    mid = 0.5 * (lo + hi)
    return mid - 0.6 * span, mid + 0.6 * span


def plot_poincare(data, path=None, component="X1", *, min_span=0.1):
    """[P14] Figs 9-10: Poincaré sections (state once per forcing period).

    On a physical scale: each axis spans at least `min_span` of the range the orbit
    covers after the transient (so sub-millimetre scatter of a period-1 response is
    one dot, not an autoscaled cloud), and each panel prints the spread (the
    peak-to-peak range of the section in `component`).

    **Arguments:**

    - `data`: the dict of `load_sweep`; `path`: PNG path or None.
    - `component`: `"X1"` or `"X2"`.
    - `min_span`: the smallest axis span, as a fraction of the orbit's range.

    **Returns:** the matplotlib `Figure`.
    """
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
        reading = (f"every section is a single point at this scale (spread ≤ {worst:.2g} "
                   f"mm, ≤ {max(ratios):.1g} of the orbit's range)")
        if component == "X1" and worst < 1.0:
            reading += "; [P14] reads such sub-millimetre scatter as integration error"
    else:
        reading = f"spread (peak-to-peak in {component}) up to {worst:.2g} mm"
    caption(fig, f"Poincaré sections of {NAMES[component]}: one point per forcing period "
                 f"after the transient; each axis spans ≥ {min_span:.0%} of the orbit's "
                 f"range; {reading} [P14 Fig. {fig_no}]")
    return save(fig, path)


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
