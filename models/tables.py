"""Numeric CSV tables with a header: checked reading and atomic writing (``.gz`` compresses).

Shared by the official trajectory formats of ``controllers`` (references with gains) and ``workbench``
(simulated trajectories), so that both report bad files the same way: the file and what was wrong.
"""

from __future__ import annotations

import gzip
import io
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from workbench.models.errors import DataFormatError

__all__ = ["atomic_write", "read_table", "write_table"]


def read_table(path: str | os.PathLike[str], columns: Sequence[str], *, n_rows: int | None = None,
               what: str = "table") -> np.ndarray:  # fmt: skip
    """The named ``columns`` of a CSV file as floats, shape (rows, len(columns)); extra columns are ignored.

    Raises
    ------
    DataFormatError
        Missing file or columns, a wrong row count (when ``n_rows`` is given), non-numeric or non-finite
        values; the message names the file, the first bad value's column and row.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(f"{path}: no such {what} file")
    try:
        frame = pd.read_csv(path, skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError) as exc:
        raise DataFormatError(f"{path}: not a readable CSV file ({exc})") from exc
    frame.columns = [str(c).strip() for c in frame.columns]
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise DataFormatError(
            f"{path}: missing column(s) {', '.join(missing)}; expected the header {','.join(columns)}"
        )
    if n_rows is not None and len(frame) != n_rows:
        raise DataFormatError(f"{path}: expected {n_rows} rows (10 s at dt 0.002), found {len(frame)}")
    try:
        table = frame[list(columns)].to_numpy(dtype=float)
    except ValueError as exc:
        raise DataFormatError(f"{path}: non-numeric value ({exc})") from exc
    bad = ~np.isfinite(table)
    if bad.any():
        row, col = map(int, np.argwhere(bad)[0])
        raise DataFormatError(
            f"{path}: {int(bad.sum())} non-finite value(s), the first in column {columns[col]} at data row "
            f"{row + 1} (value {table[row, col]!r})"
        )
    if table.shape[0] > 1 and not np.all(np.diff(table[:, 0]) > 0):
        raise DataFormatError(f"{path}: the first column ({columns[0]}) must be strictly increasing")
    return table


def write_table(path: str | os.PathLike[str], table: np.ndarray, columns: Sequence[str], *, fmt: str) -> Path:
    """Write ``table`` (rows, len(columns)) with a header line; atomic (temporary file, then rename)."""
    path = Path(path)
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=",".join(columns), comments="", fmt=fmt)
    data = buf.getvalue().encode()
    if path.suffix == ".gz":
        data = gzip.compress(data, mtime=0)
    return atomic_write(path, data)


def atomic_write(path: str | os.PathLike[str], data: bytes | str) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename: readers never see half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "wb") as fh:
        fh.write(data.encode() if isinstance(data, str) else data)
    os.chmod(tmp, 0o644)  # mkstemp creates 0600; reports and trajectories are meant to be read
    os.replace(tmp, path)
    return path
