"""Figures of the multiscale tendon law [M12 §2, Figs. 2--3, slides].

Every `plot_*` function takes the dict of `tendax.tendon.figure_curves` (names in
its module docstring, `tendax/tendon/_figures.py`; the arrays of `curves.npz`),
returns one matplotlib `Figure` and saves it when given a path;
`write_tendon_figures` writes all of them. matplotlib is imported inside the
functions, so `import tendax` stays light, and the backend is left to the caller.
"""

from __future__ import annotations

import pathlib
from collections.abc import Mapping

from ._layout import caption, save, subplots

EPS, SIGMA, ETA = r"$\varepsilon_t$", r"$\sigma_t$", r"$\eta_t$"


def _idx(data, name):
    """Index of the parameter set `name` in `data["set_names"]`."""
    return list(data["set_names"]).index(name)


def plot_stress_strain(data, path=None):
    """Reference stress--strain with toe / heel / linear regions [M12 §2.1].

    **Arguments:** `data` the dict of `figure_curves`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    e, s = data["eps"] * 100, data["sigma_t"][0] / 1e6
    toe, heel = data["toe_end"] * 100, data["heel_end"] * 100
    fig, ax = subplots(figsize=(6.5, 4.4))
    ax.axvspan(0, toe, color="tab:blue", alpha=0.12, label="toe ($E_t$ < 10 % of linear)")
    ax.axvspan(toe, heel, color="tab:orange", alpha=0.12, label="heel")
    ax.axvspan(heel, 10, color="tab:green", alpha=0.12, label="linear ($E_t$ > 95 %)")
    ax.plot(e, s, "k")
    ax.axvline(data["toe_strain"] * 100, color="k", ls=":", lw=0.8,
               label=r"$\pi^2 r_a^2$ [M12, eq. 2]")
    ax.set(xlabel=f"tendon strain {EPS} (%)", ylabel=f"tendon stress {SIGMA} (MPa)",
           xlim=(0, 10), ylim=(0, 1.05 * s[e <= 10].max()))
    ax.legend(fontsize="small", loc="upper left")
    caption(fig, "Multiscale tendon law, reference set: toe, heel and linear regions "
                 "[M12 §2.1]")
    return save(fig, path)


def plot_force_stiffness(data, path=None):
    """[M12] Fig. 2: stiffness against force, with the linear bound of eq. 11.

    **Arguments:** `data` the dict of `figure_curves`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    fig, ax = subplots(figsize=(6.5, 4.4))
    for name, k in zip(data["fs_names"], data["fs_stiffness"], strict=True):
        ax.plot(data["fs_force"], k / 1e3, label=str(name))
    ax.axhline(data["k_lin"][0] / 1e3, color="k", ls=":",
               label=r"$k_t^{lin}$, straight fibres [M12, eq. 11]")
    ax.set(xlabel="tendon force F (N)", ylabel="tendon stiffness k_t (N/mm)", xlim=(0, 10))
    ax.legend(fontsize="small", loc="center right")
    caption(fig, "Force-stiffness of the multiscale tendon for three microstructures "
                 "[M12 Fig. 2]")
    return save(fig, path)


