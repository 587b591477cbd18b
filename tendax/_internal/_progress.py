"""Progress bars that stay small in a log file: one policy for tqdm and diffrax bars.

On a terminal a bar redraws itself in place (`\\r`), so frequent refreshes cost
nothing; written to a file every refresh is kept (measured: 135 KB of `\\r` updates
from one 40 s `tendax string sweep` redirected to a file, diffrax's bar refreshing
every 20 solver steps). So a bar refreshes at most every `TERMINAL_INTERVAL` s on a
terminal and every `FILE_INTERVAL` s elsewhere, and `progress=None` follows tqdm's
`disable=None`: no bar at all unless the output is a terminal.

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


def bar_options(progress: bool | None = True, file=None) -> dict:
    """Keyword arguments for `tqdm.tqdm` that follow the module's policy.

    **Arguments:**

    - `progress`: True: show the bar; False: hide it; None: tqdm's `disable=None`,
      show it only when `file` is a terminal.
    - `file`: where the bar writes (None: `sys.stderr`, tqdm's default).

    **Returns:** a dict with `disable`, `mininterval` and `file`: `mininterval` is
    `TERMINAL_INTERVAL` on a terminal, `FILE_INTERVAL` otherwise.
    """
    file = sys.stderr if file is None else file
    tty = _isatty(file)
    disable = None if progress is None else not progress
    return dict(disable=disable, file=file,
                mininterval=TERMINAL_INTERVAL if tty else FILE_INTERVAL)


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
