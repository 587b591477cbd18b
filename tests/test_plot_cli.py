"""`tendax.plot` leaves the matplotlib backend alone and returns its figures; the command
line alone selects Agg."""

import os
import subprocess
import sys

from helpers import ROOT

# A fresh interpreter with a non-default backend: the plot functions must keep it.
CODE = """
import types
import matplotlib
import numpy as np
import tendax.plot as tp
f = np.array([1.0, 2.0])
rows = dict(freqs=f, exponents=np.zeros((2, 4)), spread=np.zeros((2, 4)),
            rho=np.array([0.1, 0.2]), locked_period=np.array([0, 2]))
params = types.SimpleNamespace(beta=1.0, omega_n2=4.0)
fig = tp.plot_lyapunov_sweep(rows, params)
print(type(fig).__name__, matplotlib.get_backend().lower())
from tendax.cli._figures import use_file_backend
use_file_backend()
print(matplotlib.get_backend().lower())
"""


def test_plot_keeps_backend_and_returns_figure():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True,
                         cwd=ROOT, timeout=120, env={**os.environ, "MPLBACKEND": "svg"})
    assert out.returncode == 0, out.stderr
    lines = out.stdout.split("\n")
    assert lines[0] == "Figure svg" and lines[1] == "agg"


def test_plot_saves_when_given_a_path(tmp_path):
    import numpy as np

    import tendax.plot as tp

    data = dict(low_freq=np.asarray(0.125), low_ts=np.linspace(0, 8, 50),
                low_z0=np.zeros(50), low_X1=np.zeros(50), low_X2=np.zeros(50),
                params_L=np.asarray(0.1))
    fig = tp.plot_low_frequency(data, tmp_path / "low.png")
    assert fig.axes and (tmp_path / "low.png").stat().st_size > 1000
    import matplotlib.pyplot as plt

    plt.close(fig)