def plot_hysteresis(data, path=None):
    """[M12] Fig. 3: the Kelvin--Voigt loop and hysteresis against `eta_t`.

    **Arguments:** `data` the dict of `figure_curves`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    fig, (a, b) = subplots(1, 2, figsize=(10, 4.4))
    a.plot(data["loop_strain"] * 100, data["loop_stress"] / 1e6, "k")
    a.set(xlabel=f"tendon strain {EPS} (%)", ylabel=f"{SIGMA} = F/A_t (MPa)",
          title=f"loop at {ETA} = {data['loop_eta']:g} N s/m: hysteresis "
                f"{100 * data['loop_hysteresis']:.1f} %")
    b.plot(data["eta_values"], 100 * data["eta_hysteresis"], "o-")
    b.axhspan(10, 30, color="tab:green", alpha=0.15, label="physiological 10-30 %")
    b.axvspan(2, 6, color="tab:blue", alpha=0.1, label=f"{ETA} 2-6 N s/m [M12]")
    b.set(xlabel=f"tendon dashpot {ETA} (N s/m)", ylabel="hysteresis (%)",
          title=f"hysteresis against {ETA}")
    b.legend(fontsize="small", loc="upper left")
    caption(fig, r"Kelvin-Voigt tendon under a running-like pulse (10 N $\sin^2$, 0.15 s "
                 "stance): the loop and its hysteresis [M12 Fig. 3]")
    return save(fig, path)


def plot_slides(data, path=None):
    """Slides: E_c = 0.2/0.5/1 GPa; healthy vs diseased; strain increase vs V_f.

    **Arguments:** `data` the dict of `figure_curves`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    fig, axes = subplots(1, 3, figsize=(14, 4.6))
    e = data["eps"] * 100
    prefix = "slides E_c="  # the sets "slides E_c=<E_c / 1e9> GPa" of figure_curves
    for i, name in enumerate(data["set_names"]):
        if str(name).startswith(prefix):
            label = "E_c = " + str(name)[len(prefix):]
            axes[0].plot(e, data["sigma_t"][i] / 1e6, label=label)
    axes[0].set(xlim=(0, 5), ylim=(0, 10), xlabel=f"{EPS} (%)", ylabel=f"{SIGMA} (MPa)",
                title="collagen modulus $E_c$")
    healthy, sick = _idx(data, "slides E_c=1 GPa"), _idx(data, "slides diseased V_f=0.25")
    axes[1].plot(e, data["sigma_t"][healthy] / 1e6, label="healthy V_f = 50 %")
    axes[1].plot(e, data["sigma_t"][sick] / 1e6, label="diseased V_f = 25 %")
    axes[1].set(xlim=(0, 5), ylim=(0, 10), xlabel=f"{EPS} (%)", ylabel=f"{SIGMA} (MPa)",
                title="Ehlers-Danlos-like disease")
    for j, s in enumerate(data["vf_stress"]):
        axes[2].plot(100 * data["vf_values"], data["vf_increase"][:, j],
                     "o-", label=f"{SIGMA} = {s / 1e6:g} MPa")
    axes[2].set(xlabel="collagen volume fraction $V_f$ (%)",
                ylabel=r"strain increase $\Delta\varepsilon_t / \varepsilon_{ref}$ (%)",
                title="less collagen, more strain (reference $V_f$ = 50 %)")
    for ax in axes:
        ax.legend(fontsize="small")
    caption(fig, "Microstructure and disease: stress-strain against the collagen modulus "
                 "and volume fraction (course slides, multiscale law [M12 §2])")
    return save(fig, path)


