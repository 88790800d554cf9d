"""The leaderboard table: one row per controller from the compare results, official column names.

Pure functions of result records (dicts written by `workbench.comparison`); the markdown is rendered from the
same DataFrame as the CSV.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import pandas as pd

from workbench.models.systems import CARTPOLE, DOUBLE_PENDULUM, PlantModel
from workbench.scores import final_score
from workbench.statistics import mean_interval, paired_test

if TYPE_CHECKING:
    from rich.table import Table

__all__ = [
    "BOUND_COLUMN",
    "CARTPOLE_BOUND_COLUMN",
    "CARTPOLE_COLUMNS",
    "CI_SUFFIX",
    "COLUMNS",
    "COMBINED_COLUMN",
    "INTERVAL_COLUMNS",
    "bound_column",
    "cartpole_leaderboard_frame",
    "cartpole_markdown",
    "interval_digits",
    "leaderboard_frame",
    "seed_finals",
    "seed_scores",
    "terminal_board",
    "to_markdown",
    "with_interval",
]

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


def bound_column(model: PlantModel) -> str:
    """The board's header of the control bound, in the model's control unit: ``Bound [Nm]``, ``Bound [N]``."""
    return f"Bound [{model.control_units[0]}]"


#: The control bound's header on the double pendulum's boards and on the cart-pole's.
BOUND_COLUMN, CARTPOLE_BOUND_COLUMN = bound_column(DOUBLE_PENDULUM), bound_column(CARTPOLE)
PROVENANCE_COLUMNS = ["Status", "Protocol", "Seeds", BOUND_COLUMN, "Config Hash", "Versions", "Platform",
                      "Git Commit"]  # fmt: skip
#: Our combined-disturbance test's successful runs [%] (`workbench.suites.v2.combined`, one seed; not official,
#: not part of the final score); empty for a record computed without it and for the published rows.
COMBINED_COLUMN = "Combined [%]"
#: The half-width of the 95 % confidence interval over seeds of a robustness column ``c`` is column ``c ±``.
CI_SUFFIX = " ±"
INTERVAL_COLUMNS = [*ROBUSTNESS_COLUMNS.values(), "Final Score"]
COLUMNS = ["Rank", "Controller", "Source", *PERFORMANCE_COLUMNS.values(),
           *[c for name in ROBUSTNESS_COLUMNS.values() for c in (name, name + CI_SUFFIX)],
           "Final Score", "Final Score" + CI_SUFFIX, "≈ Next", "Next p", COMBINED_COLUMN,
           *PROVENANCE_COLUMNS]  # fmt: skip


def seed_scores(record: dict[str, Any]) -> dict[int, dict[str, float]]:
    """The robustness scores of each seed of a computed record (seed -> sub-scores and overall)."""
    return {int(k): v for k, v in (record.get("robustness_seeds") or {}).items()}


def seed_finals(record: dict[str, Any]) -> dict[int, float]:
    """The final score of each seed: the (seed-free) RealAI score and that seed's overall robustness."""
    score = (record.get("performance") or {}).get("score", math.nan)
    return {seed: final_score(score, rob["overall"]) for seed, rob in seed_scores(record).items()}


def _robustness_cells(record: dict[str, Any]) -> dict[str, Any]:
    """Mean and half-width of each robustness column over the seeds (a published row: its value, no width)."""
    cells: dict[str, Any] = {}
    published = record.get("robustness_published")
    per_seed = seed_scores(record)
    for key, name in ROBUSTNESS_COLUMNS.items():
        scale = 1.0 if key == "overall" else 100.0
        if published is not None:
            cells[name], cells[name + CI_SUFFIX] = scale * published[key], math.nan
        else:
            interval = mean_interval([scale * rob[key] for rob in per_seed.values()])
            cells[name], cells[name + CI_SUFFIX] = interval.mean, interval.half_width
    return cells


def _row(record: dict[str, Any]) -> dict[str, Any]:
    perf = record.get("performance") or {}
    ok = record.get("status") == "ok"
    row: dict[str, Any] = {"Controller": record["controller"], "Source": record.get("source", "workbench")}
    for key, name in PERFORMANCE_COLUMNS.items():
        row[name] = perf.get(key, math.nan)
    row |= _robustness_cells(record)
    if record.get("robustness_published") is not None:
        final = final_score(perf["score"], record["robustness_published"]["overall"])
        row["Final Score"], row["Final Score" + CI_SUFFIX] = final, math.nan
    else:
        interval = mean_interval(list(seed_finals(record).values()))
        row["Final Score"], row["Final Score" + CI_SUFFIX] = (interval.mean, interval.half_width) if ok else (
            math.nan, math.nan)  # fmt: skip
    combined = (record.get("combined") or {}).get("success_fraction") if ok else None
    row[COMBINED_COLUMN] = 100.0 * combined if combined is not None else math.nan
    return row | _provenance_cells(record, BOUND_COLUMN, record.get("bound"), "published")


