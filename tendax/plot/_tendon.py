"""Curves and figures of the multiscale tendon law [M12 §2, Figs. 2--3, slides].

`compute_curves` evaluates everything in three batched calls (one `stress_strain`,
one `force_stiffness`, one vmapped `load_cycle`) and returns a dict of arrays,
saved by `tendax tendon curves` as `curves.npz`:

- `eps` (-), `(E,)`: strain grid, -2 to 12 % in steps of 0.1 % (compression
  included); `set_names` `(S,)`: the parameter sets (`parameter_sets`);
  `sigma_t`, `E_t` (Pa), `crimp_amplitude` (m): `(S, E)`; `k_lin` (N/m) `(S,)`.
- `fs_force` (N) `(F,)`, `fs_stiffness` (N/m) `(3, F)`: [M12, Fig. 2] for
  `fs_names` (reference, V_f/r_f = 35 %/3.0 µm, 65 %/3.5 µm).
- `vf_values` (-) `(V,)`, `vf_stress` (Pa) `(3,)`, `vf_strain` (-) `(V, 3)`,
  `vf_increase` (%) `(V, 3)`: slides' `Delta eps_t / eps_ref` against `V_f` at
  `sigma_t` = 1, 3, 6 MPa, reference `V_f` = 50 %.
- `loop_t` (s), `loop_force` (N), `loop_stress` (Pa, `F/A_t`), `loop_strain` (-),
  `loop_eta` (N s/m), `loop_hysteresis` (-): the Kelvin--Voigt cycle at the
  preset's `eta_t` under `running_force`; `eta_values` (N s/m),
  `eta_hysteresis` (-): hysteresis against `eta_t` over 0--8 N s/m.
- `toe_end`, `heel_end` (-): strains where `E_t` reaches 10 % and 95 % of
  `E_t` at the largest strain (toe / heel / linear regions of the reference);
  `toe_strain` (-): `pi^2 r_a^2` of the reference [M12, eq. 2].
"""

from __future__ import annotations

import pathlib

import equinox as eqx
import jax
import jax.numpy as jnp
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..tendon._force import force_stiffness, force_table  # noqa: E402
from ..tendon._stress_strain import TendonParams, linear_stiffness, stress_strain  # noqa: E402
from ..tendon._viscoelastic import load_cycle, running_force  # noqa: E402

PRESETS = ("cat_soleus", "human_patellar", "slides_tendon")
TRAINED = {"E_hat": 1.5e9, "r_a": 0.05}
"""Trained tendon [M12 §2.3]: more cross-links (`Ê` 1 -> 1.5 GPa) and less crimp
(`r_a` 0.075 -> 0.05), our choice, the same as `tendax._mtu.TRAINED_CHANGES`."""
SLIDES_EC = (0.2e9, 0.5e9, 1e9)
FIG2 = ((0.35, 3.0e-6), (0.65, 3.5e-6))
ETAS = np.linspace(0.0, 8.0, 17)
T_LOOP = 0.35


def stack(params: list[TendonParams]) -> TendonParams:
    """Stack parameter sets along a new leading axis (a batch)."""
    return jax.tree.map(lambda *v: jnp.stack([jnp.asarray(x, dtype=float) for x in v]),
                        *params)


def parameter_sets(preset: str = "cat_soleus") -> dict[str, TendonParams]:
    """The named parameter sets of the figures (see the module docstring)."""
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {PRESETS}, got {preset!r}.")
    ref = getattr(TendonParams, preset)()
    sets = {"reference": ref}
    for v, r in FIG2:
        sets[f"V_f={v:.2f}, r_f={r * 1e6:.1f}um"] = eqx.tree_at(
            lambda p: (p.V_f, p.r_f), ref, (v, r))
    for e in SLIDES_EC:
        sets[f"slides E_c={e / 1e9:g} GPa"] = TendonParams.slides_tendon(E_hat=e)
    sets["slides diseased V_f=0.25"] = TendonParams.slides_tendon(V_f=0.25)
    sets["trained"] = eqx.tree_at(lambda p: (p.E_hat, p.r_a), ref,
                                  (TRAINED["E_hat"], TRAINED["r_a"]))
    sets["human patellar"] = TendonParams.human_patellar()
    return sets


def _regions(eps, E_t):
    top = E_t[-1]
    tension = eps >= 0
    eps, E_t = eps[tension], E_t[tension]
    return float(eps[np.argmax(E_t >= 0.1 * top)]), float(eps[np.argmax(E_t >= 0.95 * top)])


