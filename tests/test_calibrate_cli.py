"""`tendax calibrate` on a curve file."""

import json
import re

import numpy as np
import pytest

import tendax
from tendax.calibrate import save_curve
from tendax.cli import main


@pytest.fixture(scope="module")
def tendon_curve(tmp_path_factory):
    """A noisy cat-soleus stress-strain curve in % and MPa, and its noise level (Pa)."""
    true = tendax.TendonParams.cat_soleus()
    eps = np.linspace(0.002, 0.06, 30)
    clean = np.asarray(tendax.tendon.stress_strain(true, eps).sigma_t)
    sigma = 0.01 * np.sqrt(np.mean(clean**2))
    stress = clean + sigma * np.random.default_rng(7).normal(size=eps.size)
    path = tmp_path_factory.mktemp("curve") / "tendon.csv"
    save_curve(path, {"strain": eps * 100, "stress": stress / 1e6},
               units={"strain": "%", "stress": "MPa"})
    return path, sigma


def test_cli_tendon_fit_writes_params_and_figures(tendon_curve, tmp_path, capsys):
    true = tendax.TendonParams.cat_soleus()
    path, sigma = tendon_curve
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


def test_cli_fit_starts_from_a_preset_and_start_values(tendon_curve, tmp_path, capsys):
    # The same fit (same program) from E_hat 1.5x the truth: the start is used (the
    # report records it) and the fit still finds the truth within 4 standard errors.
    true = tendax.TendonParams.cat_soleus()
    path, sigma = tendon_curve
    out = tmp_path / "out"
    rc = main(["calibrate", "tendon", "--data", str(path), "--free", "r_a,r_f,E_hat",
               "--noise", str(sigma), "--out", str(out), "--no-figures",
               "--preset", "cat_soleus", "--start", f"E_hat={1.5 * true.E_hat}"])
    assert rc == 0
    report = json.loads((out / "params.json").read_text())
    assert report["start"]["E_hat"] == 1.5 * true.E_hat
    assert report["start"]["r_a"] == true.r_a  # the rest from the preset
    values, stderr = np.array(report["values"]), np.array(report["uncertainty"]["stderr"])
    assert abs(values[2] - true.E_hat) <= 4 * stderr[2]
    # Without --no-progress the command says what it is doing before the first step.
    assert "tendax calibrate tendon: fitting r_a,r_f,E_hat" in capsys.readouterr().err


@pytest.mark.parametrize("extra, says", [
    (["--preset", "cat_solues"], "--preset 'cat_solues' is not a tendon preset; choose from"),
    (["--start", "E_hatt=1e9"], "--start: 'E_hatt': TendonParams has no field 'E_hatt'"),
    (["--start", "E_hat=1GPa"], "--start 'E_hat=1GPa': expected FIELD=VALUE with a number"),
])
def test_cli_bad_start_is_refused_by_name(tendon_curve, extra, says, capsys):
    path, _ = tendon_curve
    rc = main(["calibrate", "tendon", "--data", str(path), "--no-progress", "--no-figures",
               *extra])
    assert rc == 2 and says in capsys.readouterr().err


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


def test_cli_noise_takes_one_value_per_channel(tmp_path, capsys, monkeypatch):
    # Issue 25: the string record's two channels differ in noise (7x in the adversarial
    # record). `--noise X1,X2` in record order or by name; one value still means all
    # channels; a wrong count, a wrong name or a missing channel is refused with the
    # accepted forms, before any fit.
    from tendax.cli._calibrate import _noise

    assert _noise("1e-5,7e-5", ("X1", "X2")) == (1e-5, 7e-5)
    assert _noise("X2=7e-5, X1=1e-5", ("X1", "X2")) == (1e-5, 7e-5)
    assert _noise("2e-5", ("X1", "X2")) == (2e-5, 2e-5)
    assert _noise("3.5", ("force",)) == 3.5 and _noise("force=2", ("force",)) == 2.0
    assert _noise(None, ("X1", "X2")) is None
    for bad, why in [("1e-5,2e-5,3e-5", "3 values for 2 channel(s) (X1,X2)"),
                     ("X1=1e-5", "no value for X2"),
                     ("X1=1e-5,V=2e-5", "'V' is not a channel of this record (X1,X2)"),
                     ("X1=1e-5,2e-5", "name every channel or none"),
                     ("X1=1e-5,X1=2e-5", "'X1' given twice"),
                     ("1e-5,-2e-5", "'-2e-5' is not a noise sd > 0")]:
        with pytest.raises(ValueError, match=re.escape(why)):
            _noise(bad, ("X1", "X2"))
    path = tmp_path / "s.csv"
    save_curve(path, {"t": [0.0, 0.5, 1.0], "X1": [0.0, 1e-3, 2e-3], "X2": [0.0, 1e-3, 0.0]},
               units={"t": "s", "X1": "m", "X2": "m"}, meta={"freq": "1.25 Hz"})
    args = ["calibrate", "string", "--data", str(path), "--out", str(tmp_path / "out"),
            "--no-progress", "--no-figures"]
    assert main(args + ["--noise", "1e-5,2e-5,3e-5"]) == 2
    err = capsys.readouterr().err
    assert "3 values for 2 channel(s) (X1,X2); takes one value (all channels), 2 values " \
           "in the order X1,X2, or X1=1e-5,X2=7e-5" in err

    # The named form reaches fit_string as (sigma_X1, sigma_X2) (no fit run here).
    def capture(curve, params0=None, *, noise=None, **kw):
        raise ValueError(f"captured noise={noise}")

    monkeypatch.setattr(tendax.calibrate, "fit_string", capture)
    assert main(args + ["--noise", "X2=7e-05,X1=1e-05"]) == 2
    assert "captured noise=(1e-05, 7e-05)" in capsys.readouterr().err


def test_fit_figure_title_has_values_with_units():
    from tendax.plot._posterior import value_text

    p = tendax.TendonParams.cat_soleus()
    assert value_text(p, "E_hat", 1.0123e9, 2.3e6) == "E_hat = 1.012 ± 0.0023 GPa"
    assert value_text(p, "r_a", 0.075) == "r_a = 0.075"  # dimensionless: no unit
    assert value_text(tendax.mtu.MTUParams.cat_soleus(), "muscle.F_max", 36.0, 0.08) == (
        "muscle.F_max = 36 ± 0.08 N")
