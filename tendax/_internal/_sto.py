"""OpenSim's `.sto`/`.mot` tables: `read_sto`, `write_sto` (public in `tendax.mtu`).

The format (OpenSim's `Storage` and `STOFileAdapter`): header lines, `endheader`, a
tab-separated line of column labels starting with `time`, then one row of numbers per
time. Version 1 headers (`name`, `version=1`, `nRows=`, `nColumns=`, `inDegrees=`) and
version 2/3 headers (`key=value` lines, `OpenSimVersion=...`) both end at `endheader`;
very old `.mot` files (a name line, `nRows`, `nColumns`, no version) too.

Column labels come in three styles, all resolved by `StoTable.muscle_column`:
path-style (`/forceset/soleus_r/activation`, OpenSim 4 states and outputs), dotted
(`soleus_r.activation`, older files) and bare muscle names (MuscleAnalysis's
`*_Length.sto`, CMC/static-optimisation controls: one column per muscle).

Values are returned as written: `inDegrees=yes` marks rotational coordinates in
degrees (`StoTable.in_degrees`), which tendax does not convert, since a table does not
say which columns are rotations. Muscle lengths are in m, activations and excitations
in [0, 1].
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np


@dataclasses.dataclass(frozen=True)
class StoTable:
    """An OpenSim `.sto`/`.mot` table read by `read_sto`."""

    time: np.ndarray
    """Times (s), shape `(n,)`."""
    labels: tuple
    """Column labels after `time`, as written."""
    data: np.ndarray
    """Values, shape `(n, len(labels))`, as written (see `in_degrees`)."""
    header: dict
    """The `key=value` lines of the header (strings); `name` for a version-1 name line."""
    path: str = ""
    """The file read."""

    @property
    def in_degrees(self) -> bool:
        """The header's `inDegrees=yes`: rotational coordinates are in degrees."""
        return str(self.header.get("inDegrees", "no")).strip().lower() == "yes"

    def column(self, label: str) -> np.ndarray:
        """The column `label`, shape `(n,)`.

        **Raises:** `ValueError` naming the labels there are.
        """
        if label not in self.labels:
            raise ValueError(f"{self.path}: no column {label!r}; the columns are: "
                             f"{', '.join(self.labels[:12])}"
                             + (", ..." if len(self.labels) > 12 else "") + ".")
        return self.data[:, self.labels.index(label)]

    def muscle_column(self, muscle: str, quantity: str | None = None) -> np.ndarray:
        """The column of `quantity` of `muscle`, in any label style.

        `quantity=None`: a bare muscle-name column (`soleus_r`, as MuscleAnalysis writes
        lengths and CMC writes controls), else `/forceset/<muscle>/<quantity>`, any
        `/.../<muscle>/<quantity>`, `<muscle>.<quantity>` or `<muscle>|<quantity>`.

        **Raises:** `ValueError` naming the muscles the table has, when none matches.
        """
        if quantity is None:
            candidates = [muscle, f"/forceset/{muscle}"]
        else:
            candidates = [f"/forceset/{muscle}/{quantity}", f"{muscle}.{quantity}",
                          f"{muscle}|{quantity}"]
        for label in candidates:
            if label in self.labels:
                return self.column(label)
        if quantity is not None:
            ends = [lb for lb in self.labels if lb.endswith(f"/{muscle}/{quantity}")]
            if len(ends) == 1:
                return self.column(ends[0])
        raise ValueError(
            f"{self.path}: no column for muscle {muscle!r}"
            + ("" if quantity is None else f" and {quantity!r}")
            + f" (tried {', '.join(candidates)}); the muscles named in this table: "
            + (", ".join(self.muscles()) or "none") + ".")

    def muscles(self) -> tuple:
        """The muscle names its labels mention (path-style `/forceset/<m>/...`, dotted
        `<m>.<q>`, or bare names), in order of first appearance."""
        names = []
        for label in self.labels:
            if label.startswith("/forceset/"):
                name = label.split("/")[2]
            elif "." in label:
                name = label.split(".")[0]
            elif "|" in label:
                name = label.split("|")[0]
            else:
                name = label
            if name not in names:
                names.append(name)
        return tuple(names)


