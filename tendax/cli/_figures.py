"""Figure handling of the command line: a file-only backend, figures closed once saved.

The plotting functions of `tendax.plot` never choose a matplotlib backend (a
notebook keeps its own) and return their `Figure`; the commands, which only write
PNG files, choose Agg here and close every figure they saved.
"""

from __future__ import annotations


def use_file_backend() -> None:
    """Select matplotlib's non-interactive Agg backend before the first figure.

    The commands write files only: Agg needs no display (ssh, CI) and never opens a
    window.
    """
    import matplotlib

    matplotlib.use("Agg")


def close(*figures) -> None:
    """Close figures that have been saved: pyplot keeps every open figure alive.

    **Arguments:**

    - `figures`: matplotlib `Figure`s.
    """
    import matplotlib.pyplot as plt

    for fig in figures:
        plt.close(fig)
