"""Figures of the multiscale tendon law [M12 §2, Figs. 2--3, slides].

Every `plot_*` function takes the dict of `tendax.tendon.figure_curves` (names in
its module docstring, `tendax/tendon/_figures.py`; the arrays of `curves.npz`),
returns one matplotlib `Figure` and saves it when given a path;
`write_tendon_figures` writes all of them. matplotlib is imported inside the
functions, so `import tendax` stays light, and the backend is left to the caller.
"""

from __future__ import annotations

import pathlib


def _finish(fig, path):
    """Tight layout; save to `path` unless None; return `fig`."""
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def _idx(data, name):
    """Index of the parameter set `name` in `data["set_names"]`."""
    return list(data["set_names"]).index(name)


def plot_stress_strain(data, path=None):
    """Reference stress--strain with toe / heel / linear regions [M12 §2.1].

    **Arguments:** `data` the dict of `figure_curves`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    import matplotlib.pyplot as plt

    e, s = data["eps"] * 100, data["sigma_t"][0] / 1e6
    toe, heel = data["toe_end"] * 100, data["heel_end"] * 100
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.axvspan(0, toe, color="tab:blue", alpha=0.12, label="toe (E_t < 10 %)")
    ax.axvspan(toe, heel, color="tab:orange", alpha=0.12, label="heel")
    ax.axvspan(heel, 10, color="tab:green", alpha=0.12, label="linear (E_t > 95 %)")
    ax.plot(e, s, "k")
    ax.axvline(data["toe_strain"] * 100, color="k", ls=":", lw=0.8,
               label="pi^2 r_a^2 [M12 eq. 2]")
    ax.set(xlabel="eps_t (%)", ylabel="sigma_t (MPa)", xlim=(0, 10),
           ylim=(0, 1.05 * s[e <= 10].max()),
           title="Multiscale tendon law, reference set [M12 §2]")
    ax.legend(fontsize=8, loc="upper left")
    return _finish(fig, path)


def plot_force_stiffness(data, path=None):
    """[M12] Fig. 2: stiffness against force, with the linear bound of eq. 11.

    **Arguments:** `data` the dict of `figure_curves`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for name, k in zip(data["fs_names"], data["fs_stiffness"], strict=True):
        ax.plot(data["fs_force"], k / 1e3, label=str(name))
    ax.axhline(data["k_lin"][0] / 1e3, color="k", ls=":", label="k_t^lin (eq. 11)")
    ax.set(xlabel="force (N)", ylabel="stiffness (N/mm)", xlim=(0, 10),
           title="Force-stiffness [M12 Fig. 2]")
    ax.legend(fontsize=8)
    return _finish(fig, path)


def plot_hysteresis(data, path=None):
    """[M12] Fig. 3: the Kelvin--Voigt loop and hysteresis against `eta_t`.

    **Arguments:** `data` the dict of `figure_curves`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.plot(data["loop_strain"] * 100, data["loop_stress"] / 1e6, "k")
    a.set(xlabel="eps_t (%)", ylabel="sigma_t = F/A_t (MPa)",
          title=f"loop, eta_t = {data['loop_eta']:g} N s/m, "
                f"h = {100 * data['loop_hysteresis']:.1f} %")
    b.plot(data["eta_values"], 100 * data["eta_hysteresis"], "o-")
    b.axhspan(10, 30, color="tab:green", alpha=0.15, label="physiological 10-30 %")
    b.axvspan(2, 6, color="tab:blue", alpha=0.1, label="eta_t 2-6 N s/m [M12]")
    b.set(xlabel="eta_t (N s/m)", ylabel="hysteresis (%)", title="[M12 Fig. 3b]")
    b.legend(fontsize=8)
    fig.suptitle("running-like pulse: 10 N sin^2, 0.15 s stance", fontsize=9)
    return _finish(fig, path)


def plot_slides(data, path=None):
    """Slides: E_c = 0.2/0.5/1 GPa; healthy vs diseased; strain increase vs V_f.

    **Arguments:** `data` the dict of `figure_curves`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    e = data["eps"] * 100
    prefix = "slides E_c="  # the sets "slides E_c=<E_c / 1e9> GPa" of figure_curves
    for i, name in enumerate(data["set_names"]):
        if str(name).startswith(prefix):
            label = "E_c = " + str(name)[len(prefix):]
            axes[0].plot(e, data["sigma_t"][i] / 1e6, label=label)
    axes[0].set(xlim=(0, 5), ylim=(0, 10), xlabel="eps_t (%)", ylabel="sigma_t (MPa)",
                title="collagen modulus (slides)")
    healthy, sick = _idx(data, "slides E_c=1 GPa"), _idx(data, "slides diseased V_f=0.25")
    axes[1].plot(e, data["sigma_t"][healthy] / 1e6, label="healthy V_f = 50 %")
    axes[1].plot(e, data["sigma_t"][sick] / 1e6, label="diseased V_f = 25 %")
    axes[1].set(xlim=(0, 5), ylim=(0, 10), xlabel="eps_t (%)", ylabel="sigma_t (MPa)",
                title="Ehlers-Danlos-like disease (slides)")
    for j, s in enumerate(data["vf_stress"]):
        axes[2].plot(100 * data["vf_values"], data["vf_increase"][:, j],
                     "o-", label=f"sigma_t = {s / 1e6:g} MPa")
    axes[2].set(xlabel="V_f (%)", ylabel="Delta eps_t / eps_ref (%)",
                title="strain increase vs V_f (slides)")
    for ax in axes:
        ax.legend(fontsize=8)
    return _finish(fig, path)


def plot_training(data, path=None):
    """Untrained vs trained tendon [M12 §2.3]: higher `Ê`, lower `r_a`.

    **Arguments:** `data` the dict of `figure_curves`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    import matplotlib.pyplot as plt

    from ..tendon import TRAINED_CHANGES as TRAINED

    e = data["eps"] * 100
    ref, tr = _idx(data, "reference"), _idx(data, "trained")
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.plot(e, data["sigma_t"][ref] / 1e6, label="untrained (reference)")
    ax.plot(e, data["sigma_t"][tr] / 1e6,
            label=f"trained: E_hat {TRAINED['E_hat'] / 1e9:g} GPa, r_a {TRAINED['r_a']}")
    ax.set(xlabel="eps_t (%)", ylabel="sigma_t (MPa)", title="Training [M12 §2.3]",
           xlim=(0, 10), ylim=(0, 1.05 * data["sigma_t"][tr][e <= 10].max() / 1e6))
    ax.legend(fontsize=8)
    return _finish(fig, path)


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
