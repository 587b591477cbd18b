"""The documentation site builds strictly: `mkdocs build --strict` (mkdocs.yml).

Strict mode turns every warning into an error: a link to a missing page or anchor, an
API reference to a name that does not exist, a docstring mkdocstrings cannot render,
a page missing from the navigation. The built HTML is then read back (one build per
module): the equations reach MathJax as TeX, every `<img>` points at a file of the
site, the notebooks are pages, and the API pages open with their entry points.
"""

import html
import json
import os
import re
import shutil
import subprocess
import sys
import urllib.parse

import pytest
from helpers import ROOT

pytest.importorskip("mkdocs", reason="the docs extra is not installed (pip install -e '.[docs]')")

MATH = re.compile(r'<(span|div) class="arithmatex">(.*?)</\1>', re.S)
IMG = re.compile(r'<img\b[^>]*\bsrc="([^"]+)"')


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    return out


def page(site, name: str) -> str:
    return (site / name / "index.html").read_text("utf-8")


def test_mkdocs_build_strict(site):
    # The generated pages are there: the API reference and the CLI help.
    api = page(site, "api/string")
    assert "steady_state" in api and "simulate" in api
    assert "tendax string sweep" in page(site, "cli")


@pytest.mark.parametrize("name, at_least", [("string", 40), ("tendon", 15), ("muscle", 15),
                                            ("mtu", 5), ("calibration", 3)])
def test_equations_reach_mathjax_as_tex(site, name, at_least):
    text = page(site, name)
    equations = [html.unescape(body) for _, body in MATH.findall(text)]
    assert len(equations) >= at_least, f"{name}: {len(equations)} typeset equations"
    # arithmatex (generic) hands MathJax delimited TeX: \( \) inline, \[ \] display
    for eq in equations:
        assert (eq.startswith("\\(") and eq.endswith("\\)")) or (
            eq.startswith("\\[") and eq.endswith("\\]")), eq[:80]
    assert any("\\frac" in eq or "\\dot" in eq or "\\ddot" in eq for eq in equations)
    assert "javascripts/mathjax.js" in text and "mathjax@3" in text
    assert "$$" not in text  # no display equation left untypeset


def test_mathjax_accepts_every_equation(site, tmp_path):
    """MathJax 3's own TeX parser (npm mathjax-full, run by node: no browser) typesets
    every equation of the site without an error (an unescaped `&` in `\\text{}`, an
    unknown macro, unbalanced braces)."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed: MathJax cannot be run headless")
    found = subprocess.run([node, "-e", "require.resolve('mathjax-full/js/mathjax.js')"],
                           cwd=ROOT, capture_output=True)
    if found.returncode != 0:
        pytest.skip("npm package mathjax-full@3 not found by node (npm install "
                    "mathjax-full@3, or set NODE_PATH)")
    items = []
    for p in sorted(site.rglob("index.html")):
        for _, body in MATH.findall(p.read_text("utf-8")):
            tex = html.unescape(body).strip()
            items.append([str(p.relative_to(site)), tex[2:-2], tex.startswith("\\[")])
    assert len(items) > 100
    proc = subprocess.run([node, str(ROOT / "docs" / "check_math.js")], input=json.dumps(items),
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]


def test_lists_hold_together(site):
    """No paragraph of the site holds a Markdown list item as text: in Python-Markdown a
    list item's later paragraphs (after an equation, say) need 4 spaces of indent, and a
    blank line before the next item; otherwise the rest of the list renders as prose."""
    for p in sorted(site.rglob("index.html")):
        text = p.read_text("utf-8")
        article = text[text.find("<article"):text.find("</article>")]
        for para in re.findall(r"<p>(.*?)</p>", article, re.S):
            assert not re.search(r"\n\s*([-*]|\d+\.) \S", para), (
                f"{p.relative_to(site)}: a list item rendered as text: {para[:160]!r}")


def test_images_resolve(site):
    """Every `<img>` of every page points at a file that the build wrote."""
    pages = sorted(site.rglob("index.html"))
    seen = 0
    for p in pages:
        for src in IMG.findall(p.read_text("utf-8")):
            if src.startswith(("http:", "https:", "data:")):
                continue
            target = (p.parent / urllib.parse.unquote(src)).resolve()
            assert target.is_file(), f"{p.relative_to(site)}: <img src={src!r}> is missing"
            seen += 1
    gallery = page(site, "gallery")
    assert gallery.count("<figcaption") >= 9
    assert seen >= 20, seen  # the figures of the pages and the notebooks' outputs


def test_notebooks_are_pages_with_their_outputs(site):
    notebooks = sorted((ROOT / "notebooks").glob("*.ipynb"))
    assert notebooks
    for nb in notebooks:
        text = page(site, f"notebooks/{nb.stem}")
        assert f"notebooks/{nb.name}" in text
        assert "<img" in text, f"{nb.name}: no stored figure on its page"


def test_api_pages_open_with_entry_points(site):
    text = page(site, "api/string")
    ids = re.findall(r'<h[23] id="([^"]+)"', text)
    assert ids.index("tendax.string.sweep") < ids.index("tendax.string.StringParams")
    assert ids.index("tendax.string.simulate") < ids.index("tendax.string.FORCINGS")
    cal = re.findall(r'<h[23] id="([^"]+)"', page(site, "api/calibrate"))
    assert cal.index("tendax.calibrate.fit_tendon") < cal.index("tendax.calibrate.UNITS")
