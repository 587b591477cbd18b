"""The multiscale-tendon notebook runs top to bottom."""

from helpers import run_notebook


def test_notebook_02_runs():
    nb = run_notebook("02_multiscale_tendon.ipynb")
    # Every code cell executed (execution_count set) without an error output.
    cells = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count is not None for c in cells)
    assert not any(o.get("output_type") == "error" for c in cells for o in c.outputs)
