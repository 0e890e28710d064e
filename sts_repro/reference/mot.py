"""The OpenSim motion file format: ``.mot`` / ``.sto`` text, parsed without units.

An OpenSim motion ("Coordinates") file is a text header ending with a line
``endheader``, holding ``key=value`` lines among which ``inDegrees=yes|no``; then one
line of column names (tab or space separated, one of them ``time``), then one row of
numbers per sample. What the columns mean is :mod:`~sts_repro.reference.opensim`'s.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sts_repro.reference.io import ReferenceDataError


@dataclass(frozen=True)
class MotFile:
    """The parsed contents of a ``.mot`` file (values as written, no unit conversion)."""

    path: Path
    header: dict[str, str]
    columns: tuple[str, ...]
    data: np.ndarray  # (rows, columns) float
    first_data_line: int  # 1-based file line of data row 0, for error messages

    @property
    def in_degrees(self) -> bool | None:
        """``inDegrees`` of the header; None when the header does not say."""
        value = self.header.get("indegrees")
        if value is None:
            return None
        value = value.strip().lower()
        if value not in ("yes", "no"):
            raise ReferenceDataError(f"{self.path}: inDegrees={value!r}, expected yes or no")
        return value == "yes"

    def column(self, name: str) -> np.ndarray:
        """The values of column ``name``; a missing column is named in the error."""
        try:
            idx = self.columns.index(name)
        except ValueError:
            raise ReferenceDataError(f"{self.path}: missing column {name!r}") from None
        return self.data[:, idx]

    def line_of_row(self, row: int) -> int:
        return self.first_data_line + row


def read_mot(path: str | Path) -> MotFile:
    """Parse an OpenSim ``.mot`` / ``.sto`` file: header, column names, numeric rows.

    Checks the structure only (``endheader``, a column line with ``time``, a numeric
    value for every column of every row, time strictly increasing); the values of the
    joint columns are checked by :func:`load_mot_kinematics`.
    """
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise ReferenceDataError(f"{path}: cannot read ({exc.strerror})") from exc
    end = next((i for i, line in enumerate(lines) if line.strip().lower() == "endheader"), None)
    if end is None:
        raise ReferenceDataError(f"{path}: no 'endheader' line ending the header")
    header: dict[str, str] = {}
    for line in lines[:end]:
        if "=" in line:
            key, value = line.split("=", 1)
            header[key.strip().lower()] = value.strip()
    body = [(i, line) for i, line in enumerate(lines[end + 1 :], start=end + 2) if line.strip()]
    if not body:
        raise ReferenceDataError(f"{path}: no column names after 'endheader'")
    columns = tuple(body[0][1].split())
    if "time" not in columns:
        raise ReferenceDataError(f"{path}: missing column 'time'")
    rows = body[1:]
    if not rows:
        raise ReferenceDataError(f"{path}: no data rows after the column names")
    data = np.empty((len(rows), len(columns)))
    for r, (lineno, line) in enumerate(rows):
        fields = line.split()
        if len(fields) != len(columns):
            raise ReferenceDataError(
                f"{path}: line {lineno} has {len(fields)} values, expected {len(columns)}"
            )
        try:
            data[r] = [float(v) for v in fields]
        except ValueError:
            bad = next(j for j, v in enumerate(fields) if not _is_float(v))
            raise ReferenceDataError(
                f"{path}: line {lineno}, column {columns[bad]!r}: {fields[bad]!r} is not a number"
            ) from None
    mot = MotFile(path, header, columns, data, first_data_line=rows[0][0])
    t = mot.column("time")
    check_finite(mot, "time", t)
    steps = np.diff(t)
    if np.any(steps <= 0):
        r = int(np.argmax(steps <= 0)) + 1
        raise ReferenceDataError(
            f"{path}: time is not strictly increasing at line {mot.line_of_row(r)} "
            f"({t[r - 1]:g} s then {t[r]:g} s)"
        )
    return mot


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def check_finite(mot: MotFile, name: str, values: np.ndarray) -> None:
    bad = ~np.isfinite(values)
    if np.any(bad):
        r = int(np.argmax(bad))
        raise ReferenceDataError(
            f"{mot.path}: {values[r]} in column {name!r} at line {mot.line_of_row(r)} "
            f"(data row {r + 1})"
        )
