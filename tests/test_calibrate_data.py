"""Data loading and the messages of the ready-made fits' data checks: each case of
issue 11 reproduced, and each message names the file, the line and what to change."""

import numpy as np
import pytest

from tendax import calibrate as cal

EPS = np.linspace(0.002, 0.06, 5)
T = np.linspace(0.0, 1.0, 5)


def _write(tmp_path, text, name="curve.csv", encoding="utf-8"):
    path = tmp_path / name
    path.write_bytes(text.encode(encoding))
    return path


# ----------------------------------------------------------------- CSV reading


def test_utf8_bom_is_accepted(tmp_path):
    # Excel's "CSV UTF-8" starts the file with a byte-order mark.
    path = _write(tmp_path, "strain [%], stress [MPa]\n1, 2\n2, 3\n", encoding="utf-8-sig")
    curve = cal.load_curve(path)
    assert curve.names == ["strain", "stress"]
    np.testing.assert_array_equal(curve["strain"], [0.01, 0.02])  # % -> -
    np.testing.assert_array_equal(curve["stress"], [2e6, 3e6])  # MPa -> Pa


def test_underscore_in_a_number_is_rejected(tmp_path):
    # Python's float("1_5") is 15: a typo for 1.5 must not become 15 silently.
    path = _write(tmp_path, "strain [%], stress [MPa]\n1, 2\n2, 1_5\n")
    with pytest.raises(ValueError, match=r"curve\.csv, line 3, column 'stress': '1_5' is not "
                                         r"a number \(underscores .* write 15 or 1\.5\)"):
        cal.load_curve(path)


@pytest.mark.parametrize("field", ["1,5", "0x10", " ", "1e", "--1"])
def test_other_non_numbers_are_rejected(tmp_path, field):
    path = _write(tmp_path, f"t [s], x [m]\n0, 1\n1; {field}\n".replace(";", ","))
    with pytest.raises(ValueError, match=r"curve\.csv, line 3"):
        cal.load_curve(path)


@pytest.mark.parametrize("delimiter", [";", "\t"])
def test_semicolon_and_tab_files_with_decimal_commas(tmp_path, delimiter):
    # A European spreadsheet export: ';' (or tab) between fields, ',' as the decimal mark;
    # both the NumPy path and the line-by-line path (a comment between rows) read it.
    text = "strain [%]; stress [MPa]\n0,5; 1,25\n1,0; 2,5e0\n2; -.5\n"
    for body in (text, text.replace("\n1,0", "\n# a note\n1,0")):
        path = _write(tmp_path, body.replace(";", delimiter))
        curve = cal.load_curve(path)
        np.testing.assert_array_equal(curve["strain"], [0.005, 0.01, 0.02])
        np.testing.assert_array_equal(curve["stress"], [1.25e6, 2.5e6, -0.5e6])
    # a thousands separator is still refused, naming the line
    path = _write(tmp_path, "t [s]; F [N]\n0,0; 1.234,5\n0,1; 2\n")
    with pytest.raises(ValueError, match=r"line 2, column 'F': '1\.234,5' is not a number"):
        cal.load_curve(path)


@pytest.mark.parametrize("field", ["nan", "inf", "-Infinity"])
def test_non_finite_values_are_rejected(tmp_path, field):
    path = _write(tmp_path, f"t [s], x [m]\n0, 1\n1, {field}\n")
    with pytest.raises(ValueError, match=rf"line 3, column 'x': value is {field}; every value"):
        cal.load_curve(path)


def test_plain_numbers_still_read(tmp_path):
    path = _write(tmp_path, "t [s], x [mm]\n0, -2e-3\n.5, +1.25E+2\n1., 7\n")
    np.testing.assert_allclose(cal.load_curve(path)["x"], [-2e-6, 0.125, 7e-3], rtol=1e-15)


def test_metadata_that_is_not_a_number_with_a_unit_stays_a_string(tmp_path):
    path = _write(tmp_path, "# subject = 12 years old\n# freq = 1.5 Hz\n# gain = 3\n"
                            "# note = 1_5 kN\nt [s], X1 [m], X2 [m]\n0, 0, 0\n1, 1, 1\n")
    curve = cal.load_curve(path)
    assert curve.meta == {"subject": "12 years old", "freq": 1.5, "gain": 3.0,
                          "note": "1_5 kN"}
    assert curve.lines["freq"] == 2 and curve.row_line(1) == 7


