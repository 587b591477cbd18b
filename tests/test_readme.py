"""The README's Python examples run as written, from a fresh directory.

Every ```python block of README.md is run in order in one fresh interpreter (one import
of tendax, one set of compiles), with a temporary directory as working directory, so an
example that needs a file the repository does not ship, or a name only the test suite
defines, fails here. ```bash blocks are not run.
"""

import os
import re
import subprocess
import sys

import pytest
from helpers import ROOT

README = ROOT / "README.md"
FENCE = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.M | re.S)


def python_blocks(text: str) -> list[tuple[int, str]]:
    """`(line, code)` of every ```python block of `text`, in order (line: 1-based)."""
    return [(text.count("\n", 0, m.start()) + 2, m[1]) for m in FENCE.finditer(text)]


def test_readme_keeps_the_commands():
    text = README.read_text(encoding="utf-8")
    assert "pip install -e . && tendax string sweep" in text
    assert 'pip install -e ".[test]" && python -m pytest -n 2 tests' in text


@pytest.mark.slow
def test_readme_python_blocks_run(tmp_path):
    blocks = python_blocks(README.read_text(encoding="utf-8"))
    assert len(blocks) >= 5, "README.md lost its examples"
    parts = ["import sys"]
    for k, (line, code) in enumerate(blocks, 1):
        parts.append(f"print('README.md block {k} (line {line})', file=sys.stderr, flush=True)")
        parts.append(code)
    script = tmp_path / "readme_blocks.py"
    script.write_text("\n".join(parts), encoding="utf-8")
    work = tmp_path / "work"
    work.mkdir()
    proc = subprocess.run(
        [sys.executable, str(script)], cwd=work, capture_output=True, text=True, timeout=900,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert proc.returncode == 0, (
        f"README.md examples failed (exit {proc.returncode}); the last block named below "
        f"is the one that failed:\n{proc.stderr[-4000:]}"
    )