def _provenance_cells(record: dict[str, Any], bound_column: str, bound: Any, source_seeds: str) -> dict[str, Any]:
    """Status, protocol, seeds, the plant's control bound and what produced a record (`PROVENANCE_COLUMNS`
    with ``bound_column`` for the bound; ``source_seeds``: the Seeds cell of a row with a ``source``)."""
    ok = record.get("status") == "ok"
    provenance = record.get("provenance") or {}
    status = record.get("status", "")
    return {
        "Status": "ok" if ok else f"{status or 'failed'}: {record.get('error', '')}",
        "Protocol": record.get("protocol", ""),
        "Seeds": " ".join(str(s) for s in record.get("seeds", [])) or (source_seeds if "source" in record else ""),
        bound_column: bound,
        "Config Hash": record.get("key", "")[:12],
        "Versions": " ".join(f"{k}={v}" for k, v in sorted((provenance.get("versions") or {}).items())),
        "Platform": " | ".join(record.get("platforms") or [provenance.get("platform", "")]),
        "Git Commit": provenance.get("git_commit", ""),
    }


def leaderboard_frame(records: Sequence[dict[str, Any]], published: Sequence[dict[str, Any]] = ()) -> pd.DataFrame:
    """Rows sorted by mean final score (then RealAI score, then name), failed controllers last with the reason;
    ``published`` rows (`workbench.suites.v2.published.published_records`) ranked among them. ``≈ Next`` marks a
    computed row whose final score is not significantly different from the next computed row's (paired t test over
    the seeds both have, `workbench.statistics.paired_test`; ``Next p`` its p-value, empty without two shared seeds)."""
    frame = pd.DataFrame([_row(r) for r in [*records, *published]])
    if frame.empty:
        return pd.DataFrame(columns=COLUMNS)
    frame = frame.sort_values(["Final Score", "RealAI Score", "Controller"], ascending=[False, False, True],
                              na_position="last", kind="mergesort").reset_index(drop=True)  # fmt: skip
    finals = {r["controller"]: seed_finals(r) for r in records if r.get("status") == "ok"}
    ranked = [c for c in frame["Controller"] if finals.get(c)]  # computed rows with seeds, best first
    below = dict(itertools.pairwise(ranked))
    p_values, marks = [], []
    for this in frame["Controller"]:
        test = paired_test(finals[this], finals[below[this]]) if this in below else None
        p_values.append(test.p_value if test is not None else math.nan)
        marks.append("≈" if test is not None and math.isfinite(test.p_value) and not test.significant else "")
    frame["Next p"], frame["≈ Next"] = p_values, marks
    frame.insert(0, "Rank", range(1, len(frame) + 1))
    return frame[COLUMNS]


def to_markdown(frame: pd.DataFrame) -> str:
    """Markdown table with the official rounding: times, energy and costs 2 decimals, smoothness 3, scores 3,
    robustness percentages (and the combined test's) 1 decimal, each robustness figure as ``mean ± half-width``
    of its 95 % interval; provenance columns other than status, seeds and the bound are left to the CSV."""
    shown = frame.drop(columns=["Protocol", "Config Hash", "Versions", "Platform", "Git Commit", "Next p"])
    rounding = {
        "Swingup Time [s]": 2,
        "Energy [J]": 2,
        "Torque Cost [N²m²]": 2,
        "Torque Smoothness [Nm]": 3,
        "Velocity Cost [m²/s²]": 2,
        "RealAI Score": 3,
        COMBINED_COLUMN: 1,
    }
    shown = shown.round(rounding).astype(object)
    for name in INTERVAL_COLUMNS:
        pairs = zip(frame[name], frame[name + CI_SUFFIX], strict=True)
        shown[name] = [with_interval(m, h, interval_digits(name)) for m, h in pairs]
        shown = shown.drop(columns=name + CI_SUFFIX)
    # missing: "-" (written here: pandas 3 turns a None put back into an object column into NaN again)
    shown = shown.map(lambda v: "-" if v is None or (isinstance(v, float) and math.isnan(v)) else v)
    return shown.to_markdown(index=False, missingval="-", disable_numparse=True) + "\n"


def interval_digits(column: str) -> int:
    """Decimals of a column of `INTERVAL_COLUMNS`: 3 for the scores, 1 for the percentages."""
    return 3 if column in ("Overall Robustness Score", "Final Score") else 1


