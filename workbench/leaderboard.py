"""The leaderboard table: one row per controller from the compare results, official column names.

Pure functions of result records (dicts written by `workbench.comparison`); the markdown is rendered from the
same DataFrame as the CSV.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import pandas as pd

from workbench.scores import final_score

__all__ = ["COLUMNS", "leaderboard_frame", "to_markdown"]

PERFORMANCE_COLUMNS = {
    "success": "Swingup Success",
    "swingup_time": "Swingup Time [s]",
    "energy": "Energy [J]",
    "torque_cost": "Torque Cost [N²m²]",
    "torque_smoothness": "Torque Smoothness [Nm]",
    "velocity_cost": "Velocity Cost [m²/s²]",
    "score": "RealAI Score",
}
ROBUSTNESS_COLUMNS = {
    "model": "Model [%]",
    "measurement_noise": "Velocity Noise [%]",
    "torque_noise": "Torque Noise [%]",
    "responsiveness": "Torque Step Response [%]",
    "delay": "Time delay [%]",
    "perturbation": "Perturbations [%]",
    "overall": "Overall Robustness Score",
}
PROVENANCE_COLUMNS = ["Status", "Protocol", "Seed", "Plant Torque [Nm]", "Config Hash", "Versions", "Git Commit"]
COLUMNS = ["Rank", "Controller", *PERFORMANCE_COLUMNS.values(), *ROBUSTNESS_COLUMNS.values(), "Final Score",
           *PROVENANCE_COLUMNS]  # fmt: skip


def _row(record: dict[str, Any]) -> dict[str, Any]:
    perf = record.get("performance") or {}
    rob = record.get("robustness") or {}
    row: dict[str, Any] = {"Controller": record["controller"]}
    for key, name in PERFORMANCE_COLUMNS.items():
        row[name] = perf.get(key, math.nan)
    for key, name in ROBUSTNESS_COLUMNS.items():
        value = rob.get(key, math.nan)
        row[name] = 100.0 * value if key != "overall" and value is not None else value
    p, r = perf.get("score", math.nan), rob.get("overall", math.nan)
    row["Final Score"] = final_score(p, r) if record.get("status") == "ok" else math.nan
    row["Status"] = "ok" if record.get("status") == "ok" else f"failed: {record.get('error', '')}"
    row["Protocol"] = record.get("protocol", "")
    row["Seed"] = record.get("seed")
    row["Plant Torque [Nm]"] = record.get("plant_torque")
    row["Config Hash"] = record.get("key", "")[:12]
    row["Versions"] = " ".join(f"{k}={v}" for k, v in sorted((record.get("versions") or {}).items()))
    row["Git Commit"] = record.get("git_commit", "")
    return row


def leaderboard_frame(records: Sequence[dict[str, Any]]) -> pd.DataFrame:
    """Rows sorted by final score (then RealAI score, then name); failed controllers last, with the reason."""
    frame = pd.DataFrame([_row(r) for r in records])
    if frame.empty:
        return pd.DataFrame(columns=COLUMNS)
    frame = frame.sort_values(["Final Score", "RealAI Score", "Controller"], ascending=[False, False, True],
                              na_position="last", kind="mergesort").reset_index(drop=True)  # fmt: skip
    frame.insert(0, "Rank", range(1, len(frame) + 1))
    return frame[COLUMNS]


def to_markdown(frame: pd.DataFrame) -> str:
    """Markdown table with the official rounding: times, energy and costs 2 decimals, smoothness 3, scores 3,
    robustness percentages 1 decimal; provenance columns other than status and plant torque are left to the CSV."""
    shown = frame.drop(columns=["Protocol", "Seed", "Config Hash", "Versions", "Git Commit"])
    rounding = {
        "Swingup Time [s]": 2,
        "Energy [J]": 2,
        "Torque Cost [N²m²]": 2,
        "Torque Smoothness [Nm]": 3,
        "Velocity Cost [m²/s²]": 2,
        "RealAI Score": 3,
        "Overall Robustness Score": 3,
        "Final Score": 3,
    }
    rounding |= {name: 1 for key, name in ROBUSTNESS_COLUMNS.items() if key != "overall"}
    shown = shown.round(rounding)
    shown = shown.astype(object).where(shown.notna(), None)  # missing values print as "-"
    return shown.to_markdown(index=False, floatfmt="g", missingval="-") + "\n"
