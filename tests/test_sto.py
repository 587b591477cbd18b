"""OpenSim `.sto`/`.mot` tables: read what OpenSim writes, write what OpenSim reads.

No solves: the tables are built from known numbers, so every value read back can be
compared exactly (the writer prints 17 significant digits).
"""

import numpy as np
import pytest
from helpers import result_codes

from tendax.mtu import ContractionResult, read_sto, write_sto

V1 = """Length
version=1
nRows=3
nColumns=3
inDegrees=no
endheader
time\tsoleus_r\tgasmed_r
0.0\t0.30\t0.45
0.01\t0.301\t0.451
0.02\t0.302\t0.452
"""


def _write(tmp_path, text, name="t.sto"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_version_1_table_with_bare_muscle_columns(tmp_path):
    table = read_sto(_write(tmp_path, V1))
    np.testing.assert_array_equal(table.time, [0.0, 0.01, 0.02])
    assert table.labels == ("soleus_r", "gasmed_r") and table.header["name"] == "Length"
    assert not table.in_degrees and table.muscles() == ("soleus_r", "gasmed_r")
    np.testing.assert_array_equal(table.muscle_column("gasmed_r"), [0.45, 0.451, 0.452])


def test_dotted_and_path_labels_resolve_to_one_muscle(tmp_path):
    text = ("states\nversion=1\ninDegrees=yes\nendheader\n"
            "time\tsoleus.activation\t/forceset/tibant/activation\t/forceset/tibant/fiber_length\n"
            "0\t0.1\t0.2\t0.05\n1\t0.3\t0.4\t0.06\n")
    table = read_sto(_write(tmp_path, text))
    assert table.in_degrees and table.muscles() == ("soleus", "tibant")
    np.testing.assert_array_equal(table.muscle_column("soleus", "activation"), [0.1, 0.3])
    np.testing.assert_array_equal(table.muscle_column("tibant", "fiber_length"), [0.05, 0.06])
    with pytest.raises(ValueError, match=r"no column for muscle 'vastus'.*soleus, tibant"):
        table.muscle_column("vastus", "activation")


@pytest.mark.parametrize("text, says", [
    ("name\nversion=1\ntime\ta\n0\t1\n", "no 'endheader' line"),
    ("endheader\nt\ta\n0\t1\n", "first column must be 'time'"),
    ("endheader\ntime\ta\n0\t1\n1\n", "line 4: 1 values for 2 columns"),
    ("endheader\ntime\ta\n0\tx1\n", "line 3: 'x1' is not a number"),
    ("endheader\ntime\ta\n1\t1\n0\t2\n", "time decreases after row 1"),
])
def test_bad_tables_are_refused_with_the_line(tmp_path, text, says):
    with pytest.raises(ValueError, match=says):
        read_sto(_write(tmp_path, text))


def test_written_table_reads_back_exactly(tmp_path):
    t = np.linspace(0, 0.3, 7)
    cols = {"/forceset/m/tendon_force": np.sin(t) * 1e3, "/forceset/m/activation": t / 0.3}
    path = write_sto(tmp_path / "out.sto", t, cols, header={"source": "test"})
    table = read_sto(path)
    np.testing.assert_array_equal(table.time, t)
    for label, v in cols.items():
        np.testing.assert_array_equal(table.column(label), v)
    assert table.header["source"] == "test" and table.header["nRows"] == "7"
    with pytest.raises(ValueError, match="3 values for 7 times"):
        write_sto(tmp_path / "bad.sto", t, {"a": [1, 2, 3]})


def _codes(n):
    return result_codes([0] * n)


def test_contraction_result_as_sto_per_muscle(tmp_path):
    ts = np.linspace(0, 0.2, 5)
    f = np.outer([1.0, 2.0], 100 * ts + 1)
    res = ContractionResult(ts=np.broadcast_to(ts, (2, 5)), tendon_force=f, fiber_length=f / 1e3,
                            fiber_velocity=f, pennation=f / 1e3, tendon_length=f, mtu_length=f,
                            activation=f / 100, state=f[..., None], num_steps=np.array([3, 4]),
                            result=_codes(2))
    table = read_sto(res.to_sto(tmp_path / "c.sto", muscles=("soleus", "gastroc")))
    assert table.muscles() == ("soleus", "gastroc")
    np.testing.assert_array_equal(table.muscle_column("gastroc", "tendon_force"), f[1])
    np.testing.assert_array_equal(table.muscle_column("soleus", "pennation_angle"), f[0] / 1e3)
    with pytest.raises(ValueError, match="1 name"):
        res.to_sto(tmp_path / "x.sto", muscles="soleus")


def test_opensim_reads_what_tendax_writes_and_the_reverse(tmp_path):
    osim = pytest.importorskip("opensim")
    osim.Logger.setLevelString("Warn")
    t = np.linspace(0, 0.1, 5)
    path = write_sto(tmp_path / "tendax.sto", t, {"/forceset/m/activation": t * 2,
                                                  "/forceset/m/tendon_force": t * 1e4})
    theirs = osim.TimeSeriesTable(str(path))
    assert list(theirs.getColumnLabels()) == ["/forceset/m/activation",
                                              "/forceset/m/tendon_force"]
    np.testing.assert_array_equal(np.array(theirs.getIndependentColumn()), t)
    np.testing.assert_array_equal(theirs.getDependentColumn("/forceset/m/tendon_force")
                                  .to_numpy(), t * 1e4)
    # OpenSim's own writer (version 3 header): read by tendax.
    table = osim.TimeSeriesTable()
    table.setColumnLabels(["/forceset/soleus_r/activation"])
    for i, x in enumerate(t):
        table.appendRow(float(x), osim.RowVector([0.1 * i]))
    table.addTableMetaDataString("inDegrees", "no")
    osim.STOFileAdapter.write(table, str(tmp_path / "osim.sto"))
    ours = read_sto(tmp_path / "osim.sto")
    np.testing.assert_allclose(ours.muscle_column("soleus_r", "activation"),
                               0.1 * np.arange(5), rtol=0, atol=1e-15)
    assert ours.header["OpenSimVersion"].startswith("4.")
