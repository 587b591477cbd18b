"""The `--help` of every `tendax` command: defaults shown, descriptions kept as written."""

from __future__ import annotations

import argparse
import difflib
import re
import sys


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults in `--help`, except the empty ones (None, a flag's False)."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


class RawHelpFormatter(argparse.RawDescriptionHelpFormatter, HelpFormatter):
    """`HelpFormatter` that keeps the line breaks of the description."""


class Parser(argparse.ArgumentParser):
    """`argparse.ArgumentParser` with `HelpFormatter`, no abbreviated options, and a
    "did you mean" for a mistyped option or choice.

    Subparsers are made by their parent's class, so every `tendax` subcommand gets
    the same without asking for it. Abbreviations are off: `--freq 1` must not pass
    silently as `--freqs 1` (nor break when a later option shares the prefix).
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def parse_args(self, args=None, namespace=None):
        # Unknown options are reported by the subcommand that was chosen, so that the
        # "did you mean" draws on that command's options.
        namespace, extras = self.parse_known_args(args, namespace)
        if extras:
            self._chosen(namespace).error(f"unrecognized arguments: {' '.join(extras)}")
        return namespace

    def _chosen(self, namespace) -> argparse.ArgumentParser:
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                sub = action.choices.get(getattr(namespace, action.dest, None))
                if sub is not None:
                    return sub._chosen(namespace) if isinstance(sub, Parser) else sub
        return self

    def error(self, message: str):
        hint = self._suggestion(message)
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}{hint}\n")

    def _suggestion(self, message: str) -> str:
        m = re.search(r"unrecognized arguments: (.*)", message)
        if m:
            options = [s for a in self._actions for s in a.option_strings]
            hints = []
            for word in m[1].split():
                if word.startswith("-"):
                    close = difflib.get_close_matches(word.split("=")[0], options, n=1)
                    if close:
                        hints.append(f"{word.split('=')[0]} -> {close[0]}")
            return f" (did you mean: {', '.join(hints)}?)" if hints else ""
        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if m:
            choices = re.findall(r"'([^']*)'", m[2])
            close = difflib.get_close_matches(m[1], choices, n=1)
            return f" (did you mean {close[0]!r}?)" if close else ""
        return ""
