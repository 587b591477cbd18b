"""Figures of calibration uncertainty: the NUTS posterior as a corner plot, with the
Gauss--Newton ellipses and profile-likelihood intervals beside it, and the profiles.

matplotlib is imported inside the functions, so `import tendax` stays light.
"""

from __future__ import annotations

import dataclasses
import re


def parameter_unit(units, name: str) -> str | None:
    """The unit of the free parameter `name` (`"E"`, `"tendon.E_c"`, `"x[0]"`), or None.

    `units` is None, a dict `{name: unit}`, or a parameter object (`StringParams`,
    `MTUParams`, ...) whose fields declare their unit (`tendax` `param` metadata);
    a dotted name walks the nested parameter objects, an index `[i]` is ignored.
    """
    if units is None:
        return None
    if isinstance(units, dict):
        return units.get(name, units.get(re.sub(r"\[\d+\]$", "", name)))
    *path, leaf = re.sub(r"\[\d+\]$", "", name).split(".")
    target = units
    for part in path:
        target = getattr(target, part, None)
    if target is None or not dataclasses.is_dataclass(target):
        return None
    for field in dataclasses.fields(target):
        if field.name == leaf:
            return field.metadata.get("unit")
    return None


_PREFIXES = {-9: "n", -6: "µ", -3: "m", 3: "k", 6: "M", 9: "G"}
_PREFIXABLE = ("Pa", "m", "N", "s", "N/m", "Hz", "J")
"""Units that take an SI prefix as they are written (not `m^2`, `kg/m^3`, ...)."""


def _scaled_unit(values, unit):
    """`(factor, label)`: the values are shown divided by `factor`, in the unit `label`
    (`"MPa"`, `"mm"`; `"1e-06 m^2"` where a prefix would misread), so that tick labels
    stay short and no offset text (`1e7`) hides the values."""
    import numpy as np

    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    top = float(v.max()) if v.size else 0.0
    if top == 0.0:
        return 1.0, unit
    e = int(np.clip(np.floor(np.log10(top) / 3) * 3, -9, 9))
    if e == 0 or not unit or (unit not in _PREFIXABLE and 1e-2 <= top < 1e4):
        return 1.0, unit
    if unit in _PREFIXABLE:
        return 10.0**e, _PREFIXES[e] + unit
    return 10.0**e, f"1e{e}" + ("" if unit == "-" else f" {unit}")


def value_text(units, name: str, value, stderr=None) -> str:
    """`name = value ± stderr unit` with an SI-prefixed unit (`E = 24 ± 0.01 MPa`), the
    unit of `name` looked up as `parameter_unit` does; `name = value` without one."""
    unit = parameter_unit(units, name)
    if not unit:
        return f"{name} = {value:.4g}" + ("" if stderr is None else f" ± {stderr:.2g}")
    factor, shown = _scaled_unit([value], unit)
    text = f"{name} = {value / factor:.4g}"
    if stderr is not None:
        text += f" ± {stderr / factor:.2g}"
    return text + ("" if shown == "-" else f" {shown}")


def _label(units, name: str, values=None) -> str:
    """`name (unit)`, the unit prefixed as `_scaled_unit` shows `values`; else `name`."""
    unit = parameter_unit(units, name)
    if not unit:
        return name
    return f"{name} ({_scaled_unit(values, unit)[1] if values is not None else unit})"


def _value_ticks(axis, values, unit) -> None:
    """At most 4 tick labels of a linear axis in the unit of `_scaled_unit`."""
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    factor, _ = _scaled_unit(values, unit)
    axis.set_major_locator(MaxNLocator(nbins=3))
    axis.set_major_formatter(FuncFormatter(lambda v, pos: f"{v / factor:.4g}"))


def _value_text(name, values, unit) -> str:
    """`name = mean ± sd unit` of the draws `values`, in the unit of `_scaled_unit`."""
    import numpy as np

    factor, label = _scaled_unit(values, unit)
    text = f"{name} = {np.mean(values) / factor:.4g} ± {np.std(values, ddof=1) / factor:.2g}"
    return text + (f" {label}" if label and label != "-" else "")


