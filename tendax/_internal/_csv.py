"""Measured curves as CSV files with named columns and units: `load_curve`, `save_curve`.

Format (one header line, then numbers; `#` lines before the header carry metadata):

    # freq = 1.5 Hz
    # source = synthetic, seed 0
    t [s], X1 [m], X2 [m]
    0.0, 0.0, 0.0
    ...

Every column needs a unit in brackets (`[-]` for a dimensionless one); values are
converted to SI on reading (`strain [%]`, `stress [MPa]`, `stiffness [N/mm]`, ...).
A metadata line `key = number unit` with a finite number and a unit of `UNITS` becomes
`meta[key]` in SI; any other value (`# subject = 12 years old`) stays a string.
The file is UTF-8, with or without the byte-order mark that Excel writes. Fields are
separated by commas, or by semicolons or tabs (the delimiter is read from the header:
a semicolon or a tab there, else a comma); numbers are plain decimals (`1.5`, `-2e-3`;
no `1_5`, no thousands separators), and in a semicolon- or tab-separated file the
decimal comma that European spreadsheets write (`1,5`) is read as `1.5`.
"""

from __future__ import annotations

import dataclasses
import io
import math
import os
import re
import warnings

import numpy as np

UNITS = {
    "-": 1.0, "1": 1.0, "%": 1e-2,
    "s": 1.0, "ms": 1e-3, "min": 60.0, "Hz": 1.0,
    "m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6,
    "N": 1.0, "kN": 1e3, "mN": 1e-3,
    "Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9,
    "N/m": 1.0, "N/mm": 1e3, "kN/m": 1e3,
    "m/s": 1.0, "mm/s": 1e-3, "kg": 1.0, "g": 1e-3, "N s/m": 1.0,
}
"""Recognised units and their factor to SI."""

SI_UNIT = {
    "-": "-", "1": "-", "%": "-", "s": "s", "ms": "s", "min": "s", "Hz": "Hz",
    "m": "m", "cm": "m", "mm": "m", "um": "m", "µm": "m", "N": "N", "kN": "N", "mN": "N",
    "Pa": "Pa", "kPa": "Pa", "MPa": "Pa", "GPa": "Pa", "N/m": "N/m", "N/mm": "N/m",
    "kN/m": "N/m", "m/s": "m/s", "mm/s": "m/s", "kg": "kg", "g": "kg", "N s/m": "N s/m",
}

_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_NONFINITE = re.compile(r"[+-]?(nan|inf|infinity)", re.IGNORECASE)
_DECIMAL_COMMA = re.compile(r"[+-]?(\d+,\d*|,\d+)([eE][+-]?\d+)?")
_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*[\[(]\s*([^\])]*?)\s*[\])]\s*$")


#: The physical dimension of each SI unit, for the columns a reader declares.
DIMENSION = {
    "-": "dimensionless", "s": "time", "Hz": "frequency", "m": "length", "N": "force",
    "Pa": "stress", "N/m": "stiffness", "m/s": "velocity", "kg": "mass",
    "N s/m": "damping",
}


def units_of(dimension: str) -> list:
    """The units of `UNITS` with the given dimension (for messages)."""
    return [u for u, si in SI_UNIT.items() if DIMENSION[si] == dimension]


@dataclasses.dataclass(frozen=True)
class Curve:
    """A measured curve: SI columns by name, their SI units, and metadata."""

    columns: dict
    """Column name -> `np.ndarray` (float64, SI units)."""
    units: dict
    """Column name -> SI unit string."""
    meta: dict = dataclasses.field(default_factory=dict)
    """Metadata from the `# key = value unit` lines (numbers in SI)."""
    path: str | None = None
    """The file it came from."""
    lines: dict = dataclasses.field(default_factory=dict)
    """Line number in the file of each metadata key and of the header
    (`lines["freq"]`, `lines["header"]`), for messages."""
    row_lines: np.ndarray | None = None
    """Line number in the file of each data row (`row_line(i)`)."""
    file_units: dict = dataclasses.field(default_factory=dict)
    """Column name -> the unit as written in the header (`"mm"` for `x [mm]`)."""

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def __len__(self) -> int:
        return len(next(iter(self.columns.values())))

    @property
    def names(self) -> list:
        """Column names in file order."""
        return list(self.columns)

    def row_line(self, i: int) -> int | None:
        """The line number in the file of data row `i` (None when not from a file)."""
        return None if self.row_lines is None else int(self.row_lines[i])


