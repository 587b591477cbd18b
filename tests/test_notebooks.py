"""Every notebook runs top to bottom, and its stored outputs are fresh.

The notebooks are committed with their outputs (regenerate with
`python notebooks/store_outputs.py`). Executing a notebook here must give the same cells
with the same kinds of output as the stored file: same code, every code cell executed in
order with its outputs stored, the same output types (text streams, images, ...) per cell.
Numbers in the text may differ by round-off and timings, so text is not compared.
"""

import pytest
from helpers import ROOT, run_notebook

NOTEBOOKS = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))
NOT_YET_STORED: set[str] = set()  # names stored without outputs (freshness not checked)


def _shape(nb):
    """Per code cell: its source and the kinds of its outputs.

    stderr is left out (XLA's "slow compile" notes and JAX warnings come and go with
    the machine's load), and a run of outputs of one kind counts once (a kernel may
    split one print into several stream messages)."""
    out = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        kinds = []
        for o in cell.outputs:
            if o.output_type == "stream":
                kind = ("stream", o.name)
            elif o.output_type in ("display_data", "execute_result"):
                kind = (o.output_type, tuple(sorted(o.data)))
            else:
                kind = (o.output_type,)
            if kind != ("stream", "stderr") and (not kinds or kinds[-1] != kind):
                kinds.append(kind)
        out.append((cell.source, kinds))
    return out


def _stored():
    import nbformat

    return {name: nbformat.read(ROOT / "notebooks" / name, as_version=4) for name in NOTEBOOKS}


@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs_and_outputs_are_fresh(name, monkeypatch):
    # The kernel inherits the environment: with conftest's (or CI's) MPLBACKEND=Agg it
    # would not use the inline backend and would show no figures (store_outputs.py unsets it).
    monkeypatch.delenv("MPLBACKEND", raising=False)
    stored = _stored()[name]
    executed = run_notebook(name)
    cells = [c for c in executed.cells if c.cell_type == "code"]
    errors = [o for c in cells for o in c.outputs if o.output_type == "error"]
    assert not errors, errors
    # tqdm falls back to text (and warns) when ipywidgets is missing: the notebooks extra.
    stderr = "".join(o.text for c in cells for o in c.outputs
                     if o.output_type == "stream" and o.name == "stderr")
    assert "IProgress not found" not in stderr
    if name in NOT_YET_STORED:
        return
    counts = [c.execution_count for c in stored.cells if c.cell_type == "code"]
    assert counts == list(range(1, len(counts) + 1)), (
        f"{name}: stored without (ordered) outputs; run python notebooks/store_outputs.py")
    assert _shape(stored) == _shape(executed), (
        f"{name}: stored outputs are stale; run python notebooks/store_outputs.py {name}")