def read_sto(path) -> StoTable:
    """Read an OpenSim `.sto` or `.mot` file (header versions 1-3) into a `StoTable`.

    **Raises:** `ValueError` naming the file and line for a missing file, a header
    without `endheader`, a first column that is not `time`, a row with the wrong number
    of values or a value that is not a number, times that decrease.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file.")
    with open(path, encoding="utf-8-sig") as f:
        lines = f.read().splitlines()
    header = {}
    try:
        end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    except StopIteration:
        raise ValueError(f"{path}: not an OpenSim table: no 'endheader' line (a .sto/.mot "
                         "file has header lines, then endheader, then the column "
                         "labels).") from None
    for i, line in enumerate(lines[:end]):
        key, sep, value = line.partition("=")
        if sep:
            header[key.strip()] = value.strip()
        elif i == 0 and line.strip():
            header["name"] = line.strip()
    k = end + 1
    while k < len(lines) and not lines[k].strip():
        k += 1
    if k >= len(lines):
        raise ValueError(f"{path}: no column labels after endheader.")
    labels = [s.strip() for s in lines[k].split("\t")] if "\t" in lines[k] else lines[k].split()
    if labels[0].lower() != "time":
        raise ValueError(f"{path}, line {k + 1}: the first column must be 'time', got "
                         f"{labels[0]!r}.")
    rows = []
    for j, line in enumerate(lines[k + 1:], start=k + 2):
        if not line.strip():
            continue
        fields = line.split()
        if len(fields) != len(labels):
            raise ValueError(f"{path}, line {j}: {len(fields)} values for {len(labels)} "
                             "columns.")
        try:
            rows.append([float(x) for x in fields])
        except ValueError:
            bad = next(x for x in fields if not _is_number(x))
            raise ValueError(f"{path}, line {j}: {bad!r} is not a number.") from None
    values = np.asarray(rows, dtype=np.float64).reshape(-1, len(labels))
    time = values[:, 0]
    if np.any(np.diff(time) < 0):
        j = int(np.argmax(np.diff(time) < 0))
        raise ValueError(f"{path}: time decreases after row {j + 1} ({time[j]:g} -> "
                         f"{time[j + 1]:g} s).")
    return StoTable(time=time, labels=tuple(labels[1:]), data=values[:, 1:], header=header,
                    path=path)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def write_sto(path, time, columns: dict, *, name: str = "tendax", in_degrees: bool = False,
              header: dict | None = None) -> str:
    """Write a version-1 OpenSim `.sto` table (read by OpenSim's `Storage` and
    `TimeSeriesTable`): `time` (s) and one column per entry of `columns`.

    **Arguments:**

    - `path`: the file to write.
    - `time`: times (s), shape `(n,)`, non-decreasing.
    - `columns`: label -> values of shape `(n,)` (e.g. `/forceset/soleus/tendon_force`).
    - `name`: the table's name line; `in_degrees`: the `inDegrees` flag.
    - `header`: more `key=value` header lines (strings or numbers).

    **Returns:** `path` as a string.

    **Raises:** `ValueError` for a column of another length than `time`, a label with a
    tab or a line break, or no columns.
    """
    path = os.fspath(path)
    t = np.asarray(time, dtype=np.float64).reshape(-1)
    if not columns:
        raise ValueError("write_sto needs at least one column.")
    cols = {}
    for label, values in columns.items():
        v = np.asarray(values, dtype=np.float64).reshape(-1)
        if v.shape != t.shape:
            raise ValueError(f"column {label!r} has {v.size} values for {t.size} times.")
        if any(c in label for c in "\t\n\r"):
            raise ValueError(f"column label {label!r} contains a tab or line break.")
        cols[label] = v
    data = np.column_stack([t, *cols.values()])
    lines = [name, "version=1", f"nRows={t.size}", f"nColumns={data.shape[1]}",
             f"inDegrees={'yes' if in_degrees else 'no'}"]
    lines += [f"{k}={v}" for k, v in (header or {}).items()]
    lines += ["endheader", "\t".join(["time", *cols])]
    lines += ["\t".join(f"{x:.17g}" for x in row) for row in data]
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    return path
