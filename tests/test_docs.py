"""The documentation site builds strictly: `mkdocs build --strict` (mkdocs.yml).

Strict mode turns every warning into an error: a link to a missing page or anchor, an
API reference to a name that does not exist, a docstring mkdocstrings cannot render,
a page missing from the navigation.
"""

import os
import subprocess
import sys

from helpers import ROOT


def test_mkdocs_build_strict(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    # The generated pages are there: the API reference and the CLI help.
    api = (tmp_path / "api" / "string" / "index.html").read_text()
    assert "steady_state" in api and "simulate" in api
    cli = (tmp_path / "cli" / "index.html").read_text()
    assert "tendax string sweep" in cli
