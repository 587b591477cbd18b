"""The curves behind the multiscale tendon figures [M12 §2, Figs. 2--3, slides].

`figure_curves` evaluates everything in three batched calls (one `stress_strain`,
one `force_stiffness`, one vmapped `load_cycle`) and returns a dict of arrays,
saved by `tendax tendon curves` as `curves.npz`:

- `eps` (-), `(E,)`: strain grid, -2 to 12 % in steps of 0.1 % (compression
  included); `set_names` `(S,)`: the parameter sets (`figure_parameter_sets`);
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

The figures themselves are drawn by `tendax.plot` (`write_tendon_figures` and the
`plot_*` functions); this module only computes.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._internal._presets import PRESETS as _PRESETS
from ._force import force_stiffness, force_table
from ._params import TendonParams
from ._stress_strain import linear_stiffness, stress_strain
from ._training import trained_tendon
from ._viscoelastic import load_cycle, running_force

PRESETS = _PRESETS["tendon"]
"""The `TendonParams` presets `figure_curves` accepts as its reference."""
SLIDES_EC = (0.2e9, 0.5e9, 1e9)
"""Collagen moduli `E_c` (Pa) of the slides' comparison."""
FIG2 = ((0.35, 3.0e-6), (0.65, 3.5e-6))
"""`(V_f, r_f)` of the two non-reference curves of [M12, Fig. 2]."""
ETAS = np.linspace(0.0, 8.0, 17)
"""Dashpot values `eta_t` (N s/m) of the hysteresis curve [M12, Fig. 3b]."""
T_LOOP = 0.35
"""Duration (s) of the load cycle: the 0.15 s stance of `running_force`, then relaxation."""


def stack_params(params: list[TendonParams]) -> TendonParams:
    """Stack parameter sets along a new leading axis: one batched `TendonParams`.

    **Arguments:**

    - `params`: a list of `TendonParams` (the same collagen law type in each).

    **Returns:** a `TendonParams` whose every field has a leading axis of length
    `len(params)`, for the batched `stress_strain`, `force_stiffness`, ...
    """
    return jax.tree.map(lambda *v: jnp.stack([jnp.asarray(x, dtype=float) for x in v]),
                        *params)


def figure_parameter_sets(preset: str = "cat_soleus") -> dict[str, TendonParams]:
    """The named parameter sets of the tendon figures, in the order of `set_names`.

    **Arguments:**

    - `preset`: the reference `TendonParams` preset, one of `PRESETS`.

    **Returns:** a dict name -> `TendonParams`: `"reference"`, the two [M12, Fig. 2]
    variants, the slides' `E_c` and diseased sets, `"trained"` (`trained_tendon` of
    the reference) and `"human patellar"`.

    **Raises:** `ValueError` for an unknown preset.
    """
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
    sets["trained"] = trained_tendon(ref)
    sets["human patellar"] = TendonParams.human_patellar()
    return sets


def _regions(eps, E_t):
    """Strains where `E_t` first reaches 10 % and 95 % of its value at the largest strain."""
    top = E_t[-1]
    tension = eps >= 0
    eps, E_t = eps[tension], E_t[tension]
    return float(eps[np.argmax(E_t >= 0.1 * top)]), float(eps[np.argmax(E_t >= 0.95 * top)])


def figure_curves(preset: str = "cat_soleus") -> dict:
    """Every curve of the tendon figures, in three batched solves.

    **Arguments:**

    - `preset`: the reference `TendonParams` preset, one of `PRESETS`.

    **Returns:** a dict of NumPy arrays and floats (names, shapes and units in the
    module docstring), as `tendax tendon curves` saves to `curves.npz`.

    **Raises:** `ValueError` for an unknown preset.
    """
    sets = figure_parameter_sets(preset)
    names = list(sets)
    batch = stack_params(list(sets.values()))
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
    k, e_at = force_stiffness(stack_params(fs_sets + slides), forces, return_strain=True)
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


