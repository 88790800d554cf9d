"""The numeric difference between two sets of boards: a regeneration against the committed one.

    .venv/bin/python benchmarks/board_diff.py OLD_REPORTS NEW_REPORTS [--rename OLD=NEW ...]

Every ``<board>/leaderboard.csv`` present in both folders is read; rows are matched by controller and source,
columns by header (``--rename`` maps a header of the old boards to its new spelling). For every numeric column
the largest absolute difference over the matched rows is printed, per board and per row; rows or columns on
one side only are listed. Provenance columns (commit, platform, versions, config hash) are not compared: they
name the code and the machine, not a figure.

Exit status 1 when a figure differs by more than ``--tol`` (default 1e-12), unless the row is named by
``--learned`` (its figures are then held to ``--learned-tol``, the cross-CPU spread of a learned policy).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

PROVENANCE = {"Config Hash", "Versions", "Platform", "Git Commit", "Status", "Protocol", "Seeds", "Rank"}
KEY = ["Controller", "Source"]


def _boards(root: Path) -> dict[str, Path]:
    return {str(p.parent.relative_to(root)): p for p in sorted(root.glob("*/leaderboard.csv"))}


def _numeric(frame: pd.DataFrame) -> pd.DataFrame:
    out = frame.drop(columns=[c for c in frame.columns if c in PROVENANCE or c in KEY])
    out = out.replace({"True": 1.0, "False": 0.0, True: 1.0, False: 0.0})
    return out.apply(pd.to_numeric, errors="coerce").astype(float)


def diff_board(old: pd.DataFrame, new: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """Largest absolute difference per matched row and column; notes on what matched on one side only."""
    notes: list[str] = []
    old_keys = set(map(tuple, old[KEY].astype(str).values))
    new_keys = set(map(tuple, new[KEY].astype(str).values))
    for k in sorted(old_keys - new_keys):
        notes.append(f"row only in old: {k}")
    for k in sorted(new_keys - old_keys):
        notes.append(f"row only in new: {k}")
    old_i = old.assign(_k=old[KEY].astype(str).agg("|".join, axis=1)).set_index("_k")
    new_i = new.assign(_k=new[KEY].astype(str).agg("|".join, axis=1)).set_index("_k")
    rows = old_i.index.intersection(new_i.index)
    a, b = _numeric(old_i.loc[rows]), _numeric(new_i.loc[rows])
    for c in sorted(set(a.columns) ^ set(b.columns)):
        notes.append(f"column only in {'old' if c in a.columns else 'new'}: {c}")
    cols = [c for c in a.columns if c in b.columns]
    both_nan = a[cols].isna() & b[cols].isna()
    one_nan = a[cols].isna() ^ b[cols].isna()
    d = (a[cols] - b[cols]).abs().mask(both_nan, 0.0).mask(one_nan, np.inf)
    return d, notes


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--rename", action="append", default=[], help="OLD=NEW header of the old boards")
    ap.add_argument("--tol", type=float, default=1e-12)
    ap.add_argument("--learned", action="append", default=[], help="controller held to --learned-tol")
    ap.add_argument("--learned-tol", type=float, default=1e-12)
    args = ap.parse_args(argv)
    rename = dict(r.split("=", 1) for r in args.rename)
    old_boards, new_boards = _boards(args.old), _boards(args.new)
    bad = 0
    for name in sorted(set(old_boards) | set(new_boards)):
        if name not in old_boards or name not in new_boards:
            print(f"{name}: only in {'old' if name in old_boards else 'new'}")
            continue
        old = pd.read_csv(old_boards[name]).rename(columns=rename)
        new = pd.read_csv(new_boards[name])
        d, notes = diff_board(old, new)
        worst = float(np.nanmax(d.to_numpy())) if d.size else 0.0
        print(f"{name}: {len(d)} rows matched, {d.shape[1]} numeric columns, largest |difference| {worst:.3g}")
        for note in notes:
            print(f"  {note}")
        for key, row in d.iterrows():
            controller = str(key).split("|", 1)[0]
            tol = args.learned_tol if controller in args.learned else args.tol
            m = float(row.max()) if len(row) else 0.0
            if m > 0:
                flag = "  OVER" if m > tol else ""
                print(f"  {key}: {m:.3g} in {row.idxmax()}{flag}")
            bad += m > tol
    print("identical within tolerance" if not bad else f"{bad} rows over tolerance")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
