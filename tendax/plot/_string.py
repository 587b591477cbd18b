"""Figures of the string-model sweep, after [P14] Figs 2-10.

Every `plot_*` function takes the dict of arrays that `tendax.string.load_sweep`
returns (names in the docstring of `tendax/string/_io.py`), returns one matplotlib
`Figure` and saves it when given a path; `write_sweep_figures` writes all of them.
matplotlib is imported inside the functions, so `import tendax` stays light, and
the backend is left to the caller.
"""

from __future__ import annotations

import pathlib

import numpy as np

MM = 1e3  # plots in millimetres


def _index(data, freq) -> int:
    i = int(np.argmin(np.abs(data["freqs"] - freq)))
    if abs(data["freqs"][i] - freq) > 1e-9:
        raise ValueError(f"frequency {freq} Hz is not in the sweep ({data['freqs']}).")
    return i


def _has(data, freq) -> bool:
    return bool(np.any(np.abs(data["freqs"] - freq) < 1e-9))


def _grid_indices(data, step=0.25):
    """Indices of the frequencies on the 0.25 Hz grid of [P14] Figs 3-4, 7-10."""
    f = data["freqs"]
    on = np.abs(f / step - np.round(f / step)) < 1e-9
    return np.flatnonzero(on & (f >= step - 1e-12))


