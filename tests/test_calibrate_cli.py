"""`tendax calibrate` on a curve file."""

import json

import numpy as np

import tendax
from tendax.calibrate import save_curve
from tendax.cli import main


def test_cli_tendon_fit_writes_params_and_figures(tmp_path, capsys):
    true = tendax.TendonParams.cat_soleus()
    eps = np.linspace(0.002, 0.06, 30)
    clean = np.asarray(tendax.tendon.stress_strain(true, eps).sigma_t)
    sigma = 0.01 * np.sqrt(np.mean(clean**2))
    stress = clean + sigma * np.random.default_rng(7).normal(size=eps.size)
    path = tmp_path / "tendon.csv"
    save_curve(path, {"strain": eps * 100, "stress": stress / 1e6},
               units={"strain": "%", "stress": "MPa"})
    out = tmp_path / "out"
    rc = main(["calibrate", "tendon", "--data", str(path), "--free", "r_a,r_f,E_hat",
               "--noise", str(sigma), "--out", str(out), "--no-progress"])
    assert rc == 0
    report = json.loads((out / "params.json").read_text())
    assert report["converged"] and report["free"] == ["r_a", "r_f", "E_hat"]
    assert report["fit_ok"] and report["verdict"]["noise_known"]
    assert np.isclose(report["verdict"]["chi2"], 2 * report["loss"], rtol=1e-9)
    values = np.array(report["values"])
    stderr = np.array(report["uncertainty"]["stderr"])
    truth = np.array([true.r_a, true.r_f, true.E_hat])
    assert np.all(np.abs(values - truth) <= 4 * stderr)  # 4 se, as the model tests
    assert report["params"]["type"] == "TendonParams"
    assert report["params"]["r_a"] == values[0]
    assert (out / "fit.png").stat().st_size > 1000 and (out / "loss.png").stat().st_size > 1000
    assert "E_hat" in capsys.readouterr().out


def test_cli_bad_fit_exits_nonzero_and_says_why(tmp_path, capsys):
    """A curve the law cannot follow (a 5 % ripple on the stress) with its true noise
    level: the fit converges but its residuals are systematic, so the command fails."""
    true = tendax.TendonParams.cat_soleus()
    eps = np.linspace(0.002, 0.06, 30)
    clean = np.asarray(tendax.tendon.stress_strain(true, eps).sigma_t)
    sigma = 0.002 * np.sqrt(np.mean(clean**2))
    stress = clean * (1 + 0.05 * np.sin(eps / 0.004))
    path = tmp_path / "ripple.csv"
    save_curve(path, {"strain": eps, "stress": stress / 1e6},
               units={"strain": "-", "stress": "MPa"})
    out = tmp_path / "out"
    rc = main(["calibrate", "tendon", "--data", str(path), "--noise", str(sigma),
               "--out", str(out), "--no-progress", "--no-figures"])
    cap = capsys.readouterr()
    assert rc == 1
    assert "fit_ok: False" in cap.out and "converged:" in cap.out
    assert "error: the fit is bad" in cap.err and "--starts" in cap.err
    report = json.loads((out / "params.json").read_text())
    assert report["fit_ok"] is False and report["verdict"]["reduced_chi2"] > 10


def test_cli_bad_file_names_the_line(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("strain [-], stress [Pa]\n0.0, 1.0\n0.01, oops\n", encoding="utf-8")
    rc = main(["calibrate", "tendon", "--data", str(path), "--no-progress", "--no-figures"])
    assert rc == 2
    assert "line 3, column 'stress': 'oops' is not a number" in capsys.readouterr().err


def test_cli_noise_takes_one_value_per_channel(tmp_path, capsys):
    # The string record's two channels differ in noise (7x in the adversarial record):
    # `--noise X1,X2`; one value still means both; a wrong count is refused up front.
    from tendax.cli._calibrate import _noise

    assert _noise("1e-5,7e-5", 2) == (1e-5, 7e-5)
    assert _noise("2e-5", 2) == (2e-5, 2e-5)
    assert _noise("3.5", 1) == 3.5 and _noise(None, 2) is None
    path = tmp_path / "s.csv"
    save_curve(path, {"t": [0.0, 0.5, 1.0], "X1": [0.0, 1e-3, 2e-3], "X2": [0.0, 1e-3, 0.0]},
               units={"t": "s", "X1": "m", "X2": "m"}, meta={"freq": "1.25 Hz"})
    rc = main(["calibrate", "string", "--data", str(path), "--noise", "1e-5,2e-5,3e-5",
               "--out", str(tmp_path / "out"), "--no-progress", "--no-figures"])
    assert rc == 2
    assert "--noise takes one value or 2 (X1,X2), each > 0" in capsys.readouterr().err