def _unit_factor(unit: str, where: str) -> float:
    if unit not in UNITS:
        raise ValueError(f"{where}: unknown unit {unit!r}; use one of {sorted(UNITS)}.")
    return UNITS[unit]


def check_dimension(where: str, name: str, unit: str, expected) -> None:
    """`ValueError` unless the SI unit `unit` of column `name` has a dimension in
    `expected` (a name of `DIMENSION`'s values, or a tuple of them)."""
    expected = (expected,) if isinstance(expected, str) else tuple(expected)
    got = DIMENSION.get(SI_UNIT.get(unit, unit))
    if got in expected:
        return
    allowed = ", ".join(f"[{u}]" for d in expected for u in units_of(d))
    raise ValueError(
        f"{where}: column {name!r} is in [{unit}], a {got}; it must be a "
        f"{' or '.join(expected)} ({allowed})."
    )


def _parse_meta(text: str):
    """`(key, value)`: SI float for `number unit` with a known unit, else the string."""
    key, _, value = text.partition("=")
    key, value = key.strip(), value.strip()
    parts = value.split(None, 1)
    if not parts or not _NUMBER.fullmatch(parts[0]):
        return key, value
    if len(parts) == 1:
        return key, float(parts[0])
    unit = parts[1].strip()
    return key, float(parts[0]) * UNITS[unit] if unit in UNITS else value


def _not_utf8(path: str, raw: bytes, start: int) -> ValueError:
    line = raw.count(b"\n", 0, start) + 1
    return ValueError(
        f"{path}, line {line}: byte {raw[start:start + 1]!r} is not UTF-8 (the file "
        "is probably Latin-1/Windows-1252); save it as UTF-8 (Excel: 'CSV UTF-8', "
        "or `iconv -f latin1 -t utf-8`)."
    )


def _decode(path: str, raw: bytes, start: int = 0) -> str:
    """`raw[start:]` as text (UTF-8, an optional BOM dropped)."""
    try:
        return raw[start:].decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise _not_utf8(path, raw, start + e.start) from None


def _delimiter(header: str) -> str:
    """The field delimiter of a file with this header: `;` or a tab if the header has
    one (a European spreadsheet export), else `,`."""
    return ";" if ";" in header else "\t" if "\t" in header else ","


def _number(field: str, where: str, decimal_comma: bool = False) -> float:
    if decimal_comma and _DECIMAL_COMMA.fullmatch(field):
        field = field.replace(",", ".")
    if _NUMBER.fullmatch(field):
        return float(field)
    if _NONFINITE.fullmatch(field):
        raise ValueError(f"{where}: value is {field}; every value must be a finite number.")
    hint = (" (underscores are not digit separators here: write 15 or 1.5)"
            if "_" in field else "")
    raise ValueError(f"{where}: {field!r} is not a number{hint}.")


