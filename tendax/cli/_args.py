"""Argument types of the `tendax` command line, checked while parsing (before jax loads)."""

from __future__ import annotations

import argparse
import os


def input_file(text: str) -> str:
    """An existing, readable file: a missing input is reported at once, with the
    option's name, not after jax has been imported and the models compiled."""
    if not os.path.exists(text):
        raise argparse.ArgumentTypeError(f"no such file: {text!r}")
    if os.path.isdir(text):
        raise argparse.ArgumentTypeError(f"{text!r} is a directory, not a file")
    if not os.access(text, os.R_OK):
        raise argparse.ArgumentTypeError(f"{text!r} is not readable")
    return text


def renamed_option(parser: argparse.ArgumentParser, old: str, new: str) -> None:
    """Make the old spelling `old` of option `new` an error that names `new` (hidden from
    `--help`), instead of argparse's bare "unrecognized arguments"."""

    class _Renamed(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            parser.error(f"{old} is now {new}: use {new} {values}")

    parser.add_argument(old, action=_Renamed, help=argparse.SUPPRESS)


def parse_range(text: str):
    """Parse `start:stop:step` (inclusive stop) or a comma list into frequencies (Hz).

    **Raises:** `ValueError` for a malformed range, a non-positive step or an item
    that is not a number.
    """
    import numpy as np

    def number(item: str) -> float:
        try:
            return float(item)
        except ValueError:
            raise ValueError(f"{item.strip()!r} is not a number") from None

    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise ValueError(f"range must be start:stop:step, got {text!r}.")
        start, stop, step = (number(p) for p in parts)
        if step <= 0 or stop < start:
            raise ValueError(f"range {text!r} needs step > 0 and stop >= start.")
        n = int(round((stop - start) / step)) + 1
        return start + step * np.arange(n)
    return np.array([number(p) for p in text.split(",") if p.strip()])


def frequencies(text: str):
    """argparse `type` of `--freqs`: `parse_range`, then every value finite and > 0.

    Raised as `argparse.ArgumentTypeError`, so argparse names the option:
    `argument --freqs: 'abc' is not a number (...)`.
    """
    import numpy as np

    try:
        freqs = parse_range(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"{err} (e.g. 0.25:3:0.25 or 1.5,1.75)") from None
    if freqs.size == 0 or not np.all(np.isfinite(freqs) & (freqs > 0)):
        raise argparse.ArgumentTypeError(f"frequencies must be finite and > 0 Hz, got {text!r}")
    return freqs


TOLERANCE_HELP = {
    "rtol": "relative tolerance of the adaptive step-size (PID) controller: the local "
            "error per step is kept below atol + rtol |y|",
    "atol": "absolute tolerance of the step-size controller, in the state's SI units "
            "(m, m/s)",
}
