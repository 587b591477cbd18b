"""Shared test helpers: finite differences, notebook execution, tolerances."""

from __future__ import annotations

import pathlib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]


def central_difference(fn, x: float, rel_step: float = 1e-5, abs_step: float = 0.0):
    """Central finite difference of a scalar function of one scalar."""
    h = max(abs(x) * rel_step, abs_step) or rel_step
    return (fn(x + h) - fn(x - h)) / (2 * h)


def assert_close_rel(actual, expected, rtol: float, what: str = ""):
    """Assert `|actual - expected| <= rtol * max(|expected|)` with a readable message."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    scale = np.max(np.abs(expected))
    err = np.max(np.abs(actual - expected)) / scale
    assert err <= rtol, f"{what}: relative error {err:.3e} > {rtol:.1e}"


def run_notebook(name: str, timeout: int = 600):
    """Execute `notebooks/<name>` top to bottom with nbclient; fail on any error."""
    import nbclient
    import nbformat

    path = ROOT / "notebooks" / name
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}
    )
    client.execute()
    return nb