def _parse_fast(path: str, skip: int, n_cols: int, delimiter: str = ",", raw=None,
                start: int = 0):
    """The rows after the first `skip` lines as an `(n, n_cols)` array, parsed by NumPy
    in C straight from the file, or None when they need the careful reader.

    NumPy refuses what the careful reader refuses (`1_5`, `1,5`, `0x10`, a ragged row,
    a comment line: `comments=None`) except non-finite values, checked here; a file
    that is not UTF-8 is refused too. The careful reader then names the line. With a
    `;` or tab delimiter the decimal commas of the rows (`raw[start:]`) become points
    first."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty block: the careful reader says so
            if delimiter == ",":
                table = np.loadtxt(path, delimiter=",", skiprows=skip, comments=None,
                                   dtype=np.float64, ndmin=2, encoding="utf-8-sig")
            else:
                text = raw[start:].decode("utf-8").replace(",", ".")
                table = np.loadtxt(io.StringIO(text), delimiter=delimiter, comments=None,
                                   dtype=np.float64, ndmin=2)
    except (ValueError, UnicodeDecodeError):
        return None
    if table.shape[1] != n_cols or not np.all(np.isfinite(table)):
        return None
    return table


def _parse_rows(path: str, lines: list, first: int, names: list, delimiter: str = ","):
    """`(table, row line numbers)` of the data lines `lines` (line numbers from
    `first`), one field at a time: every message names the line and column."""
    rows, row_lines = [], []
    decimal_comma = delimiter != ","
    for no, line in enumerate(lines, start=first):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        fields = [f.strip() for f in text.split(delimiter)]
        if len(fields) != len(names):
            raise ValueError(
                f"{path}, line {no}: {len(fields)} fields, the header has {len(names)}."
            )
        rows.append([_number(field, f"{path}, line {no}, column {name!r}", decimal_comma)
                     for name, field in zip(names, fields, strict=True)])
        row_lines.append(no)
    return np.asarray(rows, dtype=float).reshape(-1, len(names)), np.asarray(row_lines)


def _row_lines(path: str, raw: bytes, start: int, first: int, n: int) -> np.ndarray:
    """Line numbers of the `n` data rows in `raw[start:]`: consecutive from `first`
    when the block has no blank line (the common case), else counted."""
    n_lines = raw.count(b"\n", start) + (0 if raw.endswith(b"\n") or start >= len(raw)
                                         else 1)
    if n_lines == n:
        return np.arange(first, first + n)
    lines = _decode(path, raw, start).split("\n")
    return np.asarray([no for no, line in enumerate(lines, start=first) if line.strip()])


def load_curve(path, *, required=(), monotone=None, dimensions=None) -> Curve:
    """Read a curve from a CSV with named columns and units in the header.

    **Arguments:**

    - `path`: the CSV file (format in the module docstring).
    - `required`: column names that must be present.
    - `monotone`: names of columns that must strictly increase; default the first
      column (the independent variable: strain, force or time).
    - `dimensions`: column name -> the dimension its unit must have (`"time"`,
      `"length"`, `"force"`, `"stress"`, `"dimensionless"`, ... of `DIMENSION`, or a
      tuple of them), for the columns the caller reads; e.g. `{"t": "time"}` refuses
      `t [mm]`.

    **Returns:** a `Curve` with SI columns.

    **Raises:** `ValueError` naming the file and line for a missing file or header,
    a file that is not UTF-8, a header entry without a unit, an unknown unit, a unit
    of the wrong dimension, a missing required column, a row with the wrong number
    of fields, a value that is not a plain decimal number (`1_5`, `1,5`), a NaN or
    infinite value, a non-increasing monotone column, or fewer than two data rows.

    A large file of plain numbers is parsed by NumPy (about a second per 10^6 rows);
    a file with comments between the rows, or a bad value, line by line.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file.")
    with open(path, "rb") as fh:
        raw = fh.read()
    meta, where, header_no, pos, no = {}, {}, None, 0, 0
    while pos < len(raw):
        end = raw.find(b"\n", pos)
        end = len(raw) if end < 0 else end
        try:
            line = raw[pos:end].decode("utf-8-sig" if pos == 0 else "utf-8").strip()
        except UnicodeDecodeError as e:
            raise _not_utf8(path, raw, pos + e.start) from None
        no, pos = no + 1, end + 1
        if not line:
            continue
        if line.startswith("#"):
            if "=" in line:
                key, value = _parse_meta(line[1:])
                meta[key], where[key] = value, no
            continue
        header_no, header = no, line
        break
    if header_no is None:
        raise ValueError(f"{path}: no header line (e.g. 'strain [-], stress [MPa]').")
    where["header"] = header_no
    names, factors, units, written = [], [], {}, []
    delimiter = _delimiter(header)
    for entry in header.split(delimiter):
        m = _HEADER.match(entry)
        if m is None:
            raise ValueError(
                f"{path}, line {header_no}: header entry {entry.strip()!r} needs a name "
                "and a unit in brackets, e.g. 'stress [MPa]' ('[-]' if dimensionless)."
            )
        name, unit = m.group(1), m.group(2)
        if name in units:
            raise ValueError(f"{path}, line {header_no}: column {name!r} appears twice.")
        factors.append(_unit_factor(unit, f"{path}, line {header_no}"))
        names.append(name)
        written.append(unit)
        units[name] = SI_UNIT[unit]
        if dimensions and name in dimensions:
            check_dimension(f"{path}, line {header_no}", name, unit, dimensions[name])
    missing = [c for c in required if c not in units]
    if missing:
        raise ValueError(
            f"{path}, line {header_no}: missing column(s) {missing}; the header has "
            f"{names}."
        )
    table = _parse_fast(path, header_no, len(names), delimiter, raw, pos)
    if table is not None:
        row_lines = _row_lines(path, raw, pos, header_no + 1, table.shape[0])
    else:
        lines = _decode(path, raw).splitlines()[header_no:]
        table, row_lines = _parse_rows(path, lines, header_no + 1, names, delimiter)
    if table.shape[0] < 2:
        raise ValueError(f"{path}: needs at least two data rows, found {table.shape[0]}.")
    raw = table
    table = table * np.asarray(factors)
    columns = {n: table[:, i] for i, n in enumerate(names)}
    for name in (names[:1] if monotone is None else monotone):
        if name not in columns:
            raise ValueError(f"{path}: monotone column {name!r} is not in {names}.")
        bad = np.nonzero(np.diff(columns[name]) <= 0)[0]
        if bad.size:
            i, k = int(bad[0]) + 1, names.index(name)
            raise ValueError(
                f"{path}, line {row_lines[i]}: column {name!r} must increase, got "
                f"{float(raw[i, k])!r} after {float(raw[i - 1, k])!r}."
            )
    return Curve(columns=columns, units=units, meta=meta, path=path, lines=where,
                 row_lines=row_lines, file_units=dict(zip(names, written, strict=True)))