def compute_curves(preset: str = "cat_soleus") -> dict:
    """All arrays of the figures (names in the module docstring)."""
    sets = parameter_sets(preset)
    names = list(sets)
    batch = stack(list(sets.values()))
    eps = np.arange(-20, 121) * 1e-3
    ss = stress_strain(batch, eps)
    out = {"eps": eps, "set_names": np.array(names), "sigma_t": np.asarray(ss.sigma_t),
           "E_t": np.asarray(ss.E_t), "crimp_amplitude": np.asarray(ss.crimp_amplitude),
           "k_lin": np.asarray(linear_stiffness(batch))}
    out["toe_end"], out["heel_end"] = _regions(eps, out["E_t"][0])
    out["toe_strain"] = float(sets["reference"].toe_strain)

    # Fig. 2 sets and the slides' V_f sweep in one force_stiffness call: the slides
    # set has the cat soleus A_t, so one force grid serves both.
    vf = np.linspace(0.25, 0.5, 6)
    vf_stress = np.array([1e6, 3e6, 6e6])
    slides = [TendonParams.slides_tendon(V_f=v) for v in vf]
    fs_sets = [sets[n] for n in names[:3]]
    a_t = float(TendonParams.slides_tendon().A_t)
    f_grid = np.linspace(0.0, 10.0, 101)
    forces = np.concatenate([f_grid, vf_stress * a_t])
    k, e_at = force_stiffness(stack(fs_sets + slides), forces, return_strain=True)
    k, e_at = np.asarray(k), np.asarray(e_at)
    ref_strain = e_at[-1, f_grid.size:]  # V_f = 50 %
    out.update(fs_force=f_grid, fs_stiffness=k[:3, :f_grid.size], fs_names=np.array(names[:3]),
               vf_values=vf, vf_stress=vf_stress, vf_strain=e_at[3:, f_grid.size:],
               vf_increase=100 * (e_at[3:, f_grid.size:] / ref_strain - 1))

    ref = sets["reference"]
    table = force_table(ref)
    ts = np.linspace(0.0, T_LOOP, 701)
    cycle = load_cycle(ref, running_force, T_LOOP, ts=ts, table=table)
    out.update(loop_t=ts, loop_force=np.asarray(cycle.force),
               loop_stress=np.asarray(cycle.force) / float(ref.A_t),
               loop_strain=np.asarray(cycle.strain), loop_eta=float(ref.eta_t),
               loop_hysteresis=float(cycle.hysteresis))
    # eta_t = 0 is the elastic path (no dissipation, hysteresis 0 by definition); the
    # others are one vmapped solve with a shared table.
    h = jax.vmap(lambda e: load_cycle(
        eqx.tree_at(lambda p: p.eta_t, ref, e), running_force, T_LOOP,
        ts=jnp.array([0.0, T_LOOP]), table=table).hysteresis)(jnp.asarray(ETAS[1:]))
    out.update(eta_values=ETAS, eta_hysteresis=np.concatenate([[0.0], np.asarray(h)]))
    return out


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return pathlib.Path(path)


def _idx(data, name):
    return list(data["set_names"]).index(name)


def plot_stress_strain(data, path):
    """Reference stress--strain with toe / heel / linear regions [M12 §2.1]."""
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
    return _save(fig, path)


def plot_force_stiffness(data, path):
    """[M12] Fig. 2: stiffness against force, with the linear bound of eq. 11."""
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for name, k in zip(data["fs_names"], data["fs_stiffness"], strict=True):
        ax.plot(data["fs_force"], k / 1e3, label=str(name))
    ax.axhline(data["k_lin"][0] / 1e3, color="k", ls=":", label="k_t^lin (eq. 11)")
    ax.set(xlabel="force (N)", ylabel="stiffness (N/mm)", xlim=(0, 10),
           title="Force-stiffness [M12 Fig. 2]")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_hysteresis(data, path):
    """[M12] Fig. 3: the Kelvin--Voigt loop and hysteresis against `eta_t`."""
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
    return _save(fig, path)


def plot_slides(data, path):
    """Slides: E_c = 0.2/0.5/1 GPa; healthy vs diseased; strain increase vs V_f."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    e = data["eps"] * 100
    for ec in SLIDES_EC:
        i = _idx(data, f"slides E_c={ec / 1e9:g} GPa")
        axes[0].plot(e, data["sigma_t"][i] / 1e6, label=f"E_c = {ec / 1e9:g} GPa")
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
    return _save(fig, path)


def plot_training(data, path):
    """Untrained vs trained tendon [M12 §2.3]: higher `Ê`, lower `r_a`."""
    e = data["eps"] * 100
    ref, tr = _idx(data, "reference"), _idx(data, "trained")
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.plot(e, data["sigma_t"][ref] / 1e6, label="untrained (reference)")
    ax.plot(e, data["sigma_t"][tr] / 1e6,
            label=f"trained: E_hat {TRAINED['E_hat'] / 1e9:g} GPa, r_a {TRAINED['r_a']}")
    ax.set(xlabel="eps_t (%)", ylabel="sigma_t (MPa)", title="Training [M12 §2.3]",
           xlim=(0, 10), ylim=(0, 1.05 * data["sigma_t"][tr][e <= 10].max() / 1e6))
    ax.legend(fontsize=8)
    return _save(fig, path)


def write_all(data, out) -> list[pathlib.Path]:
    """Every figure as a PNG under `out`."""
    out = pathlib.Path(out)
    return [
        plot_stress_strain(data, out / "stress_strain.png"),
        plot_force_stiffness(data, out / "force_stiffness.png"),
        plot_hysteresis(data, out / "hysteresis.png"),
        plot_slides(data, out / "slides.png"),
        plot_training(data, out / "training.png"),
    ]