def with_interval(mean: float, half: float, digits: int) -> str | None:
    """``"mean ± half"`` at ``digits`` decimals (``"mean"`` without a finite half-width; None without a mean)."""
    if mean is None or not math.isfinite(mean):
        return None
    return f"{mean:.{digits}f}" + (f" ± {half:.{digits}f}" if half is not None and math.isfinite(half) else "")


# -- the cart-pole's board (`workbench.suites.cartpole.protocol`): swing-up time first, then our robustness ---------
#: Our cart-pole robustness factors' columns (`workbench.suites.cartpole.protocol.FACTORS`) and the overall score.
CARTPOLE_ROBUSTNESS_COLUMNS = {
    "cart_mass": "Cart Mass [%]",
    "pole_mass": "Pole Mass [%]",
    "pole_length": "Pole Length [%]",
    "cart_friction": "Cart Friction [%]",
    "pole_friction": "Pole Friction [%]",
    "velocity_noise": "Velocity Noise [%]",
    "force_noise": "Force Noise [%]",
    "delay": "Time Delay [%]",
    "overall": "Overall Robustness",
}
CARTPOLE_SWINGUP_COLUMNS = {
    "swingup_time": "Swing-up Time [s]",
    "success": "Swing-up Success",
    "final_tip_distance": "Final Tip Distance [m]",
    "max_cart_excursion": "Max Cart Excursion [m]",
}
CARTPOLE_COLUMNS = ["Rank", "Controller", "Source", *CARTPOLE_SWINGUP_COLUMNS.values(),
                    *[c for name in CARTPOLE_ROBUSTNESS_COLUMNS.values() for c in (name, name + CI_SUFFIX)],
                    *[c if c != BOUND_COLUMN else CARTPOLE_BOUND_COLUMN for c in PROVENANCE_COLUMNS]]  # fmt: skip


def _cartpole_row(record: dict[str, Any]) -> dict[str, Any]:
    ok = record.get("status") == "ok"
    swingup = record.get("swingup") or {}
    row: dict[str, Any] = {"Controller": record["controller"], "Source": record.get("source", "workbench")}
    for key, name in CARTPOLE_SWINGUP_COLUMNS.items():
        row[name] = swingup.get(key, math.nan) if ok else math.nan
    if ok and "swingup_time" in swingup and swingup["swingup_time"] is None:
        row["Swing-up Time [s]"] = math.inf  # no swing-up within the horizon (the score's inf)
    per_seed = seed_scores(record)
    for key, name in CARTPOLE_ROBUSTNESS_COLUMNS.items():
        scale = 1.0 if key == "overall" else 100.0
        interval = mean_interval([scale * rob[key] for rob in per_seed.values()])
        row[name], row[name + CI_SUFFIX] = interval.mean, interval.half_width
    return row | _provenance_cells(record, CARTPOLE_BOUND_COLUMN, record.get("bound"), "-")


def cartpole_leaderboard_frame(records: Sequence[dict[str, Any]]) -> pd.DataFrame:
    """The cart-pole's board: rows by swing-up time (the paper's score, lower first; no swing-up, ``inf``, after
    every swing-up), then by our overall robustness, then name; failed and skipped rows last with the reason.
    A row with a ``source`` (the time-optimal bound, ``reference``) is ranked among them, before the entries
    of the same time."""
    frame = pd.DataFrame([_cartpole_row(r) for r in records])
    if frame.empty:
        return pd.DataFrame(columns=CARTPOLE_COLUMNS)
    frame["_entry"] = frame["Source"] != "reference"  # the bound first among equal times
    frame = frame.sort_values(["Swing-up Time [s]", "_entry", "Overall Robustness", "Controller"],
                              ascending=[True, True, False, True], na_position="last",
                              kind="mergesort").reset_index(drop=True)  # fmt: skip
    frame.insert(0, "Rank", range(1, len(frame) + 1))
    return frame[CARTPOLE_COLUMNS]


def cartpole_markdown(frame: pd.DataFrame) -> str:
    """Markdown of `cartpole_leaderboard_frame`: times 2 decimals, distances 3, robustness percentages 1 decimal
    and the overall score 3, each as ``mean ± half-width`` of its 95 % interval over the seeds."""
    shown = frame.drop(columns=["Protocol", "Config Hash", "Versions", "Platform", "Git Commit"])
    rounding = {"Swing-up Time [s]": 2, "Final Tip Distance [m]": 3, "Max Cart Excursion [m]": 2}
    shown = shown.round(rounding).astype(object)
    for name in CARTPOLE_ROBUSTNESS_COLUMNS.values():
        digits = 3 if name == "Overall Robustness" else 1
        pairs = zip(frame[name], frame[name + CI_SUFFIX], strict=True)
        shown[name] = [with_interval(m, h, digits) for m, h in pairs]
        shown = shown.drop(columns=name + CI_SUFFIX)
    shown = shown.map(lambda v: "-" if v is None or (isinstance(v, float) and math.isnan(v)) else v)
    return shown.to_markdown(index=False, missingval="-", disable_numparse=True) + "\n"