def save_curve(path, columns: dict, *, units: dict, meta: dict | None = None) -> None:
    """Write a curve CSV that `load_curve` reads back (values as given, full precision).

    **Arguments:** `path`; `columns` name -> 1-D array (equal lengths); `units` name ->
    unit string of `UNITS`; `meta` optional `{key: value}` written as `# key = value`.

    **Raises:** `ValueError` for unequal lengths, a missing or unknown unit.
    """
    names = list(columns)
    arrays = [np.asarray(columns[n], dtype=float).reshape(-1) for n in names]
    if len({a.size for a in arrays}) != 1:
        raise ValueError("save_curve: all columns need the same length.")
    for n in names:
        if n not in units:
            raise ValueError(f"save_curve: no unit for column {n!r}.")
        _unit_factor(units[n], "save_curve")
    with open(os.fspath(path), "w", encoding="utf-8") as fh:
        for key, value in (meta or {}).items():
            fh.write(f"# {key} = {value}\n")
        fh.write(", ".join(f"{n} [{units[n]}]" for n in names) + "\n")
        for row in np.stack(arrays, axis=1):
            fh.write(", ".join(repr(float(v)) for v in row) + "\n")


# ----------------------------------------------------------------- checks of a record
# The ready-made fits (`_models.py`) take a `Curve` or a plain mapping of arrays; these
# checks run before any array reaches JAX, and name the file and line where there is one.


