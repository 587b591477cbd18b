"""Execute notebooks top to bottom and store their outputs in place.

    python notebooks/store_outputs.py                      # every notebook here
    python notebooks/store_outputs.py notebooks/06_gradients.ipynb

The notebooks are committed with their outputs, so that they read on a code host without
running; `tests/test_notebooks.py` executes each one and checks that the stored outputs
are fresh (same cells, same kinds of output). Run this after editing a notebook. Needs the
`notebooks` extra (`pip install -e ".[notebooks]"`).
"""

from __future__ import annotations

import os
import pathlib
import sys

import nbclient
import nbformat

HERE = pathlib.Path(__file__).resolve().parent


def store_outputs(path: pathlib.Path, timeout: int = 1200) -> None:
    """Execute `path` with the repository root as working directory; write it back."""
    # The kernel inherits the environment; MPLBACKEND=Agg (as CI sets) would hide the figures.
    os.environ.pop("MPLBACKEND", None)
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3",
                                     resources={"metadata": {"path": str(HERE.parent)}})
    client.execute()
    nbformat.write(nb, path)


if __name__ == "__main__":
    paths = [pathlib.Path(p) for p in sys.argv[1:]] or sorted(HERE.glob("*.ipynb"))
    for p in paths:
        print(f"executing {p} ...", flush=True)
        store_outputs(p)