def test_latin1_file_names_the_file_the_line_and_the_fix(tmp_path):
    text = "# Probe = Achillessehne\n# Länge = 3 cm\nstrain [%], stress [MPa]\n1, 2\n2, 3\n"
    path = _write(tmp_path, text, encoding="latin-1")
    with pytest.raises(ValueError, match=r"curve\.csv, line 2: byte b'\\xe4' is not UTF-8 "
                                         r".*save it as UTF-8"):
        cal.load_curve(path)


def test_save_curve_round_trip_with_string_metadata(tmp_path):
    path = tmp_path / "rt.csv"
    cal.save_curve(path, {"t": T, "X1": T**2, "X2": -T}, units={"t": "s", "X1": "m", "X2": "m"},
                   meta={"freq": "1.5 Hz", "subject": "cat 3, 12 years old"})
    curve = cal.load_curve(path)
    np.testing.assert_array_equal(curve["X1"], T**2)  # repr() of a float reads back exactly
    assert curve.meta == {"freq": 1.5, "subject": "cat 3, 12 years old"}


# ----------------------------------------------------------------- the fits' data checks


def test_nan_in_the_stress_data_names_the_sample():
    stress = np.ones(5)
    stress[2] = np.nan
    with pytest.raises(ValueError, match=r"the tendon fit: column 'stress' \(index 2\) of the "
                                         r"data is nan .*remove those samples"):
        cal.tendon_data({"strain": EPS, "stress": stress})


def test_empty_data_says_it_is_empty():
    with pytest.raises(ValueError, match=r"column 'strain' of the data has 0 value\(s\); a fit "
                                         "needs at least two samples"):
        cal.tendon_data({"strain": np.array([]), "stress": np.array([])})


def test_nan_in_X2_names_the_sample():
    x2 = np.ones(5)
    x2[1] = np.inf
    with pytest.raises(ValueError, match=r"column 'X2' \(index 1\) of the data is inf"):
        cal.string_data({"t": T, "X1": np.ones(5), "X2": x2}, freq=1.5)


@pytest.mark.parametrize("make, data", [
    (cal.tendon_data, {"strain": EPS, "stress": np.ones(4)}),
    (cal.mtu_data, {"t": T, "force": np.ones(6)}),
    (lambda d: cal.string_data(d, freq=1.5), {"t": T, "X1": np.ones(5), "X2": np.ones(3)}),
])
def test_columns_of_different_lengths(make, data):
    with pytest.raises(ValueError, match=r"the columns of the data differ in length \(.* "
                                         r"values\); give every column one value per sample"):
        make(data)


def test_freq_nan_in_the_file_names_its_line(tmp_path):
    path = _write(tmp_path, "# source = test\n# freq = nan Hz\nt [s], X1 [m], X2 [m]\n"
                            "0, 0, 0\n0.5, 1, 1\n1, 0, 1\n")
    with pytest.raises(ValueError, match=r"curve\.csv, line 2: freq = 'nan Hz' is not a "
                                         r"frequency > 0 .*'# freq = 1\.5 Hz'"):
        cal.string_data(cal.load_curve(path))


@pytest.mark.parametrize("freq", [np.nan, 0.0, -1.5, "fast"])
def test_bad_freq_argument(freq):
    with pytest.raises(ValueError, match=r"forcing frequency must be a finite number > 0 .*"
                                         r"--freq HZ"):
        cal.string_data({"t": T, "X1": np.ones(5), "X2": np.ones(5)}, freq=freq)


def test_missing_freq_names_the_flag_and_the_header_line(tmp_path):
    path = _write(tmp_path, "t [s], X1 [m], X2 [m]\n0, 0, 0\n0.5, 1, 1\n1, 0, 1\n")
    with pytest.raises(ValueError, match=r"pass --freq HZ on the command line \(freq= in "
                                         r"Python\) or add a line '# freq = 1\.5 Hz' above the "
                                         r"header of .*curve\.csv"):
        cal.string_data(cal.load_curve(path))


# ------------------------------------------------- units of the right dimension (issue 24)


def test_a_length_unit_on_the_time_axis_is_refused(tmp_path):
    # `t [mm]` once became 0.002 "s" and the fit ran on it.
    path = _write(tmp_path, "# freq = 1.25 Hz\nt [mm], X1 [m], X2 [m]\n0, 0, 0\n2, 1e-3, 1e-3\n")
    with pytest.raises(ValueError, match=r"the string fit: .*curve\.csv, line 2: column 't' "
                                         r"is in \[mm\], a length; it must be a time "
                                         r"\(\[s\], \[ms\], \[min\]\)"):
        cal.string_data(cal.load_curve(path))


