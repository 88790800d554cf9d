"""The CSV logs of training runs (``evaluations.csv``, ``generations.csv``): read them, append a row; save their
curves so that a reader never sees a half-written PNG."""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["append_row", "read_rows", "rewrite_log", "save_figure", "upgrade_log"]


def read_rows(path: Path) -> list[dict[str, float]]:
    """Every row of a run log as floats (an empty list when the file does not exist yet)."""
    if not path.is_file():
        return []
    with path.open() as fh:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def append_row(path: Path, fields: Sequence[str], row: Mapping[str, Any]) -> None:
    """Append ``row`` (its ``fields``, in that order) to the log, writing the header first if it is new."""
    new = not path.exists()
    with path.open("a", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(fields))
        if new:
            writer.writeheader()
        writer.writerow({k: row[k] for k in fields})


def upgrade_log(path: Path, fields: Sequence[str], defaults: Mapping[str, float]) -> list[dict[str, float]]:
    """The rows of a log, first rewritten (atomically) with ``fields`` if an older version wrote other columns.

    A column the old file lacks gets its value from ``defaults`` (NaN if absent there); columns no longer in
    ``fields`` are dropped.
    """
    rows = read_rows(path)
    header = path.read_text().partition("\n")[0].split(",") if path.is_file() else list(fields)
    if header != list(fields):
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.unlink(missing_ok=True)
        for row in rows:
            append_row(tmp, fields, {k: row.get(k, defaults.get(k, float("nan"))) for k in fields})
        os.replace(tmp, path)
        rows = read_rows(path)
    return rows


def rewrite_log(path: Path, fields: Sequence[str], rows: Sequence[Mapping[str, float]]) -> list[dict[str, float]]:
    """Replace a log with ``rows`` (atomically), e.g. without the rows a resumed run repeats; returns them."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.unlink(missing_ok=True)
    tmp.write_text(",".join(fields) + "\n")
    for row in rows:
        append_row(tmp, fields, {k: row[k] for k in fields})
    os.replace(tmp, path)
    return read_rows(path)


def save_figure(fig: Any, path: Path, *, dpi: int = 110) -> None:
    """Write a matplotlib figure to ``path`` through a temporary file (atomic replace) and close it."""
    import matplotlib.pyplot as plt

    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    os.replace(tmp, path)