def plot_training(data, path=None):
    """Untrained vs trained tendon [M12 §2.3]: higher `Ê`, lower `r_a`.

    **Arguments:** `data` the dict of `figure_curves`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    from ..tendon import TRAINED_CHANGES as TRAINED

    e = data["eps"] * 100
    ref, tr = _idx(data, "reference"), _idx(data, "trained")
    fig, ax = subplots(figsize=(6.5, 4.4))
    ax.plot(e, data["sigma_t"][ref] / 1e6, label="untrained (reference)")
    ax.plot(e, data["sigma_t"][tr] / 1e6,
            label=f"trained: $\\hat E$ = {TRAINED['E_hat'] / 1e9:g} GPa, "
                  f"$r_a$ = {TRAINED['r_a']}")
    ax.set(xlabel=f"tendon strain {EPS} (%)", ylabel=f"tendon stress {SIGMA} (MPa)",
           xlim=(0, 10), ylim=(0, 1.05 * data["sigma_t"][tr][e <= 10].max() / 1e6))
    ax.legend(fontsize="small", loc="upper left")
    caption(fig, "Training stiffens the fibrils and shortens the toe [M12 §2.3]")
    return save(fig, path)


def write_tendon_figures(data, out) -> list[pathlib.Path]:
    """Write every tendon figure as a PNG under `out`, closing each once saved.

    **Arguments:**

    - `data`: the dict of `tendax.tendon.figure_curves` (or `curves.npz` loaded).
    - `out`: an existing output folder.

    **Returns:** the paths written: `stress_strain.png`, `force_stiffness.png`,
    `hysteresis.png`, `slides.png`, `training.png`.
    """
    import matplotlib.pyplot as plt

    out = pathlib.Path(out)
    jobs = [(plot_stress_strain, "stress_strain.png"),
            (plot_force_stiffness, "force_stiffness.png"),
            (plot_hysteresis, "hysteresis.png"), (plot_slides, "slides.png"),
            (plot_training, "training.png")]
    for plot, name in jobs:
        plt.close(plot(data, out / name))
    return [out / name for _, name in jobs]


def _field(data, name, default=None):
    """`data[name]` of a mapping (a loaded `.npz`) or `data.name` of a result Module."""
    if data is None:
        return default
    if isinstance(data, Mapping):  # a loaded .npz is a Mapping
        return data.get(name, default)
    return getattr(data, name, default)


def plot_damage(curve, cycle=None, *, rupture=None, fraction=0.5, path=None):
    """Fibril damage to rupture: stress and damage `D` against strain on the virgin path,
    a load--unload--reload path and the rupture point (`docs/tendon.md`, "Damage, yield
    and rupture").

    The upper panel is the tissue stress (MPa), the lower one the damage `D` (-), both
    against the tissue strain (%). The virgin path is the `DamageCurve` (to complete
    rupture); the cycle (a `DamageCycle`) unloads and reloads on the softer elastic path
    `V_f (1 - D) sigma_f + (1 - V_f) E_m eps` of the damage already done, below the
    virgin curve, until it meets it again at the old maximum strain.

    **Arguments:**

    - `curve`: a `tendax.tendon.DamageCurve`, or a mapping with `eps` (-), `sigma_t`
      (Pa) and `damage` (-) (the `curve.npz` of `tendax tendon failure`).
    - `cycle`: a `DamageCycle` or a mapping with `eps`, `sigma_t` (Pa), `damage`; or
      None (no cycle drawn). Its elastic stress `sigma_t` is drawn.
    - `rupture`: `(strain, stress)` (-, Pa) of the rupture point, e.g.
      `(rupture_strain(...), rupture_force(...) / A_t)`; None: not marked.
    - `fraction`: the damage of the rupture point (its label and marker in `D`).
    - `path`: PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    import numpy as np

    e = 100 * np.asarray(_field(curve, "eps"))
    s = np.asarray(_field(curve, "sigma_t")) / 1e6
    d = np.asarray(_field(curve, "damage"))
    fig, (top, bottom) = subplots(2, 1, sharex=True, figsize=(6.5, 6.2),
                                  height_ratios=(3, 2))
    top.plot(e, s, "k", label="virgin loading path")
    bottom.plot(e, d, "k", label="virgin loading path")
    k = int(np.nanargmax(s))
    top.plot([e[k]], [s[k]], "^", color="k", ms=7,
             label=f"peak {s[k]:.1f} MPa at {e[k]:.2f} %")
    if cycle is not None:
        ce = 100 * np.asarray(_field(cycle, "eps"))
        cs = np.asarray(_field(cycle, "sigma_t")) / 1e6
        cd = np.asarray(_field(cycle, "damage"))
        top_e = 100 * np.asarray(_field(cycle, "eps_max", np.maximum.accumulate(ce / 100)))
        # The damaged elastic branch: below the running maximum (the rest is virgin).
        below = ce < top_e - 1e-9 * max(1.0, float(np.max(np.abs(ce))))
        turn = np.flatnonzero(below)
        at = top_e[turn[0]] if turn.size else float(np.max(top_e))
        dd = cd[turn[0]] if turn.size else float(cd[-1])
        label = f"unload from {at:.3g} % and reload (D = {dd:.2f}): softer"
        top.plot(ce, np.where(below, cs, np.nan), color="tab:orange", lw=2.0, label=label)
        bottom.plot(ce, np.where(below, cd, np.nan), color="tab:orange", lw=2.0,
                    label="damage kept on unloading and reloading")
    if rupture is not None:
        re, rs = 100 * float(rupture[0]), float(rupture[1]) / 1e6
        label = f"rupture, D = {fraction:g}: {re:.2f} %, {rs:.1f} MPa"
        top.plot([re], [rs], "o", color="tab:red", ms=7, label=label)
        bottom.plot([re], [fraction], "o", color="tab:red", ms=7)
        bottom.axhline(fraction, color="tab:red", ls=":", lw=0.8)
    # Headroom above the peak for the legend.
    top.set(ylabel=f"tissue stress {SIGMA} (MPa)", ylim=(0, 1.45 * np.nanmax(s)))
    bottom.set(xlabel=f"tissue strain {EPS} (%)", ylabel="damage D (fraction broken, -)",
               ylim=(-0.03, 1.05), xlim=(min(0.0, e.min()), e.max()))
    top.legend(fontsize="small", loc="upper right")
    bottom.legend(fontsize="small", loc="upper left")
    caption(fig, "Fibril damage: yield, peak and rupture on the loading path; a reload "
                 "below the old maximum follows the softer, damaged tendon")
    return save(fig, path)
