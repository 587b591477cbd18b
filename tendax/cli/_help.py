"""The `--help` of every `tendax` command: defaults shown, descriptions kept as written."""

from __future__ import annotations

import argparse


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults in `--help`, except the empty ones (None, a flag's False)."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


class RawHelpFormatter(argparse.RawDescriptionHelpFormatter, HelpFormatter):
    """`HelpFormatter` that keeps the line breaks of the description."""


class Parser(argparse.ArgumentParser):
    """`argparse.ArgumentParser` with `HelpFormatter` unless told otherwise.

    Subparsers are made by their parent's class, so every `tendax` subcommand gets
    `HelpFormatter` (an `ArgumentDefaultsHelpFormatter`) without asking for it.
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
