"""mkdocs hooks: pages generated from the code itself, so that they cannot drift from it.

- `docs/cli.md` holds the marker `<!-- tendax-cli-help -->`; it is replaced with the
  `--help` text of every `tendax` command (from `tendax.cli._main.build_parser`).
- An API page line `::: tendax.<sub>` gets the list of that namespace's public names:
  they are re-exports (`from ._solve import simulate as simulate`), which mkdocstrings
  renders only when asked for by name.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
import pathlib
import re
import sys

# Document the tendax of this checkout (the one next to mkdocs.yml), installed or not.
ROOT = pathlib.Path(__file__).resolve().parent

MARKER = "<!-- tendax-cli-help -->"


def _commands(parser: argparse.ArgumentParser, prog: str):
    """Yield `(prog, parser)` for `parser` and every subcommand below it, depth first."""
    yield prog, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, f"{prog} {name}")


def _import_checkout():
    if str(ROOT) not in sys.path:  # at call time: plugins may have reset sys.path
        sys.path.insert(0, str(ROOT))


def api_members(match: re.Match) -> str:
    """`::: tendax.<sub>` with an explicit `members:` list of its public names."""
    _import_checkout()
    module = importlib.import_module(match[1])
    names = [
        n for n, v in vars(module).items() if not n.startswith("_") and not inspect.ismodule(v)
    ]
    return f"::: {match[1]}\n    options:\n      members: [{', '.join(names)}]\n"


def cli_reference() -> str:
    """Markdown: one section per command with its help text."""
    _import_checkout()
    from tendax.cli._main import build_parser

    os.environ["COLUMNS"] = "100"  # argparse wraps at the terminal width: fix it
    parts = []
    for prog, parser in _commands(build_parser(), "tendax"):
        level = "#" * min(2 + prog.count(" "), 4)
        parts.append(f"{level} `{prog}`\n\n```text\n{parser.format_help().rstrip()}\n```\n")
    return "\n".join(parts)


def on_page_markdown(markdown, page, config, files):
    if MARKER in markdown:
        markdown = markdown.replace(MARKER, cli_reference())
    if page.file.src_uri.startswith("api/"):
        markdown = re.sub(r"^::: (tendax\.\w+)\s*$", api_members, markdown, flags=re.M)
    return markdown
