"""Progress bars that stay small in a log file: one policy for tqdm and diffrax bars.

On a terminal a bar redraws itself in place (`\\r`), so frequent refreshes cost
nothing; written to a file every refresh is kept (measured: 135 KB of `\\r` updates
from one 40 s `tendax string sweep` redirected to a file, diffrax's bar refreshing
every 20 solver steps). So a bar refreshes at most every `TERMINAL_INTERVAL` s on a
terminal and every `FILE_INTERVAL` s elsewhere, and `progress=None` follows tqdm's
`disable=None`: no bar at all unless the output is a terminal or a notebook, where
`tqdm.auto` draws a widget. Every bar of tendax (sweeps, fits, profiles, grids, the CLI)
follows this policy.

- `progress_bar(total, desc, progress)`: the bar of a long job (a widget in a notebook);
- `bar_options(progress, file)`: keyword arguments for `tqdm.tqdm`.
- `shows_bar(progress)`: whether a bar will be drawn;
- `progress_meter(progress)`: a diffrax progress meter with the same policy (for
  `diffrax.diffeqsolve(progress_meter=...)`).
"""

from __future__ import annotations

import sys

import diffrax

TERMINAL_INTERVAL = 0.1
"""Shortest time between two refreshes of a bar on a terminal (s; tqdm's default)."""
FILE_INTERVAL = 30.0
"""Shortest time between two refreshes of a bar written to a file or pipe (s)."""


def _isatty(file) -> bool:
    try:
        return bool(file.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed file
        return False


def in_notebook() -> bool:
    """Whether `tqdm.auto` draws notebook widgets here (a Jupyter kernel)."""
    try:
        from tqdm.auto import tqdm
        from tqdm.notebook import tqdm as notebook_tqdm
    except ImportError:  # ipywidgets missing: text bars
        return False
    return issubclass(tqdm, notebook_tqdm)


def progress_bar(total: int, desc: str, progress: bool | None = True, **kwargs):
    """A tqdm bar with the module's policy (`bar_options`; a widget in a notebook).

    **Arguments:** `total` units of work; `desc` the bar's label; `progress` as
    `bar_options`; `kwargs` more tqdm options (`unit`, `initial`, `leave`, ...).

    **Returns:** the bar (a context manager; `update`, `close`).
    """
    from tqdm.auto import tqdm

    options = bar_options(progress)
    if in_notebook():
        options.pop("file")  # the widget draws in the cell, not on stderr
    return tqdm(total=int(total), desc=desc, **options, **kwargs)


def bar_options(progress: bool | None = True, file=None) -> dict:
    """Keyword arguments for `tqdm.tqdm` that follow the module's policy.

    **Arguments:**

    - `progress`: True: show the bar; False: hide it; None: show it only when `file`
      is a terminal or in a notebook.
    - `file`: where the bar writes (None: `sys.stderr`, tqdm's default).

    **Returns:** a dict with `disable`, `mininterval` and `file`: `mininterval` is
    `TERMINAL_INTERVAL` on a terminal, `FILE_INTERVAL` otherwise.
    """
    file = sys.stderr if file is None else file
    live = _isatty(file) or in_notebook()
    disable = (not live) if progress is None else not progress
    return dict(disable=disable, file=file,
                mininterval=TERMINAL_INTERVAL if live else FILE_INTERVAL)


class TqdmMeter(diffrax.TqdmProgressMeter):
    """`diffrax.TqdmProgressMeter` with `bar_options`: refreshes limited by time.

    diffrax's own meter forces a redraw every `refresh_steps` solver steps; this one
    hands the progress to tqdm, which redraws when `mininterval` has passed.
    """

    show: bool | None = True

    def _init_bar(self):
        # diffrax calls `self._init_bar()` on the host when the solve starts.
        import tqdm

        return tqdm.tqdm(
            total=100, unit="%", **bar_options(self.show),
            bar_format="{percentage:.2f}%|{bar}| [{elapsed}<{remaining}, {rate_fmt}{postfix}]",
        )

    @staticmethod
    def _step_bar(bar, progress) -> None:
        # No bar.refresh(): tqdm redraws only once `mininterval` has passed.
        bar.update(round(100 * float(progress), 2) - bar.n)


def shows_bar(progress: bool | None, file=None) -> bool:
    """Whether a bar will be drawn: `progress=True`, or None when `file` (default
    `sys.stderr`) is a terminal."""
    return bool(progress) or (progress is None and _isatty(sys.stderr if file is None else file))


def progress_meter(progress: bool | None):
    """The diffrax progress meter of a solve.

    **Arguments:**

    - `progress`: True: a `TqdmMeter`; None: a `TqdmMeter` on a terminal, else none;
      False: none (`diffrax.NoProgressMeter`).

    **Returns:** a diffrax progress meter.
    """
    if not shows_bar(progress):
        # No bar drawn: no meter at all (a meter is a host callback, which keeps the
        # program out of the persistent compilation cache).
        return diffrax.NoProgressMeter()
    return TqdmMeter(show=progress)
