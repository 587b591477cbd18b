"""`tendax mtu contract`: the general MTU from the command line."""

import json

import numpy as np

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
