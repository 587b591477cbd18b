"""Measured curves as CSV files with named columns and units: `load_curve`, `save_curve`.

Format (one header line, then numbers; `#` lines before the header carry metadata):

    # freq = 1.5 Hz
    # source = synthetic, seed 0
    t [s], X1 [m], X2 [m]
    0.0, 0.0, 0.0
    ...

Every column needs a unit in brackets (`[-]` for a dimensionless one); values are
converted to SI on reading (`strain [%]`, `stress [MPa]`, `stiffness [N/mm]`, ...).
A metadata line `key = number unit` becomes `meta[key]` in SI, any other value a string.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re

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

_HEADER = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*[\[(]\s*([^\])]*?)\s*[\])]\s*$")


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


def _unit_factor(unit: str, where: str) -> float:
    if unit not in UNITS:
        raise ValueError(f"{where}: unknown unit {unit!r}; use one of {sorted(UNITS)}.")
    return UNITS[unit]


def _parse_meta(text: str, where: str):
    key, _, value = text.partition("=")
    key, value = key.strip(), value.strip()
    parts = value.split(None, 1)
    try:
        number = float(parts[0])
    except (ValueError, IndexError):
        return key, value
    if len(parts) == 2:
        return key, number * _unit_factor(parts[1].strip(), where)
    return key, number


def load_curve(path, *, required=(), monotone=None) -> Curve:
    """Read a curve from a CSV with named columns and units in the header.

    **Arguments:**

    - `path`: the CSV file (format in the module docstring).
    - `required`: column names that must be present.
    - `monotone`: names of columns that must strictly increase; default the first
      column (the independent variable: strain, force or time).

    **Returns:** a `Curve` with SI columns.

    **Raises:** `ValueError` naming the file and line for a missing file or header,
    a header entry without a unit, an unknown unit, a missing required column, a row
    with the wrong number of fields, a non-numeric value, a NaN or infinite value,
    a non-increasing monotone column, or fewer than two data rows.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file.")
    with open(path, encoding="utf-8") as fh:
        lines = fh.read().splitlines()
    meta, header_no = {}, None
    for no, line in enumerate(lines, start=1):
        text = line.strip()
        if not text:
            continue
        if text.startswith("#"):
            if "=" in text:
                key, value = _parse_meta(text[1:], f"{path}, line {no}")
                meta[key] = value
            continue
        header_no = no
        break
    if header_no is None:
        raise ValueError(f"{path}: no header line (e.g. 'strain [-], stress [MPa]').")
    names, factors, units = [], [], {}
    for entry in lines[header_no - 1].split(","):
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
        units[name] = SI_UNIT[unit]
    missing = [c for c in required if c not in units]
    if missing:
        raise ValueError(
            f"{path}, line {header_no}: missing column(s) {missing}; the header has "
            f"{names}."
        )
    rows, row_lines = [], []
    for no in range(header_no + 1, len(lines) + 1):
        text = lines[no - 1].strip()
        if not text or text.startswith("#"):
            continue
        fields = [f.strip() for f in text.split(",")]
        if len(fields) != len(names):
            raise ValueError(
                f"{path}, line {no}: {len(fields)} fields, the header has {len(names)}."
            )
        row = []
        for name, field in zip(names, fields, strict=True):
            try:
                value = float(field)
            except ValueError:
                raise ValueError(
                    f"{path}, line {no}, column {name!r}: {field!r} is not a number."
                ) from None
            if not math.isfinite(value):
                raise ValueError(f"{path}, line {no}, column {name!r}: value is {field}.")
            row.append(value)
        rows.append(row)
        row_lines.append(no)
    if len(rows) < 2:
        raise ValueError(f"{path}: needs at least two data rows, found {len(rows)}.")
    table = np.asarray(rows, dtype=float) * np.asarray(factors)
    columns = {n: table[:, i] for i, n in enumerate(names)}
    for name in (names[:1] if monotone is None else monotone):
        if name not in columns:
            raise ValueError(f"{path}: monotone column {name!r} is not in {names}.")
        bad = np.nonzero(np.diff(columns[name]) <= 0)[0]
        if bad.size:
            i = int(bad[0]) + 1
            raise ValueError(
                f"{path}, line {row_lines[i]}: column {name!r} must increase, got "
                f"{rows[i][names.index(name)]!r} after {rows[i - 1][names.index(name)]!r}."
            )
    return Curve(columns=columns, units=units, meta=meta, path=path)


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