def _origin(data, name: str, i: int | None = None) -> str:
    path = getattr(data, "path", None)
    if path is None:
        return f"column {name!r}" + ("" if i is None else f" (index {i})") + " of the data"
    line = data.row_line(i) if i is not None and isinstance(data, Curve) else None
    return f"{path}" + ("" if line is None else f", line {line}") + f", column {name!r}"


def record_column(data, names, what: str, dimension=None) -> np.ndarray:
    """The first of `names` in `data` as a finite 1-D float64 array of >= 2 samples.

    **Arguments:** `data` a `Curve` or a mapping of arrays (SI units); `names` the
    accepted column names; `what` the reader, for messages; `dimension` the dimension
    the column's unit must have (`"time"`, `"length"`, ... of `DIMENSION`, or a tuple
    of them), checked for a `Curve` (a mapping carries no units).

    **Raises:** `ValueError` naming the column (and file and line for a `Curve`) when
    none is present, its unit has another dimension, or the column is not 1-D, has
    fewer than two samples or holds a NaN/inf.
    """
    for name in names:
        if name in data:
            break
    else:
        have = data.names if isinstance(data, Curve) else sorted(data)
        raise ValueError(f"{what} needs a column named one of {list(names)}; found {have}.")
    if dimension is not None and isinstance(data, Curve):
        line = data.lines.get("header")
        check_dimension(f"{what}: {data.path}" + ("" if line is None else f", line {line}"),
                        name, data.file_units.get(name, data.units[name]), dimension)
    try:
        values = np.asarray(data[name], dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: {_origin(data, name)} is not numeric.") from None
    if values.ndim != 1:
        raise ValueError(
            f"{what}: {_origin(data, name)} must be 1-D (one value per sample), got shape "
            f"{values.shape}."
        )
    if values.size < 2:
        raise ValueError(
            f"{what}: {_origin(data, name)} has {values.size} value(s); a fit needs at "
            "least two samples."
        )
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{what}: {_origin(data, name, i)} is {values[i]} ({bad.size} non-finite "
            "value(s)); remove those samples or replace them with measured numbers."
        )
    return values


def check_lengths(data, what: str, **columns) -> None:
    """`ValueError` unless every column of `columns` (name -> array) has one length."""
    sizes = {name: np.size(v) for name, v in columns.items()}
    if len(set(sizes.values())) > 1:
        listed = ", ".join(f"{n!r} {k}" for n, k in sizes.items())
        where = getattr(data, "path", None) or "the data"
        raise ValueError(
            f"{what}: the columns of {where} differ in length ({listed} values); give "
            "every column one value per sample."
        )


def record_freq(data, freq=None) -> float:
    """The forcing frequency (Hz): `freq`, else the `# freq = ... Hz` line of a `Curve`.

    **Raises:** `ValueError` when neither is given, or the value is not a finite
    frequency > 0, naming the file and line of a bad `# freq` line.
    """
    path = getattr(data, "path", None)
    if freq is None:
        meta = getattr(data, "meta", {})
        if "freq" not in meta:
            where = f" above the header of {path}" if path else " above the header of the file"
            raise ValueError(
                "the string fit needs the forcing frequency: pass --freq HZ on the command "
                f"line (freq= in Python) or add a line '# freq = 1.5 Hz'{where}."
            )
        freq, line = meta["freq"], data.lines.get("freq")
        if not isinstance(freq, float) or not (math.isfinite(freq) and freq > 0):
            raise ValueError(
                f"{path}, line {line}: freq = {freq!r} is not a frequency > 0 with a unit; "
                "write e.g. '# freq = 1.5 Hz' (or pass --freq HZ)."
            )
        return freq
    try:
        value = float(freq)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ValueError(
            f"the forcing frequency must be a finite number > 0 (Hz), got {freq!r}; pass "
            "--freq HZ on the command line (freq= in Python)."
        )
    return value
