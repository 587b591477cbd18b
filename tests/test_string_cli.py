"""The `tendax string sweep` job: npz contents and figures."""

import numpy as np
import pytest

from tendax.cli import main
from tendax.cli._args import parse_range
from tendax.string import load_sweep


def test_parse_range():
    np.testing.assert_allclose(parse_range("0.25:3.0:0.25"), 0.25 * np.arange(1, 13), rtol=1e-14)
    np.testing.assert_allclose(parse_range("1,2.5"), [1.0, 2.5])
    for bad in ("1:2", "3:1:0.5", "1:2:0"):
        with pytest.raises(ValueError):
            parse_range(bad)


def test_sweep_command_writes_npz_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["string", "sweep", "--freqs", "1.5:2.0:0.25", "--periods", "4", "--transient",
               "1", "--samples", "16", "--out", str(out)])
    assert rc == 0
    data = load_sweep(out / "sweep.npz")
    # requested grid plus the 0.125 Hz-resolution extras of [P14] Fig. 5
    np.testing.assert_allclose(data["freqs"], [1.5, 1.625, 1.75, 1.875, 2.0], rtol=1e-12)
    F = data["freqs"].size
    assert data["X1"].shape == (F, 5 * 16 + 1) and data["poincare"].shape == (F, 4, 4)
    np.testing.assert_allclose(data["poincare"][:, :, 1], data["X2"][:, 16::16][:, :4])
    np.testing.assert_allclose(data["poincare_ts"] * data["freqs"][:, None],
                               np.arange(1, 5)[None, :] * np.ones((F, 1)), rtol=1e-12)
    assert float(data["low_freq"]) == 0.125 and data["low_X2"].ndim == 1
    np.testing.assert_allclose(data["z0"], 0.01 * np.cos(2 * np.pi * data["freqs"][:, None]
                                                         * data["ts"]), atol=1e-15)
    for name in ("fig02_f0125", "fig03_X1_time_frequency", "fig04_X2_time_frequency",
                 "fig05_X2_beating", "fig06_quadrature_f175", "fig07_phase_X1",
                 "fig08_phase_X2", "fig09_poincare_X1", "fig10_poincare_X2"):
        assert (out / f"{name}.png").stat().st_size > 10_000, name


def test_sweep_command_bad_range_is_an_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:  # argparse: the option is named
        main(["string", "sweep", "--freqs", "2:1:0.5", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "argument --freqs" in err and "stop >= start" in err
