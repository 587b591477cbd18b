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
