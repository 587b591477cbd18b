"""`tendax` starts without the models: parsing and `--help` import no jax; `import tendax`
is lazy and still enables float64 on every route to the models."""

import subprocess
import sys

from helpers import ROOT


def _python(code: str, *args: str) -> subprocess.CompletedProcess:
    """Run `code` in a fresh interpreter (nothing imported yet) from the repository root."""
    return subprocess.run([sys.executable, *args, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, check=True, timeout=120)


def test_build_parser_imports_no_jax():
    out = _python("import sys; from tendax.cli import build_parser; build_parser(); "
                  "print('jax' in sys.modules, 'matplotlib' in sys.modules)")
    assert out.stdout.split() == ["False", "False"]


def test_help_imports_no_jax():
    for argv in (["--help"], ["string", "sweep", "--help"], ["tendon", "curves", "--help"]):
        code = (f"import sys\nfrom tendax.cli import main\ntry:\n    main({argv!r})\n"
                "except SystemExit as e:\n    assert e.code == 0, e.code\n"
                "print('jax' in sys.modules)")
        out = _python(code).stdout
        assert "usage: tendax" in out and out.split()[-1] == "False", (argv, out)


def test_console_entry_point_help():
    out = subprocess.run([sys.executable, "-m", "tendax", "--help"], capture_output=True,
                         text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0 and "string" in out.stdout and "tendon" in out.stdout


def test_import_tendax_is_lazy_and_float64():
    out = _python(
        "import sys\nimport tendax\n"
        "print('jax' in sys.modules, 'matplotlib' in sys.modules)\n"
        # A subpackage imported directly never goes through tendax.__getattr__.
        "from tendax.string import StringParams\nimport jax.numpy as jnp\n"
        "print(jnp.zeros(1).dtype)\n"
        "from tendax import GridResult, sweep_grid\n"
        "print(tendax.StringParams is StringParams, callable(tendax.string.simulate),\n"
        "      sweep_grid is tendax.grid.sweep_grid, GridResult is tendax.GridResult,\n"
        "      isinstance(tendax.__version__, str), 'matplotlib' in sys.modules)\n"
    ).stdout.split("\n")
    assert out[0].split() == ["False", "False"]
    assert out[1] == "float64"
    assert out[2].split() == ["True"] * 5 + ["False"]


def test_unknown_attribute_raises():
    out = _python("import tendax\ntry:\n    tendax.no_such_name\nexcept AttributeError as e:\n"
                  "    print(e)")
    assert "no_such_name" in out.stdout
