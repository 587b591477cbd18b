"""mkdocs hooks: pages generated from the code itself, so that they cannot drift from it.

- `docs/cli.md` holds the marker `<!-- tendax-cli-help -->`; it is replaced with the
  `--help` text of every `tendax` command (from `tendax.cli._main.build_parser`).
- An API page line `::: tendax.<sub>` gets the list of that namespace's public names:
  they are re-exports (`from ._solve import simulate as simulate`), which mkdocstrings
  renders only when asked for by name.
- Every `notebooks/*.ipynb` becomes a page `notebooks/<name>.md` with its stored outputs
  (text, and its PNG figures as files beside it); the build does not run them
  (`notebooks/store_outputs.py` refreshes the outputs). Only `nbformat` is needed.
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


NOTEBOOKS = ROOT / "notebooks"
_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def _output_text(text: str) -> str:
    """A stream as a terminal shows it: colour codes dropped, a line overwritten by `\\r`
    (a progress bar) shown as its last state."""
    lines = [line.rsplit("\r", 1)[-1] for line in _ANSI.sub("", text).split("\n")]
    return "\n".join(lines).rstrip("\n")


def notebook_markdown(path: pathlib.Path) -> tuple[str, dict[str, bytes]]:
    """Markdown of the notebook at `path` with its stored outputs, and its PNG outputs
    (`name -> bytes`, to be written beside the page as `<stem>/<name>`)."""
    import base64

    import nbformat

    nb = nbformat.read(path, as_version=4)
    rel = path.relative_to(ROOT).as_posix()
    parts = [f'!!! note "Notebook `{rel}`"\n    Rendered with the outputs stored in the '
             "notebook; the docs build does not run it. Open it in Jupyter to run it "
             '(`pip install -e ".[notebooks]"`).\n']
    images = {}
    for k, cell in enumerate(nb.cells):
        if cell.cell_type == "markdown":
            # links written for GitHub (notebooks/ -> ../docs/page.md) to the site's pages
            parts.append(re.sub(r"\]\(\.\./docs/", "](../", cell.source) + "\n")
        elif cell.cell_type == "code" and cell.source.strip():
            parts.append(f"```python\n{cell.source.rstrip()}\n```\n")
            for j, out in enumerate(cell.get("outputs", [])):
                data = out.get("data", {})
                if out.output_type == "stream":
                    text = _output_text(out.text)
                elif "image/png" in data:
                    name = f"cell{k:02d}_{j}.png"
                    images[name] = base64.b64decode(data["image/png"])
                    parts.append(f"![output of cell {k}]({path.stem}/{name})\n")
                    continue
                elif out.output_type == "error":
                    text = _output_text("\n".join(out.traceback))
                else:
                    text = _output_text(str(data.get("text/plain", "")))
                if text.strip():
                    parts.append(f'```text title="output"\n{text}\n```\n')
    return "\n".join(parts), images


def on_files(files, config):
    """Add a page (and its figures) for every notebook."""
    from mkdocs.structure.files import File

    for path in sorted(NOTEBOOKS.glob("*.ipynb")):
        markdown, images = notebook_markdown(path)
        files.append(File.generated(config, f"notebooks/{path.stem}.md", content=markdown))
        for name, png in images.items():
            files.append(File.generated(config, f"notebooks/{path.stem}/{name}", content=png))
    return files


def on_page_markdown(markdown, page, config, files):
    if MARKER in markdown:
        markdown = markdown.replace(MARKER, cli_reference())
    if page.file.src_uri.startswith("api/"):
        markdown = re.sub(r"^::: (tendax\.\w+)\s*$", api_members, markdown, flags=re.M)
    return markdown
