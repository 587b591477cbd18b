"""Figures of the string-model sweep, after [P14] Figs 2-10.

Every function takes the dict of arrays that `load_sweep` returns (names in
`tendax/_string_io.py`) and writes one PNG.
"""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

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


def _save(fig, path) -> pathlib.Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return pathlib.Path(path)


def plot_low_frequency(data, path):
    """[P14] Fig. 2: X1, X2 and z0 against time at f = 0.125 Hz (the `low_*` arrays)."""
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
    return _save(fig, path)


def plot_surface(data, path, component="X1"):
    """[P14] Figs 3-4: `X1` or `X2` against time and frequency (3-D surface)."""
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
    return _save(fig, path)


def plot_beating(data, path, freqs=(1.5, 1.625, 1.75, 1.875, 2.0)):
    """[P14] Fig. 5: beating of X2 over 1.5-2 Hz at 0.125 Hz resolution."""
    freqs = [f for f in freqs if _has(data, f)]
    fig, axes = plt.subplots(len(freqs), 1, figsize=(8, 1.6 * len(freqs) + 1), sharex=True)
    for ax, f in zip(np.atleast_1d(axes), freqs, strict=True):
        i = _index(data, f)
        ax.plot(data["ts"][i], data["X2"][i] * MM, lw=0.7)
        ax.set_ylabel(f"X2 (mm)\n{f} Hz", fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("t (s)")
    fig.suptitle("Beating of X2 [P14 Fig. 5]")
    return _save(fig, path)


def plot_quadrature(data, path, freq=1.75):
    """[P14] Fig. 6: z0 and X1 in quadrature at f = 1.75 Hz (time and Lissajous)."""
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
    return _save(fig, path)


def _per_frequency(data, path, title, draw):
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
    return _save(fig, path)


def _kept(data, i):
    start = int(data["n_transient"]) * int(data["samples_per_period"])
    return slice(start, None)


def plot_phase(data, path, component="X1"):
    """[P14] Figs 7-8: phase diagrams X1-X1' or X2-X2' for each frequency."""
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


def plot_poincare(data, path, component="X1"):
    """[P14] Figs 9-10: Poincaré sections (state once per forcing period)."""
    j = 0 if component == "X1" else 1

    def draw(ax, i):
        pts = data["poincare"][i]
        ax.plot(pts[:, j] * MM, pts[:, j + 2] * MM, "o", ms=3)
        ax.set_xlabel(f"{component} (mm)", fontsize=7)
        ax.set_ylabel(f"{component}' (mm/s)", fontsize=7)

    fig_no = 9 if component == "X1" else 10
    return _per_frequency(data, path, f"Poincaré sections of {component} "
                          f"[P14 Fig. {fig_no}]", draw)


def plot_all(data, out) -> list[pathlib.Path]:
    """Write every figure that the frequencies of `data` allow; return the paths."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    if "low_ts" in data:
        paths.append(plot_low_frequency(data, out / "fig02_f0125.png"))
    if len(_grid_indices(data)) >= 2:
        paths.append(plot_surface(data, out / "fig03_X1_time_frequency.png", "X1"))
        paths.append(plot_surface(data, out / "fig04_X2_time_frequency.png", "X2"))
    if _has(data, 1.5) or _has(data, 1.75):
        paths.append(plot_beating(data, out / "fig05_X2_beating.png"))
    if _has(data, 1.75):
        paths.append(plot_quadrature(data, out / "fig06_quadrature_f175.png"))
    if len(_grid_indices(data)) >= 1:
        paths.append(plot_phase(data, out / "fig07_phase_X1.png", "X1"))
        paths.append(plot_phase(data, out / "fig08_phase_X2.png", "X2"))
        paths.append(plot_poincare(data, out / "fig09_poincare_X1.png", "X1"))
        paths.append(plot_poincare(data, out / "fig10_poincare_X2.png", "X2"))
    return paths
