"""Every Python example of docs/*.md runs as written, from a fresh directory.

The ```python blocks of each page run in order in one fresh interpreter, with an empty
temporary directory as working directory (as a reader copying them would), so a block
that needs a file tendax does not ship, a name defined only elsewhere, or a script
guard it lacks (dask) fails here. A block preceded by `<!-- not run: <reason> -->`
(e.g. one that needs a Slurm cluster) is left out; the reason is required.
"""

import pytest
from helpers import ROOT, python_blocks, run_python_blocks

DOCS = ROOT / "docs"
PAGES = sorted(p.name for p in DOCS.glob("*.md") if python_blocks(p.read_text("utf-8")))


def test_pages_with_examples_are_found():
    assert {"getting-started.md", "grid.md", "mtu.md", "string.md"} <= set(PAGES)


def test_a_block_left_out_says_why():
    text = "<!-- not run: needs a cluster -->\n```python\nx = 1\n```\n\n```python\ny = 2\n```\n"
    assert [code for _, code in python_blocks(text, runnable_only=True)] == ["y = 2\n"]
    bare = "<!-- not run: -->\n```python\nx = 1\n```\n"
    assert len(python_blocks(bare, runnable_only=True)) == 1  # no reason: it runs


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES)
def test_page_examples_run(page, tmp_path):
    blocks = python_blocks((DOCS / page).read_text("utf-8"), runnable_only=True)
    code, stderr = run_python_blocks(blocks, f"docs/{page}", tmp_path)
    assert code == 0, (
        f"docs/{page} examples failed (exit {code}); the last block named below is the one "
        f"that failed:\n{stderr[-4000:]}"
    )
