"""`tendax mtu contract`: the general MTU from the command line."""

import json

import numpy as np
import pytest
from helpers import result_codes

from tendax.cli import main


def test_contract_writes_outputs(tmp_path, capsys):
    # One run (one compile): the Thelen muscle with its own tendon; DeGroote's CLI path
    # differs only in the two classes it builds (the OpenSim cross-checks run both).
    out = tmp_path / "c"
    rc = main(["mtu", "contract", "--muscle", "thelen", "--contraction", "stretch",
               "--speed", "0.05", "--t1", "0.1", "--samples", "11", "--out", str(out)])
    assert rc == 0
    data = np.load(out / "contract.npz")
    np.testing.assert_allclose(data["mtu_length"], data["mtu_length"][0] + 0.05 * data["ts"],
                               rtol=1e-13)
    # Series geometry: l_MT = l_T + l cos(alpha) (round-off).
    np.testing.assert_allclose(data["tendon_length"]
                               + data["fiber_length"] * np.cos(data["pennation"]),
                               data["mtu_length"], rtol=1e-12)
    summary = json.loads((out / "contract_summary.json").read_text())
    assert summary["muscle"] == "ThelenParams" and summary["tendon"] == "thelen"
    assert summary["contraction"] == "stretch"
    assert summary["peak_force_N"] == float(np.max(data["tendon_force"]))
    assert "peak tendon force" in capsys.readouterr().out
    assert (out / "contract.png").stat().st_size > 10_000  # the figure of the run


def test_contract_bad_options(tmp_path, capsys):
    osim = tmp_path / "x.osim"
    osim.write_text("<OpenSimDocument/>")  # exists (a missing file is refused by parsing)
    assert main(["mtu", "contract", "--osim", str(osim), "--out", str(tmp_path)]) == 2
    assert "--name" in capsys.readouterr().err
    assert main(["mtu", "contract", "--contraction", "shortening", "--speed", "-1",
                 "--out", str(tmp_path)]) == 2
    assert "--speed" in capsys.readouterr().err
    assert main(["mtu", "contract", "--contraction", "file", "--out", str(tmp_path)]) == 2
    assert "--length-csv" in capsys.readouterr().err


def test_every_muscle_of_a_model_along_its_own_length(tmp_path, capsys):
    # The shipped two-muscle model, with a MuscleAnalysis-style length table (bare
    # muscle-name columns, m) starting at t = 0.5 s: one batched solve, one .sto.
    import tendax.examples
    from tendax.mtu import read_sto, write_sto

    t = 0.5 + np.linspace(0.0, 0.1, 21)
    lengths = write_sto(tmp_path / "Length.sto", t,
                        {"soleus": 0.29 + 0.2 * (t - 0.5), "tibialis_anterior": np.full(21, 0.33)},
                        name="Length")
    controls = write_sto(tmp_path / "controls.sto", t,
                         {"soleus": np.full(21, 1.0), "tibialis_anterior": np.full(21, 0.5)})
    out = tmp_path / "m"
    rc = main(["mtu", "contract", "--osim", str(tendax.examples.path("soleus.osim")),
               "--lengths", lengths, "--excitations", controls, "--samples", "11",
               "--out", str(out), "--no-figures"])
    assert rc == 0
    summary = json.loads((out / "contract_summary.json").read_text())
    assert summary["muscle_class"] == "DeGrooteFregly2016Muscle"
    assert summary["t1_s"] == pytest.approx(0.1, rel=1e-12)
    assert summary["time_shift_s"] == pytest.approx(0.5, rel=1e-15)
    table = read_sto(out / "contract.sto")
    assert table.muscles() == ("soleus", "tibialis_anterior")
    # the MTU length each muscle ran along is its column, shifted to start at 0
    np.testing.assert_allclose(table.muscle_column("soleus", "length"),
                               0.29 + 0.2 * table.time, rtol=1e-12)
    np.testing.assert_allclose(table.muscle_column("tibialis_anterior", "length"), 0.33,
                               rtol=1e-12)
    # each muscle its own excitation: the tibialis' activation stays at its 0.5
    np.testing.assert_allclose(table.muscle_column("tibialis_anterior", "activation"), 0.5,
                               atol=1e-6)
    assert np.max(table.muscle_column("soleus", "activation")) > 0.9
    for name, peak in summary["peak_tendon_force_N"].items():
        assert peak == float(np.max(table.muscle_column(name, "tendon_force")))
    assert "soleus: peak tendon force" in capsys.readouterr().out
    # without --lengths, the model path says what it needs
    assert main(["mtu", "contract", "--osim", str(tendax.examples.path("soleus.osim")),
                 "--out", str(out)]) == 2
    assert "needs --lengths" in capsys.readouterr().err


def test_a_failed_muscle_of_a_model_is_named(tmp_path, monkeypatch):
    # A failed member is named by its muscle (raise_if_failed with names), and the
    # command hands the model's muscle names to the solve (no solve here).
    import tendax.examples
    import tendax.mtu
    from tendax import SolverError
    from tendax._internal._errors import raise_if_failed
    from tendax.mtu import write_sto

    names = ("soleus", "tibialis_anterior")
    with pytest.raises(SolverError, match=r"for 'tibialis_anterior' \(batch member 1\)"):
        raise_if_failed(result_codes([0, 1]), what="x", max_steps=5, names=names)
    seen = {}

    def fails(*args, **kwargs):
        seen.update(kwargs)
        raise SolverError("stop")

    monkeypatch.setattr(tendax.mtu, "simulate_contraction", fails)
    t = np.linspace(0.0, 0.1, 5)
    lengths = write_sto(tmp_path / "L.sto", t, {"soleus": np.full(5, 0.29),
                                                "tibialis_anterior": np.full(5, 0.33)})
    with pytest.raises(SolverError, match="stop"):
        main(["mtu", "contract", "--osim", str(tendax.examples.path("soleus.osim")),
              "--lengths", lengths, "--out", str(tmp_path / "o"), "--no-figures"])
    assert tuple(seen["names"]) == names
