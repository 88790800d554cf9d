"""The calibration table of the v2 boards: each entry's official-grid final against its resampled held-out final.

Reads ``REPORTS/<system>/records.json`` (written by ``make compare`` with ``--resampled-seeds``) and prints one
markdown row per computed entry: the official final over the board's seeds (the tuning seeds 0-4), the resampled
final over the held-out seeds with its stratified bootstrap interval, the drop, whether the entry is marked as
tuned to the grid's points (a drop larger than the resampled interval's half-width) and the sub-score that falls
most (official mean over the seeds minus resampled mean). Nothing is simulated. Run:
``python benchmarks/calibration_table.py reports``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from workbench.bootstrap import stratified_interval
from workbench.leaderboard import resampled_units, seed_finals
from workbench.records import BoardRecord
from workbench.scores import final_score

SUB_SCORES = ("model", "measurement_noise", "torque_noise", "responsiveness", "delay", "perturbation")
HEADER = ("| system | entry | official final (seeds) | resampled final [95 %] (seeds) | drop | tuned to the grid's "
          "points | falling sub-score (official -> resampled) |\n|---|---|---|---|---|---|---|")  # fmt: skip


def _mean(values: list[float]) -> float:
    return sum(values) / len(values) if values else math.nan


def calibration_row(record: BoardRecord) -> dict[str, Any] | None:
    """The figures of one record's row (None for a record without the resampled grid)."""
    units = resampled_units(record)
    if units is None:
        return None
    perf = float(record.figure("performance").get("score", math.nan))
    rob = stratified_interval(units)
    official = _mean(list(seed_finals(record).values()))
    resampled = final_score(perf, rob.estimate)
    half = (final_score(perf, rob.high) - final_score(perf, rob.low)) / 2
    held_out = sorted(record.figure("resampled")["success"], key=int)
    drops = {}
    for name in SUB_SCORES:  # a test's pooled units' mean is the mean of its per-seed sub-scores (equal counts)
        before = _mean([s[name] for s in record.robustness_seeds.values()])
        after = float(units[name].mean())
        drops[name] = (before - after, before, after)
    falling = max(drops, key=lambda n: drops[n][0])
    return {"entry": record.controller, "official": official, "seeds": " ".join(map(str, record.seeds)),
            "resampled": resampled, "low": final_score(perf, rob.low), "high": final_score(perf, rob.high),
            "held_out": " ".join(held_out), "drop": official - resampled,
            "tuned": official - resampled > half, "falling": (falling, *drops[falling][1:])}  # fmt: skip


def main(reports: Path) -> str:
    lines = [HEADER]
    for system in ("acrobot", "pendubot"):
        path = reports / system / "records.json"
        if not path.is_file():
            continue
        records = [BoardRecord.from_json(r) for r in json.loads(path.read_text())]
        rows = [row for r in records if r.ok and r.source == "workbench" if (row := calibration_row(r))]
        for row in sorted(rows, key=lambda r: -r["official"]):
            name, before, after = row["falling"]
            falling = f"{name} ({before:.3f} -> {after:.3f})" if before > after else "none"
            lines.append(
                f"| {system} | `{row['entry']}` | {row['official']:.3f} ({row['seeds']}) | {row['resampled']:.3f} "
                f"[{row['low']:.3f}, {row['high']:.3f}] ({row['held_out']}) | {row['drop']:+.3f} | "
                f"{'**yes**' if row['tuned'] else 'no'} | {falling} |"
            )
    return "\n".join(lines)


if __name__ == "__main__":
    print(main(Path(sys.argv[1] if len(sys.argv) > 1 else "reports")))
