"""The README's Python examples run as written, from a fresh directory.

Every ```python block of README.md is run in order in one fresh interpreter (one import
of tendax, one set of compiles), with a temporary directory as working directory, so an
example that needs a file the repository does not ship, or a name only the test suite
defines, fails here. ```bash blocks are not run.
"""

import pytest
from helpers import ROOT, python_blocks, run_python_blocks

README = ROOT / "README.md"


def test_readme_keeps_the_commands():
    text = README.read_text(encoding="utf-8")
    assert "pip install -e . && tendax string sweep" in text
    assert 'pip install -e ".[test]" && python -m pytest -n 2 tests' in text


@pytest.mark.slow
def test_readme_python_blocks_run(tmp_path):
    blocks = python_blocks(README.read_text(encoding="utf-8"))
    assert len(blocks) >= 3, "README.md lost its examples"  # one per model; more in docs/
    code, stderr = run_python_blocks(blocks, "README.md", tmp_path)
    assert code == 0, (
        f"README.md examples failed (exit {code}); the last block named below is the one "
        f"that failed:\n{stderr[-4000:]}"
    )
