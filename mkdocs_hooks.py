"""mkdocs hooks: pages generated from the code itself, so that they cannot drift from it.

- `docs/cli.md` holds the marker `<!-- tendax-cli-help -->`; it is replaced with the
  `--help` text of every `tendax` command (from `tendax.cli._main.build_parser`).
- An API page line `::: tendax.<sub>` becomes one block per public name of that
  namespace, entry points first (`ENTRY_POINTS`), then functions, classes, constants:
  they are re-exports (`from ._solve import simulate as simulate`), which mkdocstrings
  renders only when asked for by name, and in an order it cannot be told.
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


# The entry points of each namespace, in the order a reader needs them: they open its API
# page. Then come its other functions (in the order of its __init__), its classes
# (parameters, results, warnings), and last its constants. A name that is gone is skipped.
ENTRY_POINTS = {
    "tendax.string": ["sweep", "simulate", "steady_state", "lyapunov_sweep", "save_sweep",
                      "load_sweep", "solve"],
    "tendax.tendon": ["stress_strain", "force", "stiffness", "linear_stiffness",
                      "force_stiffness", "force_table", "load_cycle", "hysteresis",
                      "damage_curve", "damage_cycle", "rupture_strain", "rupture_force",
                      "trained_tendon"],
    "tendax.muscle": ["muscle_force", "contractile_force", "force_length", "force_velocity",
                      "passive_force", "damper_force", "activation", "activation_rate",
                      "tetanus", "twitch"],
    "tendax.mtu": ["simulate_contraction", "fixed_end_contraction", "from_osim",
                   "solve_contraction", "solve", "trained_tendon"],
    "tendax.dynamics": ["lyapunov_spectrum", "poincare_section", "section_times",
                        "rotation_number", "locked_period", "frequency_ratio"],
    "tendax.calibrate": ["fit", "fit_tendon", "fit_string", "fit_mtu", "multistart",
                         "fit_batch", "covariance", "profile", "sample_posterior",
                         "fit_verdict", "load_curve", "save_curve"],
    "tendax.grid": ["run_grid", "sweep_grid", "open", "string_model", "tendon_model",
                    "mtu_model", "rupture_model", "lyapunov_model"],
    "tendax.solvers": ["integrate", "make_solver", "get_preset"],
}


def ordered_members(module) -> list[tuple[str, list[str]]]:
    """`(group title, names)` of the public names of `module`: entry points, other
    functions, classes, constants."""
    names = [n for n, v in vars(module).items()
             if not n.startswith("_") and not inspect.ismodule(v)]
    entry = [n for n in ENTRY_POINTS.get(module.__name__, ()) if n in names]
    rest = [n for n in names if n not in entry]
    value = vars(module).__getitem__
    functions = [n for n in rest if callable(value(n)) and not inspect.isclass(value(n))]
    classes = [n for n in rest if inspect.isclass(value(n))]
    constants = [n for n in rest if n not in functions and n not in classes]
    groups = [("Entry points", entry), ("Functions", functions), ("Classes", classes),
              ("Constants", constants)]
    if not entry:  # e.g. tendax.plot: every name is a function
        groups[1] = ("Functions", functions)
    return [(title, group) for title, group in groups if group]


def api_members(match: re.Match) -> str:
    """`::: tendax.<sub>`: its docstring, then one block per public name, entry points
    first (`ENTRY_POINTS`), grouped under headings."""
    _import_checkout()
    module = importlib.import_module(match[1])
    parts = [f"::: {match[1]}\n    options:\n      members: false\n"]
    for title, group in ordered_members(module):
        parts.append(f"## {title}\n")
        parts += [f"::: {match[1]}.{name}\n    options:\n      show_root_heading: true\n"
                  f"      show_root_full_path: false\n      heading_level: 3\n"
                  for name in group]
    return "\n".join(parts)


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
