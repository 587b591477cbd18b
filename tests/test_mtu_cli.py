"""`tendax mtu fec`: npz contents, summary and figures."""

import json

import numpy as np

from tendax.cli import main


def test_fec_command_writes_outputs(tmp_path, capsys):
    out = tmp_path / "fec"
    # The tests' solver settings (rtol 1e-10) so the compiled solve is shared.
    rc = main(["mtu", "fec", "--tendon-model", "both", "--rtol", "1e-10", "--atol", "1e-12",
               "--out", str(out)])
    assert rc == 0
    data = np.load(out / "fec.npz")
    for label in ("linear", "multiscale", "multiscale_trained"):
        assert data[f"{label}/tendon_force"].shape == (1001,)
        assert data[f"{label}/state"].shape == (1001, 3)  # (l / l_opt, n_e, n_a)
        # l + x = l_o + x_o [M12, eq. 21] (round-off).
        np.testing.assert_allclose(data[f"{label}/fiber_length"]
                                   + data[f"{label}/tendon_length"], 0.0408 + 0.055,
                                   rtol=1e-14)
    summary = json.loads((out / "fec_summary.json").read_text())["runs"]
    # [M12] §4.1: the compliant multiscale tendon lets the muscle shorten more, so the
    # force rises later and the plateau is lower than with the stiffer linear tendon;
    # the trained tendon (stiffer, shorter toe) lies between. Differences are > 5 %,
    # far above the solver error.
    lin, ms, tr = (summary[k] for k in ("linear", "multiscale", "multiscale_trained"))
    assert ms["peak_force_N"] < 0.95 * lin["peak_force_N"]
    assert ms["time_to_half_peak_s"] > 1.05 * lin["time_to_half_peak_s"]
    assert ms["peak_force_N"] < tr["peak_force_N"] < lin["peak_force_N"]
    assert ms["elongation_at_peak_mm"] > tr["elongation_at_peak_mm"] > lin[
        "elongation_at_peak_mm"]
    for name in ("fec_tendons", "fec_training", "muscle_curves", "tendon_force"):
        assert (out / f"{name}.png").stat().st_size > 10_000, name
    assert "multiscale_trained" in capsys.readouterr().out


def test_fec_command_bad_time_is_an_error(tmp_path, capsys):
    assert main(["mtu", "fec", "--t1", "0", "--out", str(tmp_path)]) == 2
    assert "t1" in capsys.readouterr().err


def test_renamed_options_name_their_replacement(capsys):
    """The multiscale | linear choice is `--tendon-model` in every command; the old
    spellings fail at parse time (before any solve) naming it."""
    import pytest

    for argv, old in ((["mtu", "fec", "--tendon", "linear"], "--tendon"),
                      (["tendon", "grid", "--axis", "V_f=0.5", "--law", "linear"], "--law")):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        assert f"{old} is now --tendon-model" in capsys.readouterr().err