# -- the board on a terminal: the key columns of either board, fitted to its width --------------------------------
#: (header, column, its ± column or None, decimals) of the v2 board's key columns.
_V2_KEY = (("Final", "Final Score", "Final Score" + CI_SUFFIX, 3), ("Perf.", "RealAI Score", None, 3),
           ("Robust.", "Overall Robustness Score", "Overall Robustness Score" + CI_SUFFIX, 3),
           ("Comb.", COMBINED_COLUMN, None, 1))  # fmt: skip
_V2_CAPTION = (
    "Final: mean of Perf. (RealAI score) and Robust. (overall robustness), ± its 95 % interval over the "
    "seeds; Comb.: our combined-disturbance test [% of runs]; ≈: not significantly better than the next"
)
_CARTPOLE_KEY = (("Swing-up [s]", "Swing-up Time [s]", None, 2),
                 ("Robust.", "Overall Robustness", "Overall Robustness" + CI_SUFFIX, 3),
                 ("Tip [m]", "Final Tip Distance [m]", None, 3))  # fmt: skip
_CARTPOLE_CAPTION = (
    "Swing-up: the paper's swing-up time (none: no swing-up); Robust.: our robustness grid, ± its "
    "95 % interval over the seeds; Tip: final distance of the pole tip to upright"
)
_V3_KEY = (("Official", "Score official", None, 3),
           ("Seeded (ours)", "Score v3-seeded (ours)", "Score v3-seeded CI", 3),
           ("Swing-ups", "#swingups official", None, 0))  # fmt: skip
_V3_CAPTION = (
    "Official: the uptime share of the official-mode run; Seeded: our seeded variant's mean over the seeds, ± its "
    "95 % interval; Swing-ups: in the official-mode run"
)


def terminal_board(frame: pd.DataFrame, title: str | None = None) -> Table:
    """The key columns of a board (`leaderboard_frame` or `cartpole_leaderboard_frame`) as a rich table that
    wraps to the terminal's width: rank, controller, source, the ranking score(s) with their 95 % intervals
    (the v2 board: final, performance, robustness and our combined test; the cart-pole's: swing-up time,
    robustness, final tip distance) and, when a row did not run, its status. The full table is the CSV's."""
    from rich import box
    from rich.markup import escape
    from rich.table import Table

    key, caption = ((_V2_KEY, _V2_CAPTION) if "Final Score" in frame.columns
                    else (_V3_KEY, _V3_CAPTION) if "Score official" in frame.columns
                    else (_CARTPOLE_KEY, _CARTPOLE_CAPTION))  # fmt: skip
    table = Table(title=title, title_justify="left", header_style="bold", box=box.SIMPLE_HEAD, pad_edge=False,
                  caption=caption, caption_justify="left")  # fmt: skip
    table.add_column("#", justify="right", no_wrap=True)
    table.add_column("Controller", overflow="fold", min_width=12, ratio=1)
    table.add_column("Source", no_wrap=True)
    for header, *_ in key:
        table.add_column(escape(header), justify="right", no_wrap=True)
    statuses = [str(s) for s in frame["Status"]] if "Status" in frame.columns else []
    show_status = any(s != "ok" for s in statuses)
    if "≈ Next" in frame.columns:
        table.add_column("≈", justify="center", no_wrap=True)
    if show_status:
        table.add_column("Status", overflow="fold", ratio=1)
    for i, row in enumerate(frame.to_dict("records")):
        cells = [str(row["Rank"]), escape(str(row["Controller"])), escape(str(row["Source"]))]
        for _, column, half, digits in key:
            mean = row.get(column)
            width = row.get(half) if half is not None else None
            cells.append(_cell(mean, width, digits))
        if "≈ Next" in frame.columns:
            mark = row.get("≈ Next")
            cells.append(mark if isinstance(mark, str) else "")
        if show_status:
            cells.append(escape(statuses[i]))
        table.add_row(*cells)
    return table


def _cell(mean: Any, half: Any, digits: int) -> str:
    """``mean ± half`` (``-`` without a mean; ``inf`` for no swing-up)."""
    if isinstance(mean, bool):
        return str(mean)
    if mean is None or not isinstance(mean, int | float) or math.isnan(mean):
        return "-"
    if math.isinf(mean):
        return "none" if mean > 0 else "-inf"
    text = with_interval(float(mean), float(half) if isinstance(half, int | float) else math.nan, digits) or "-"
    return text.replace(" ± ", "±")
