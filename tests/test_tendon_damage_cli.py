"""Fibril damage around the library: the figure (`tendax.plot.plot_damage`), the command
`tendax tendon failure`, the rupture grid (`tendax.grid.rupture_model`) and the
pathology presets, each checked by number against `tendax.tendon`'s functions.

One small tendon (human patellar, default Weibull failure), 61 strains and one
load-unload-reload cycle, computed once per module; the command runs once, in-process.
"""

import types

import matplotlib.pyplot as plt
import numpy as np
import pytest
from test_figures_layout import layout_problems

from tendax.tendon import (
    TendonParams,
    WeibullFailure,
    damage_curve,
    damage_cycle,
    rupture_force,
    rupture_strain,
)

POINTS = 61
CYCLE = (0.065, 0.0, 0.1)


@pytest.fixture(scope="module")
def lib():
    """The library's numbers for the inputs the command gets (same shapes: the command
    reuses these compiled solves)."""
    from tendax.cli._tendon import _cycle_path

    p, f = TendonParams.human_patellar(), WeibullFailure()
    complete = float(rupture_strain(p, f, 0.999))
    eps = np.linspace(0.0, 1.15 * complete, POINTS)
    ts, path = _cycle_path(CYCLE, POINTS)
    return types.SimpleNamespace(
        params=p, failure=f, eps=eps, curve=damage_curve(p, f, eps),
        cycle=damage_cycle(p, f, path, ts), strain=float(rupture_strain(p, f)),
        force=float(rupture_force(p, f)), complete=complete)


# -- the figure ------------------------------------------------------------------


def _line(ax, start):
    return next(line for line in ax.get_lines() if line.get_label().startswith(start))


def test_figure_shows_the_softer_reload_and_the_rupture_point(lib):
    from tendax.plot import plot_damage

    stress = lib.force / lib.params.A_t
    fig = plot_damage(lib.curve, lib.cycle, rupture=(lib.strain, stress))
    top, bottom = fig.axes
    ve, vs = _line(top, "virgin").get_data()
    re, rs = _line(top, "unload").get_data()
    np.testing.assert_allclose(ve, 100 * lib.eps)  # strain in %, stress in MPa
    np.testing.assert_allclose(vs, np.asarray(lib.curve.sigma_t) / 1e6)
    # The reload lies below the virgin curve at the same strain (the damaged path).
    ok = np.isfinite(rs) & (re > 0.5)
    assert ok.sum() > 20
    assert np.all(rs[ok] < np.interp(re[ok], ve, vs) - 0.5)
    # The marked rupture point is rupture_strain, and its stress F / A_t, at D = 0.5.
    x, y = _line(top, "rupture").get_data()
    np.testing.assert_allclose([x[0], y[0]], [100 * lib.strain, stress / 1e6], rtol=1e-12)
    assert "D = 0.5" in _line(top, "rupture").get_label()
    dx, dy = bottom.get_lines()[2].get_data()  # virgin, cycle, rupture marker
    np.testing.assert_allclose([dx[0], dy[0]], [100 * lib.strain, 0.5])
    # The peak marker is the largest stress of the virgin path.
    px, py = _line(top, "peak").get_data()
    assert py[0] == pytest.approx(vs.max()) and "MPa" in top.get_ylabel()
    assert "%" in bottom.get_xlabel() and "damage" in bottom.get_ylabel()
    assert not layout_problems(fig)
    plt.close(fig)
