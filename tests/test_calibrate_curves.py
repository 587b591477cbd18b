"""CSV curve files: units to SI, metadata, and an error naming the line for bad files."""

import numpy as np
import pytest

from tendax.calibrate import load_curve, save_curve


def _write(tmp_path, text, name="curve.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_round_trip_and_units(tmp_path):
    strain = np.linspace(0.0, 0.05, 7)
    stress = 1e8 * strain**2
    path = tmp_path / "tendon.csv"
    save_curve(path, {"strain": strain, "stress": stress}, units={"strain": "-", "stress": "Pa"},
               meta={"source": "synthetic", "noise": "2e5 Pa"})
    curve = load_curve(path, required=("strain", "stress"))
    # repr() of a float round-trips exactly, so equality is exact.
    np.testing.assert_array_equal(curve["strain"], strain)
    np.testing.assert_array_equal(curve["stress"], stress)
    assert curve.units == {"strain": "-", "stress": "Pa"}
    assert curve.meta == {"source": "synthetic", "noise": 2e5}
    assert len(curve) == 7 and curve.names == ["strain", "stress"]


def test_units_convert_to_si(tmp_path):
    path = _write(tmp_path, "# freq = 1.5 Hz\nstrain [%], stress [MPa], k [N/mm], t [ms]\n"
                            "0, 0, 1, 0\n1.5, 2.5, 20, 250\n")
    c = load_curve(path)
    # Factors are exact decimal scalings: 1e-2, 1e6, 1e3, 1e-3 (rtol = 1 ulp-ish).
    np.testing.assert_allclose(c["strain"], [0.0, 0.015], rtol=1e-15)
    np.testing.assert_allclose(c["stress"], [0.0, 2.5e6], rtol=1e-15)
    np.testing.assert_allclose(c["k"], [1e3, 2e4], rtol=1e-15)
    np.testing.assert_allclose(c["t"], [0.0, 0.25], rtol=1e-15)
    assert c.meta["freq"] == 1.5
    assert c.units["k"] == "N/m"


@pytest.mark.parametrize(
    "text, match",
    [
        ("strain [-], force [N]\n0, 1\n0.1, 2\n", r"line 1: missing column\(s\) \['stress'\]"),
        ("strain [-], stress [Pa]\n0, 1\n0.01, abc\n", r"line 3, column 'stress': 'abc' is not"),
        ("strain [-], stress [Pa]\n0, 1\n0.02, 2\n0.01, 3\n", r"line 4: column 'strain' must"),
        ("strain [-], stress [Pa]\n0, 1\n0.01, nan\n", r"line 3, column 'stress': value is nan"),
        ("# comment\nstrain, stress [Pa]\n0, 1\n0.1, 2\n", r"line 2: header entry 'strain'"),
        ("strain [-], stress [psi]\n0, 1\n0.1, 2\n", r"line 1: unknown unit 'psi'"),
        ("strain [-], stress [Pa]\n0, 1\n0.1, 2, 3\n", r"line 3: 3 fields, the header has 2"),
        ("strain [-], stress [Pa]\n0, 1\n", r"at least two data rows"),
        ("# only a comment\n", r"no header line"),
    ],
)
def test_bad_files_name_the_line(tmp_path, text, match):
    path = _write(tmp_path, text)
    with pytest.raises(ValueError, match=match):
        load_curve(path, required=("strain", "stress"))


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        load_curve(tmp_path / "nope.csv")


def test_save_curve_checks(tmp_path):
    with pytest.raises(ValueError, match="same length"):
        save_curve(tmp_path / "a.csv", {"a": [1, 2], "b": [1]}, units={"a": "-", "b": "-"})
    with pytest.raises(ValueError, match="no unit for column 'b'"):
        save_curve(tmp_path / "a.csv", {"a": [1, 2], "b": [1, 2]}, units={"a": "-"})
