"""`import tendax` switches JAX to float64 for the process, whichever is imported first,
without importing jax itself (the command line stays light)."""

import subprocess
import sys

import pytest


@pytest.mark.parametrize("code", [
    "import jax.numpy as jnp\nimport tendax\n",        # jax first: switched on import
    "import tendax\nimport jax.numpy as jnp\n",        # tendax first: jax starts in x64
])
def test_import_tendax_gives_float64(code):
    check = code + "import sys\nprint(jnp.ones(3).dtype, jnp.asarray(1.0).dtype)\n"
    out = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["float64", "float64"]


def test_import_tendax_does_not_import_jax():
    out = subprocess.run([sys.executable, "-c", "import sys, tendax\nprint('jax' in sys.modules)"],
                         capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "False", out.stderr
