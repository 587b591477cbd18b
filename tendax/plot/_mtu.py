"""Figures of the fixed-end contraction [M12 §4.1-4.2] and the muscle curves [eqs. 16-18].

Every function returns its matplotlib `Figure` and saves it when given a path.
matplotlib (and the muscle model) are imported inside the functions, so `import
tendax` stays light, and the backend is left to the caller.
"""

from __future__ import annotations

import numpy as np

from ._layout import caption, save, subplots


def _finish(fig, axes, path):
    """Grid and legend on `axes`; save to `path` unless None."""
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    return save(fig, path)


def plot_fec(results: dict, path=None, *, title: str = ""):
    """Force, muscle length, muscle velocity and activation of fixed-end contractions
    [M12 §4.1-4.2] against time.

    **Arguments:**

    - `results`: label -> `tendax.mtu.ContractionResult` of
      `tendax.mtu.fixed_end_contraction` (one curve per label).
    - `path`: where to save the PNG (None: don't save).
    - `title`: figure title.

    **Returns:** the matplotlib `Figure`.
    """
    fig, axes = subplots(2, 2, figsize=(10, 7), sharex=True)
    ax_f, ax_l, ax_v, ax_a = axes.ravel()
    for k, (label, res) in enumerate(results.items()):
        ts = np.asarray(res.ts)
        color = f"C{k}"
        ax_f.plot(ts, np.asarray(res.tendon_force), color=color, label=label)
        ax_l.plot(ts, 1e3 * np.asarray(res.fiber_length), color=color, label=label)
        ax_v.plot(ts, 1e3 * np.asarray(res.fiber_velocity), color=color, label=label)
        ax_a.plot(ts, np.asarray(res.activation), color=color, label=f"$n_a$ {label}")
        if k == 0:  # the [M12] state (l / l_opt, n_e, n_a): n_e is the excitation
            ax_a.plot(ts, np.asarray(res.state)[..., 1], "k:", lw=1, label="$n_e$")
    ax_f.set_ylabel("MTU force F (N)")
    ax_l.set_ylabel("muscle length l (mm)")
    ax_v.set_ylabel("muscle velocity l' (mm/s)")
    ax_a.set_ylabel("activation (-)")
    for ax in (ax_v, ax_a):
        ax.set_xlabel("time t (s)")
    caption(fig, title or "Fixed-end contraction, tetanus h(t) - h(t - 0.5) [M12 §3.3]")
    return _finish(fig, axes.ravel(), path)


def plot_contraction(results: dict, path=None, *, title: str = ""):
    """Tendon force, fiber and MTU length, fiber velocity and activation against time.

    **Arguments:**

    - `results`: label -> `tendax.mtu.ContractionResult` (one curve per label).
    - `path`: where to save the PNG (None: don't save).
    - `title`: figure title (default: a caption naming the quantities).

    **Returns:** the matplotlib `Figure`.
    """
    fig, axes = subplots(2, 2, figsize=(10, 7), sharex=True)
    ax_f, ax_l, ax_v, ax_a = axes.ravel()
    for k, (label, res) in enumerate(results.items()):
        ts, color = np.asarray(res.ts), f"C{k}"
        ax_f.plot(ts, np.asarray(res.tendon_force), color=color, label=label)
        ax_l.plot(ts, 1e3 * np.asarray(res.fiber_length), color=color,
                  label=f"fiber {label}")
        ax_v.plot(ts, 1e3 * np.asarray(res.fiber_velocity), color=color, label=label)
        ax_a.plot(ts, np.asarray(res.activation), color=color, label=label)
    ax_m = ax_l.twinx()  # the MTU length is ~5x the fiber's: its own axis
    first = next(iter(results.values()))
    ax_m.plot(np.asarray(first.ts), 1e3 * np.asarray(first.mtu_length), "k:", lw=1,
              label="MTU (right axis)")
    ax_m.set_ylabel("MTU length l_MT (mm)")
    ax_m.legend(fontsize="small", loc="lower right")
    ax_f.set_ylabel("tendon force F_T (N)")
    ax_l.set_ylabel("fiber length l (mm)")
    ax_v.set_ylabel("fiber velocity l' (mm/s)")
    ax_a.set_ylabel("activation (-)")
    for ax in (ax_v, ax_a):
        ax.set_xlabel("time t (s)")
    caption(fig, title or "Muscle-tendon unit along its prescribed length: tendon force, "
                          "fiber length and velocity, activation")
    return _finish(fig, axes.ravel(), path)


def plot_muscle_curves(muscle, path=None):
    """The force-velocity [M12, eq. 18] and force-length [eqs. 16-17] curves.

    **Arguments:** `muscle` a `MuscleParams`; `path` PNG path or None.

    **Returns:** the matplotlib `Figure`.
    """
    from ..muscle import force_length, force_velocity, passive_force

    v_m, l_opt = float(muscle.v_m), float(muscle.l_opt)
    v = np.linspace(1.3 * v_m, -2.0 * v_m, 801)
    l = np.linspace(0.5 * l_opt, 1.6 * l_opt, 801)
    fig, (ax_v, ax_l) = subplots(1, 2, figsize=(10, 4.4))
    ax_v.plot(v, np.asarray(force_velocity(muscle, v)))
    ax_v.axhline(float(muscle.C_m), ls="--", color="gray", lw=1, label="$C_m$")
    ax_v.axvline(v_m, ls=":", color="gray", lw=1, label="$v_m$")
    ax_v.set_xlabel("muscle velocity v (m/s)")
    ax_v.set_ylabel("force-velocity factor $f_v$ (-)")
    ax_v.set_title("force-velocity [M12, eq. 18]")
    ax_l.plot(l / l_opt, np.asarray(force_length(muscle, l)), label="$f_l$ (eq. 17)")
    ax_l.plot(l / l_opt, np.asarray(passive_force(muscle, l)) / float(muscle.F_max),
              label="$F_{km}/F_{max}$ (eq. 16)")
    ax_l.set_ylim(0, 1.5)
    ax_l.set_xlabel("$l / l_{opt}$ (-)")
    ax_l.set_ylabel("normalised force (-)")
    ax_l.set_title("force-length [M12, eqs. 16-17]")
    caption(fig, "Hill muscle curves (v < 0: shortening, down to v_m) [M12 §3]")
    return _finish(fig, (ax_v, ax_l), path)


def plot_tendon_tables(tables: dict, x_o: float, path=None):
    """Tendon force against elongation for each `tendax.tendon.TendonTable` in `tables`.

    **Arguments:** `tables` label -> table; `x_o` rest length (m); `path` or None.

    **Returns:** the matplotlib `Figure`.
    """
    eps = np.linspace(0.0, 0.12, 601)
    fig, ax = subplots(figsize=(5.5, 4.4))
    for label, table in tables.items():
        F = table.A_t * table.stress(eps)
        ax.plot(1e3 * x_o * eps, np.asarray(F), label=label)
    ax.set_xlim(0, 1e3 * x_o * eps[-1])
    ax.set_ylim(0, 40)
    ax.set_xlabel("tendon elongation x - x_o (mm)")
    ax.set_ylabel("tendon force $F_{kt}$ (N)")
    caption(fig, "Tendon force against elongation [M12, eqs. 10-11]")
    return _finish(fig, (ax,), path)