def _finish(fig, path):
    """Tight layout; save to `path` unless None; return `fig`."""
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def plot_low_frequency(data, path=None):
    """[P14] Fig. 2: X1, X2 and z0 against time at f = 0.125 Hz (the `low_*` arrays).

    **Arguments:** `data` the dict of `load_sweep`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    import matplotlib.pyplot as plt

    freq = float(data["low_freq"])
    t = data["low_ts"]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, data["low_z0"] * MM, "k:", label="z0 (command)")
    ax.plot(t, data["low_X1"] * MM, label="X1 (tendon, transverse)")
    ax.plot(t, data["low_X2"] * MM, label="X2 (mass)")
    L = float(data["params_L"]) * MM
    ax.axhline(-L, color="r", lw=0.8, ls="--", label="-L (tendon length)")
    ax.set(xlabel="t (s)", ylabel="displacement (mm)", title=f"f = {freq} Hz [P14 Fig. 2]")
    ax.legend(fontsize=8)
    return _finish(fig, path)


def plot_surface(data, path=None, component="X1"):
    """[P14] Figs 3-4: `X1` or `X2` against time and frequency (3-D surface).

    **Arguments:** `data` the dict of `load_sweep`; `path` PNG path or None;
    `component` `"X1"` or `"X2"`.

    **Returns:** the matplotlib `Figure`.
    """
    import matplotlib.pyplot as plt

    idx = _grid_indices(data)
    t1 = min(data["ts"][i][-1] for i in idx)
    t = np.linspace(0.0, t1, 600)
    z = np.stack([np.interp(t, data["ts"][i], data[component][i]) for i in idx]) * MM
    T, F = np.meshgrid(t, data["freqs"][idx])
    fig = plt.figure(figsize=(8, 5.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(T, F, z, cmap="viridis", linewidth=0, antialiased=True)
    fig_no = 3 if component == "X1" else 4
    ax.set(xlabel="t (s)", ylabel="f (Hz)", zlabel=f"{component} (mm)",
           title=f"{component} against time and frequency [P14 Fig. {fig_no}]")
    return _finish(fig, path)


def plot_beating(data, path=None, freqs=(1.5, 1.625, 1.75, 1.875, 2.0)):
    """[P14] Fig. 5: beating of X2 over 1.5-2 Hz at 0.125 Hz resolution.

    **Arguments:** `data` the dict of `load_sweep`; `path` PNG path or None;
    `freqs` the frequencies to show (those in the sweep).

    **Returns:** the matplotlib `Figure`.
    """
    import matplotlib.pyplot as plt

    freqs = [f for f in freqs if _has(data, f)]
    fig, axes = plt.subplots(len(freqs), 1, figsize=(8, 1.6 * len(freqs) + 1), sharex=True)
    for ax, f in zip(np.atleast_1d(axes), freqs, strict=True):
        i = _index(data, f)
        ax.plot(data["ts"][i], data["X2"][i] * MM, lw=0.7)
        ax.set_ylabel(f"X2 (mm)\n{f} Hz", fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    fig.suptitle("Beating of X2 [P14 Fig. 5]")
    return _finish(fig, path)


def plot_quadrature(data, path=None, freq=1.75):
    """[P14] Fig. 6: z0 and X1 in quadrature at f = 1.75 Hz (time and Lissajous).

    **Arguments:** `data` the dict of `load_sweep`; `path` PNG path or None; `freq`
    a frequency of the sweep (Hz).

    **Returns:** the matplotlib `Figure`.

    **Raises:** `ValueError` if `freq` is not in the sweep.
    """
    import matplotlib.pyplot as plt

    i = _index(data, freq)
    t, z0, x1 = data["ts"][i], data["z0"][i], data["X1"][i]
    keep = t >= t[-1] - 3.0 / freq
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.plot(t[keep], z0[keep] / np.max(np.abs(z0)), label="z0 / max|z0|")
    a.plot(t[keep], x1[keep] / np.max(np.abs(x1[keep])), label="X1 / max|X1|")
    a.set(xlabel="t (s)", title=f"f = {freq} Hz [P14 Fig. 6]")
    a.legend(fontsize=8)
    b.plot(z0[keep] * MM, x1[keep] * MM)
    b.set(xlabel="z0 (mm)", ylabel="X1 (mm)", title="Lissajous (ellipse = quadrature)")
    return _finish(fig, path)


def _per_frequency(data, path, title, draw):
    """One small panel per frequency of the 0.25 Hz grid, drawn by `draw(ax, i)`."""
    import matplotlib.pyplot as plt

    idx = _grid_indices(data)
    n = len(idx)
    cols = 4
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 2.6 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, i in zip(axes.flat, idx, strict=False):
        draw(ax, i)
        ax.set_title(f"{data['freqs'][i]:g} Hz", fontsize=9)
        ax.tick_params(labelsize=7)
    fig.suptitle(title)
    return _finish(fig, path)


def _kept(data, i):
    start = int(data["n_transient"]) * int(data["samples_per_period"])
    return slice(start, None)


def plot_phase(data, path=None, component="X1"):
    """[P14] Figs 7-8: phase diagrams X1-X1' or X2-X2' for each frequency.

    **Arguments:** `data` the dict of `load_sweep`; `path` PNG path or None;
    `component` `"X1"` or `"X2"`.

    **Returns:** the matplotlib `Figure`.
    """
    key_v = f"{component}_dot"

    def draw(ax, i):
        k = _kept(data, i)
        ax.plot(data[component][i][k] * MM, data[key_v][i][k] * MM, lw=0.5)
        ax.plot([0], [0], "r.", ms=6)
        ax.set_xlabel(f"{component} (mm)", fontsize=7)
        ax.set_ylabel(f"{component}' (mm/s)", fontsize=7)

    fig_no = 7 if component == "X1" else 8
    return _per_frequency(data, path, f"Phase diagrams {component}-{component}' "
                          f"[P14 Fig. {fig_no}]", draw)


def plot_poincare(data, path=None, component="X1"):
    """[P14] Figs 9-10: Poincaré sections (state once per forcing period).

    **Arguments:** `data` the dict of `load_sweep`; `path` PNG path or None;
    `component` `"X1"` or `"X2"`.

    **Returns:** the matplotlib `Figure`.
    """
    j = 0 if component == "X1" else 1

    def draw(ax, i):
        pts = data["poincare"][i]
        ax.plot(pts[:, j] * MM, pts[:, j + 2] * MM, "o", ms=3)
        ax.set_xlabel(f"{component} (mm)", fontsize=7)
        ax.set_ylabel(f"{component}' (mm/s)", fontsize=7)

    fig_no = 9 if component == "X1" else 10
    return _per_frequency(data, path, f"Poincaré sections of {component} "
                          f"[P14 Fig. {fig_no}]", draw)


def write_sweep_figures(data, out) -> list[pathlib.Path]:
    """Write every [P14] figure that the frequencies of `data` allow, as PNGs.

    Each figure is closed once saved (pyplot would keep them all alive).

    **Arguments:**

    - `data`: the dict of `tendax.string.load_sweep`.
    - `out`: output folder (created if missing).

    **Returns:** the paths written, `fig02_f0125.png` ... `fig10_poincare_X2.png`.
    """
    import matplotlib.pyplot as plt

    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = []
    if "low_ts" in data:
        jobs.append((plot_low_frequency, "fig02_f0125.png", ()))
    if len(_grid_indices(data)) >= 2:
        jobs.append((plot_surface, "fig03_X1_time_frequency.png", ("X1",)))
        jobs.append((plot_surface, "fig04_X2_time_frequency.png", ("X2",)))
    if _has(data, 1.5) or _has(data, 1.75):
        jobs.append((plot_beating, "fig05_X2_beating.png", ()))
    if _has(data, 1.75):
        jobs.append((plot_quadrature, "fig06_quadrature_f175.png", ()))
    if len(_grid_indices(data)) >= 1:
        jobs.append((plot_phase, "fig07_phase_X1.png", ("X1",)))
        jobs.append((plot_phase, "fig08_phase_X2.png", ("X2",)))
        jobs.append((plot_poincare, "fig09_poincare_X1.png", ("X1",)))
        jobs.append((plot_poincare, "fig10_poincare_X2.png", ("X2",)))
    paths = []
    for plot, name, args in jobs:
        plt.close(plot(data, out / name, *args))
        paths.append(out / name)
    return paths
