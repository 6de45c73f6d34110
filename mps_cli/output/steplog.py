"""The per-step CSV files of a run (forces_<name>.csv of the bodies, probes.csv): a header line of column names,
then one row of numbers per step, the time first.

They are appended as the steps go and flushed at every snapshot; a resumed run keeps the rows up to the snapshot it
resumes from (:func:`rows_until`) and a reader skips a row cut off by a kill (:func:`read_columns`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def rows_until(path: Path, t_last: float, columns: tuple[str, ...]) -> list[str]:
    """The header and the complete rows of a step file with t <= t_last (s), as lines."""
    lines = Path(path).read_text().splitlines(keepends=True)
    keep = [",".join(columns) + "\n"]
    for line in lines[1:]:
        parts = line.rstrip("\n").split(",")
        if not line.endswith("\n") or len(parts) != len(columns):
            break
        try:
            t = float(parts[0])
        except ValueError:
            break
        if t > t_last:
            break
        keep.append(line)
    return keep


def read_columns(lines: list[str], columns: list[str]) -> dict[str, np.ndarray]:
    """{column: (rows,) array} of the data lines (the header left out); a line of the wrong length or with a word
    that is not a number (a row cut off mid-line) is skipped."""
    rows = []
    for line in lines:
        parts = line.split(",")
        if len(parts) != len(columns):
            continue
        try:
            rows.append([float(x) for x in parts])
        except ValueError:
            continue
    arr = np.array(rows, dtype=np.float64).reshape(-1, len(columns))
    return {c: arr[:, k] for k, c in enumerate(columns)}
