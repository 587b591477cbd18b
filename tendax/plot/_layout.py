"""Layout shared by the figures: caption-like titles that fit, plain tick labels, saving.

Nothing here touches `matplotlib.rcParams`: sizes are relative (`"small"`), so the
user's style (font size, colours, `plt.style.use`) still applies; the layout engine
is chosen per figure (`layout="constrained"`).
"""

from __future__ import annotations

import textwrap

DPI = 120
"""Resolution of the saved PNGs (dots per inch)."""


def figure(**kwargs):
    """A `Figure` with constrained layout (text never overlaps a neighbouring axes)."""
    import matplotlib.pyplot as plt

    return plt.figure(layout="constrained", **kwargs)


def subplots(*args, **kwargs):
    """`plt.subplots` with constrained layout."""
    import matplotlib.pyplot as plt

    return plt.subplots(*args, layout="constrained", **kwargs)


def _wrap(fig, text: str, size) -> str:
    """Wrap `text` to lines that fit the width of `fig` at font `size`."""
    from matplotlib.font_manager import FontProperties

    points = FontProperties(size=size).get_size_in_points()
    # An average glyph of the default sans-serif fonts is ~0.55 em wide.
    width = max(20, int(0.92 * fig.get_figwidth() * 72 / (0.55 * points)))
    return "\n".join(textwrap.fill(part, width) for part in text.split("\n"))


def caption(fig, text: str, size="medium") -> None:
    """The figure's caption-like title, wrapped to the figure's width."""
    fig.suptitle(_wrap(fig, text, size), fontsize=size)


def axes_title(ax, text: str, size="medium") -> None:
    """An axes title wrapped to the axes' width."""
    from matplotlib.font_manager import FontProperties

    fig = ax.get_figure()
    points = FontProperties(size=size).get_size_in_points()
    frac = ax.get_position().width
    width = max(12, int(0.95 * frac * fig.get_figwidth() * 72 / (0.55 * points)))
    ax.set_title("\n".join(textwrap.fill(p, width) for p in text.split("\n")), fontsize=size)


def plain_ticks(ax, nbins: int = 5, axes: str = "xy") -> None:
    """At most `nbins` intervals of tick labels, written in full (no offset text).

    An offset (`1e-7 - 4.59e1`) hides the values; few ticks keep the labels of a
    small panel apart.
    """
    from matplotlib.ticker import MaxNLocator, ScalarFormatter

    for name in axes:
        axis = getattr(ax, f"{name}axis")
        axis.set_major_locator(MaxNLocator(nbins=nbins))
        axis.set_major_formatter(ScalarFormatter(useOffset=False))


def save(fig, path):
    """Save `fig` as a PNG at `path` unless None; return `fig`."""
    if path is not None:
        fig.savefig(path, dpi=DPI)
    return fig