def plot_corner(posterior, *, uncertainty=None, profile=None, truths=None, bins: int = 30,
                log=None, path=None, units=None):
    """Corner plot of a `tendax.calibrate.Posterior`: histograms on the diagonal, draws
    below it.

    Optional overlays: the Gauss--Newton normal densities and 1-/2-sigma ellipses of
    an `Uncertainty` (`FitResult.uncertainty`), the intervals of a `ProfileResult`
    (dashed, diagonal) and the true values.

    **Arguments:**

    - `posterior`: the `Posterior` of `tendax.calibrate.sample_posterior`.
    - `uncertainty`: an `Uncertainty` with the same names (None: no overlay).
    - `profile`: a `ProfileResult` (None: no overlay).
    - `truths`: true values `(p,)` (None: none drawn).
    - `bins`: histogram bins.
    - `log`: names drawn on log axes (default: positive draws spanning over a decade,
      e.g. a stiffness with a long tail under a prior flat in its log).
    - `path`: where to save the PNG (None: don't save).
    - `units`: the parameters' units for the axis labels and the values above each
      histogram (posterior mean ± standard deviation): a dict `{name: unit}` or the
      parameter object of the fit (its fields declare their units), see
      `parameter_unit`; None: names only.

    **Returns:** the matplotlib `Figure`.
    """
    import matplotlib.pyplot as plt
    import numpy as np

    x = posterior.flat
    names = list(posterior.names)
    p = len(names)
    fig, axes = plt.subplots(p, p, figsize=(2.3 * p + 0.6, 2.3 * p + 0.4), squeeze=False)
    if log is None:
        log = [n for k, n in enumerate(names)
               if x[:, k].min() > 0 and x[:, k].max() > 10 * x[:, k].min()]
    logs = [n in log for n in names]
    edges = [np.geomspace(x[:, k].min(), x[:, k].max(), bins + 1) if logs[k] else bins
             for k in range(p)]
    gn = None
    if uncertainty is not None:
        index = [list(uncertainty.names).index(n) for n in names]
        gn = (np.asarray(uncertainty.values)[index],
              np.asarray(uncertainty.cov)[np.ix_(index, index)])
    for i in range(p):
        for j in range(p):
            ax = axes[i, j]
            if j > i:
                ax.axis("off")
                continue
            if i == j:
                ax.hist(x[:, i], bins=edges[i], density=True, color="C0", alpha=0.6,
                        label="NUTS")
                if gn is not None and np.isfinite(gn[1][i, i]) and gn[1][i, i] > 0:
                    m, s = gn[0][i], np.sqrt(gn[1][i, i])
                    g = (np.geomspace if logs[i] else np.linspace)(x[:, i].min(),
                                                                   x[:, i].max(), 400)
                    ax.plot(g, np.exp(-0.5 * ((g - m) / s) ** 2) / (s * np.sqrt(2 * np.pi)),
                            color="C1", label="Gauss-Newton")
                if profile is not None and names[i] in profile.profiles:
                    for end in profile.profiles[names[i]].interval:
                        if np.isfinite(end):
                            ax.axvline(end, color="C2", ls="--", lw=1)
                    ax.plot([], [], color="C2", ls="--",
                            label=f"profile {profile.level:.0%}")
                ax.set_yticks([])
                if units is not None:  # the values, with their units
                    ax.set_title(_value_text(names[i], x[:, i],
                                             parameter_unit(units, names[i])), fontsize=8)
            else:
                ax.plot(x[:, j], x[:, i], ".", ms=1.5, alpha=0.3, color="C0")
                if gn is not None:
                    _ellipses(ax, gn[0][[j, i]], gn[1][np.ix_([j, i], [j, i])])
            if logs[j]:
                ax.set_xscale("log")
            elif units is not None:
                _value_ticks(ax.xaxis, x[:, j], parameter_unit(units, names[j]))
            if logs[i] and i != j:
                ax.set_yscale("log")
            elif units is not None and i != j:
                _value_ticks(ax.yaxis, x[:, i], parameter_unit(units, names[i]))
            if truths is not None:
                ax.axvline(truths[j], color="k", lw=0.8)
                if i != j:
                    ax.axhline(truths[i], color="k", lw=0.8)
            if i == p - 1:
                ax.set_xlabel(_label(units, names[j], None if logs[j] else x[:, j]))
            else:
                ax.set_xticklabels([])
            if j == 0 and i > 0:
                ax.set_ylabel(_label(units, names[i], None if logs[i] else x[:, i]))
            elif i != j:
                ax.set_yticklabels([])
    axes[0, 0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.05, 1.0))
    c, d = posterior.samples.shape[:2]
    fig.suptitle(f"posterior: {c} chain(s) x {d} draws, {posterior.divergences} divergences",
                 fontsize=9)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def _ellipses(ax, mean, cov):
    """1- and 2-sigma ellipses of a 2-D normal (skipped where `cov` is not finite)."""
    import numpy as np

    if not np.all(np.isfinite(cov)):
        return
    w, v = np.linalg.eigh(cov)
    t = np.linspace(0, 2 * np.pi, 100)
    circle = np.stack([np.cos(t), np.sin(t)])
    for k in (1.0, 2.0):
        pts = mean[:, None] + k * (v * np.sqrt(np.clip(w, 0, None))) @ circle
        ax.plot(pts[0], pts[1], color="C1", lw=0.9)


def plot_profile(result, path=None, *, units=None):
    """The profile-likelihood statistic `D` of each profiled parameter, with its
    threshold, the profile interval (dashed) and the Gauss--Newton interval (dotted).

    **Arguments:** `result` a `tendax.calibrate.ProfileResult`; `path` where to save
    the PNG (None: don't save); `units` as `plot_corner` (the x-axis labels).

    **Returns:** the matplotlib `Figure`.
    """
    import matplotlib.pyplot as plt
    import numpy as np

    profs = list(result.profiles.values())
    fig, axes = plt.subplots(1, len(profs), figsize=(3.6 * len(profs), 3.2), squeeze=False)
    for ax, prof in zip(axes[0], profs, strict=True):
        ax.plot(prof.grid, prof.statistic, "o-", ms=3, label="profile")
        for k, end in enumerate(prof.gn_interval):
            ax.axvline(end, color="C1", ls=":", lw=1, label="Gauss-Newton" if k else None)
        ax.axhline(prof.threshold, color="0.4", lw=0.8)
        for k, end in enumerate(prof.interval):
            if np.isfinite(end):
                ax.axvline(end, color="C2", ls="--", lw=1,
                           label=f"profile {result.level:.0%}" if k else None)
        ax.set_ylim(0, max(1.5 * prof.threshold, 1.0))
        ax.set(xlabel=_label(units, prof.name, prof.grid), ylabel="D = ΔRSS / σ² (-)")
        if units is not None:
            _value_ticks(ax.xaxis, prof.grid, parameter_unit(units, prof.name))
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