@pytest.mark.parametrize("header,column,dimension", [
    ("strain [MPa], stress [MPa]", "strain", "dimensionless"),
    ("strain [-], stress [mm]", "stress", "stress"),
    ("force [N/mm], stiffness [N/mm]", "force", "force"),
])
def test_tendon_columns_need_their_dimension(tmp_path, header, column, dimension):
    path = _write(tmp_path, f"{header}\n0.01, 1\n0.02, 2\n")
    with pytest.raises(ValueError, match=rf"column '{column}' .* it must be a {dimension}"):
        cal.tendon_data(cal.load_curve(path))


def test_mtu_force_column_needs_a_force_unit(tmp_path):
    path = _write(tmp_path, "t [s], force [Pa]\n0, 1\n1, 2\n")
    with pytest.raises(ValueError, match=r"column 'force' is in \[Pa\], a stress; it must be "
                                         r"a force \(\[N\], \[kN\], \[mN\]\)"):
        cal.mtu_data(cal.load_curve(path))


def test_length_path_csv_checks_both_dimensions(tmp_path):
    from tendax.mtu import SampledLength, excitation_from_csv

    bad_time = _write(tmp_path, "t [m], l_MT [mm]\n0, 300\n1, 301\n", name="a.csv")
    with pytest.raises(ValueError, match=r"a\.csv, line 1: column 't' is in \[m\], a length"):
        SampledLength.from_csv(bad_time)
    bad_length = _write(tmp_path, "t [s], l_MT [N]\n0, 300\n1, 301\n", name="b.csv")
    with pytest.raises(ValueError, match=r"column 'l_MT' is in \[N\], a force; it must be a "
                                         r"length"):
        SampledLength.from_csv(bad_length)
    bad_u = _write(tmp_path, "t [s], u [ms]\n0, 0.1\n1, 0.2\n", name="c.csv")
    with pytest.raises(ValueError, match=r"column 'u' is in \[ms\], a time; it must be a "
                                         r"dimensionless"):
        excitation_from_csv(bad_u)


# ----------------------------------------------------------- the fast reader (issue 24)


def test_fast_and_careful_readers_agree(tmp_path):
    # A block of plain numbers is parsed by NumPy; one comment line sends the same
    # numbers through the line-by-line reader. Same values, same row line numbers.
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.1, 1.0, 200))
    x = rng.normal(size=200) * 1e-3
    rows = "".join(f"{float(a)!r}, {float(b)!r}\n" for a, b in zip(t, x, strict=True))
    fast = cal.load_curve(_write(tmp_path, "t [ms], x [mm]\n" + rows, name="f.csv"))
    careful = cal.load_curve(_write(tmp_path, "t [ms], x [mm]\n# a note\n" + rows,
                                    name="c.csv"))
    np.testing.assert_array_equal(fast["t"], t * 1e-3)
    np.testing.assert_array_equal(fast["x"], careful["x"])
    assert fast.row_line(0) == 2 and careful.row_line(0) == 3
    assert fast.row_line(199) == 201 and careful.row_line(199) == 202


def test_blank_lines_and_crlf_keep_row_lines(tmp_path):
    path = _write(tmp_path, "t [s], x [m]\r\n0, 1\r\n\r\n1, 2\r\n2, 3\r\n")
    curve = cal.load_curve(path)
    np.testing.assert_array_equal(curve["x"], [1, 2, 3])
    assert [curve.row_line(i) for i in range(3)] == [2, 4, 5]


def test_a_ragged_row_in_a_plain_block_names_its_line(tmp_path):
    path = _write(tmp_path, "t [s], x [m]\n0, 1\n1, 2, 3\n2, 3\n")
    with pytest.raises(ValueError, match=r"line 3: 3 fields, the header has 2"):
        cal.load_curve(path)


def test_a_non_increasing_time_names_its_line_in_a_plain_block(tmp_path):
    path = _write(tmp_path, "t [s], x [m]\n0, 1\n1, 2\n1, 3\n")
    with pytest.raises(ValueError, match=r"line 4: column 't' must increase, got 1.0 after 1.0"):
        cal.load_curve(path)
