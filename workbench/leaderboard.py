"""The leaderboard table: one row per controller from the compare results, official column names.

Pure functions of the board's records (`workbench.records.BoardRecord`); the markdown is rendered from the same
DataFrame as the CSV.

The v2 board's robustness figures and final score are the official ones (means over the seeds), each with the
stratified bootstrap interval of the grid's own sample (`workbench.bootstrap`): the units of each test (its runs,
or the noise tests' levels) resampled within the test, the seed-independent tests counted once. A record that
carries its runs' successes (``robustness_success``) gives its units; one that does not gives its sub-scores, and
the units are rebuilt from their counts (`workbench.bootstrap.units_from_counts`: the same interval, since a
stratum's resample depends on its counts only). Neighbouring rows are compared by a paired bootstrap on the shared
runs when both carry their successes, else by an unpaired one (``Next Test``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import pandas as pd

from workbench.models.errors import ConfigError
from workbench.models.systems import CARTPOLE, DOUBLE_PENDULUM, PlantModel
from workbench.scores import final_score
from workbench.statistics import mean_interval

if TYPE_CHECKING:
    import numpy as np
    from rich.table import Table

    from workbench.bootstrap import BootstrapTest
    from workbench.records import BoardRecord

__all__ = [
    "BOUND_COLUMN",
    "CARTPOLE_BOUND_COLUMN",
    "CARTPOLE_COLUMNS",
    "CI_SUFFIX",
    "COLUMNS",
    "COMBINED_COLUMN",
    "HIGH",
    "INTERVAL_COLUMNS",
    "LOW",
    "NEXT_TEST",
    "NO_WIDTH_MARK",
    "REFERENCE_SOURCE",
    "RESAMPLED_COLUMNS",
    "SAME_ON_EVERY_SEED",
    "SUCCESS_FIGURE",
    "bound_column",
    "bounds_text",
    "cartpole_leaderboard_frame",
    "cartpole_markdown",
    "finite_number",
    "interval_digits",
    "leaderboard_frame",
    "official_sizes",
    "official_test",
    "official_units",
    "rank_text",
    "resampled_units",
    "same_on_every_seed",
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
#: The ``Source`` of a reference row (a limit of the board's score, not an entry).
REFERENCE_SOURCE = "reference"
PROVENANCE_COLUMNS = ["Status", "Protocol", "Seeds", BOUND_COLUMN, "Config Hash", "Versions", "Platform",
                      "Git Commit"]  # fmt: skip
#: Our combined-disturbance test's successful runs [%] (`workbench.suites.v2.combined`, one seed; not official,
#: not part of the final score); empty for a record computed without it and for the published rows.
COMBINED_COLUMN = "Combined [%]"
#: The half-width of the 95 % confidence interval over seeds of a cart-pole robustness column ``c`` is column
#: ``c ±`` (Student t).
CI_SUFFIX = " ±"
#: The bounds of the 95 % interval of a v2 column ``c`` (the official robustness columns and final score, the
#: resampled ones: stratified bootstrap, `workbench.bootstrap`) are columns ``c low`` and ``c high``.
LOW, HIGH = " low", " high"
#: The v2 board's official columns with an interval.
INTERVAL_COLUMNS = [*ROBUSTNESS_COLUMNS.values(), "Final Score"]
#: Which bootstrap gave ``Next p``: `PAIRED` on the shared runs, or `UNPAIRED` from the sub-scores' counts.
NEXT_TEST, PAIRED, UNPAIRED = "Next Test", "paired", "unpaired"
#: A record's figure with its official grid's runs' successes: ``{"unseeded": {test: "0110..."}, "seeds": {seed:
#: {test: "0110..."}}}`` (the seed-independent tests' runs once, each seed's seeded tests; the protocol's order).
SUCCESS_FIGURE = "robustness_success"
#: Our resampled grid's robustness and final score over the held-out seeds (`workbench.suites.v2.resampled`; not
#: official), after the official columns: each with the bounds of its stratified bootstrap interval
#: (`workbench.bootstrap`, columns ``c low`` and ``c high``), ``≈`` and p of the paired bootstrap against the next
#: row that has them, and the seeds; empty for a record computed without them.
RESAMPLED_ROBUSTNESS, RESAMPLED_FINAL = "Resampled Robustness", "Resampled Final"
RESAMPLED_MARK, RESAMPLED_P, RESAMPLED_SEEDS = "Resampled ≈ Next", "Resampled Next p", "Resampled Seeds"
RESAMPLED_COLUMNS = [c for name in (RESAMPLED_ROBUSTNESS, RESAMPLED_FINAL) for c in (name, name + LOW, name + HIGH)]
RESAMPLED_COLUMNS += [RESAMPLED_MARK, RESAMPLED_P, RESAMPLED_SEEDS]
COLUMNS = ["Rank", "Controller", "Source", *PERFORMANCE_COLUMNS.values(),
           *[c for name in INTERVAL_COLUMNS for c in (name, name + LOW, name + HIGH)], "≈ Next", "Next p",
           NEXT_TEST, COMBINED_COLUMN, *RESAMPLED_COLUMNS, *PROVENANCE_COLUMNS]  # fmt: skip


def seed_scores(record: BoardRecord) -> dict[int, Mapping[str, float]]:
    """The robustness scores of each seed of a computed record (seed -> sub-scores and overall)."""
    return {int(k): v for k, v in record.robustness_seeds.items()}


def seed_finals(record: BoardRecord) -> dict[int, float]:
    """The final score of each seed: the (seed-free) RealAI score and that seed's overall robustness."""
    score = record.figure("performance").get("score", math.nan)
    return {seed: final_score(score, rob["overall"]) for seed, rob in seed_scores(record).items()}


def official_sizes() -> dict[str, int]:
    """The number of units of each test of the official v2 grid (spec 3.2), in the protocol's order: 210 model runs
    (10 parameters, 21 values each), 21 levels of each noise test, 21 responsiveness factors, 21 delays and 50
    perturbation profiles."""
    from workbench.suites.v2.grid import MODEL_TESTS, N_PERTURBATIONS, N_VALUES, TESTS

    sizes = dict.fromkeys(TESTS, N_VALUES)
    sizes["model"], sizes["perturbation"] = len(MODEL_TESTS) * N_VALUES, N_PERTURBATIONS
    return sizes


def official_units(record: BoardRecord, seeds: Sequence[int] | None = None
                   ) -> tuple[dict[str, np.ndarray], bool] | None:  # fmt: skip
    """Each test's units (0/1 arrays) of a record's official grid, pooled over its seeds (``seeds``: only those), the
    seed-independent tests (model, responsiveness, delay) counted once (`workbench.bootstrap.pooled_units`); and
    whether they are its runs' (its `SUCCESS_FIGURE`) or rebuilt from its sub-scores' counts
    (`workbench.bootstrap.units_from_counts`). None for a row without robustness seeds (failed, published, a
    reference, a compare without robustness).

    Rebuilt from the counts, a seed-independent test is counted once when its sub-score is the same on every seed
    (as the official grid's is: its runs are computed once and merged into every seed's grid).
    """
    from workbench.bootstrap import pooled_units, units_from_counts
    from workbench.suites.v2.grid import UNSEEDED_TESTS

    per_seed = {s: v for s, v in seed_scores(record).items() if seeds is None or s in seeds}
    if not record.ok or not per_seed:
        return None
    runs = _success_units(record, sorted(per_seed))
    if runs is not None:
        return pooled_units(runs, shared=UNSEEDED_TESTS), True
    counted = {seed: units_from_counts(scores, official_sizes()) for seed, scores in per_seed.items()}
    for seed, units in counted.items():
        mean = sum(float(u.mean()) for u in units.values()) / len(units)
        if abs(mean - float(per_seed[seed].get("overall", mean))) > 1e-9:
            raise ConfigError(f"{record.controller}, seed {seed}: the overall robustness {per_seed[seed]['overall']!r} "
                              f"is not the mean of the sub-scores ({mean!r})")  # fmt: skip
    shared = [t for t in UNSEEDED_TESTS if len({float(scores[t]) for scores in per_seed.values()}) == 1]
    return pooled_units(counted, shared=shared), False


def _success_units(record: BoardRecord, seeds: Sequence[int]) -> dict[int, dict[str, np.ndarray]] | None:
    """Each seed's units from the record's runs' successes (`SUCCESS_FIGURE`), in the protocol's order; None unless
    it has those of every seed of ``seeds``."""
    from workbench.bootstrap import units_from_success

    figure = record.figure(SUCCESS_FIGURE)
    unseeded, seeded = figure.get("unseeded"), figure.get("seeds") or {}
    if not unseeded or any(str(s) not in seeded for s in seeds):
        return None
    shared = units_from_success(unseeded)
    units = {s: shared | units_from_success(seeded[str(s)]) for s in seeds}
    return {s: {t: units[s][t] for t in official_sizes()} for s in seeds}


def _official_cells(record: BoardRecord) -> dict[str, float]:
    """Each robustness column and the final score: the mean over the seeds (a published row: its value) and the
    bounds of its stratified bootstrap interval (`_official_bounds`; NaN for a published row and a row without
    robustness)."""
    cells: dict[str, float] = {c: math.nan for name in INTERVAL_COLUMNS for c in (name + LOW, name + HIGH)}
    published = record.figures.get("robustness_published")
    per_seed = seed_scores(record)
    perf = record.figure("performance").get("score", math.nan)
    for key, name in ROBUSTNESS_COLUMNS.items():
        scale = 1.0 if key == "overall" else 100.0
        cells[name] = scale * published[key] if published is not None else \
            mean_interval([scale * rob[key] for rob in per_seed.values()]).mean  # fmt: skip
    if published:
        cells["Final Score"] = final_score(perf, published["overall"])
        return cells
    cells["Final Score"] = mean_interval(list(seed_finals(record).values())).mean if record.ok else math.nan
    pooled = official_units(record)
    return cells | (_official_bounds(pooled[0], perf) if pooled is not None else {})


def _official_bounds(units: Mapping[str, np.ndarray], performance: float) -> dict[str, float]:
    """The bounds of each official column's interval: a sub-score's from its test's units alone [%], the overall
    robustness's from every test's (stratified), the final score's the overall's mapped by `final_score` (the
    performance run has nothing to resample)."""
    from workbench.bootstrap import stratified_interval

    bounds = {}
    for key, name in ROBUSTNESS_COLUMNS.items():
        interval = stratified_interval(units if key == "overall" else {key: units[key]})
        scale = 1.0 if key == "overall" else 100.0
        bounds[name + LOW], bounds[name + HIGH] = scale * interval.low, scale * interval.high
    low, high = bounds["Overall Robustness Score" + LOW], bounds["Overall Robustness Score" + HIGH]
    bounds["Final Score" + LOW], bounds["Final Score" + HIGH] = (
        final_score(performance, low),
        final_score(performance, high),
    )
    return bounds


def official_test(a: BoardRecord, b: BoardRecord) -> BootstrapTest | None:
    """The bootstrap test of two records' final scores: paired on the runs of the seeds both have when both carry
    their runs' successes (`workbench.bootstrap.paired_bootstrap`), else unpaired, each over its own seeds
    (`workbench.bootstrap.unpaired_bootstrap`: from the sub-scores' counts, conservative); None when one of them has
    no robustness."""
    from workbench.bootstrap import paired_bootstrap, unpaired_bootstrap

    perf_a, perf_b = (float(r.figure("performance").get("score", math.nan)) for r in (a, b))
    shift = 0.5 * (perf_a - perf_b)
    shared = sorted(set(seed_scores(a)) & set(seed_scores(b)))
    on_a, on_b = (official_units(a, shared), official_units(b, shared)) if shared else (None, None)
    if on_a is not None and on_b is not None and on_a[1] and on_b[1]:  # both from their runs' successes
        return paired_bootstrap(on_a[0], on_b[0], shift=shift, scale=0.5)
    own_a, own_b = official_units(a), official_units(b)
    if own_a is None or own_b is None:
        return None
    return unpaired_bootstrap(own_a[0], own_b[0], shift=shift, scale=0.5)


def resampled_units(record: BoardRecord, seeds: Sequence[int] | None = None) -> dict[str, Any] | None:
    """Each test's units (0/1 arrays, `workbench.bootstrap.units_from_success`) of a record's resampled grid, pooled
    over its held-out seeds (``seeds``: only those, in that order); None without them."""
    from workbench.bootstrap import pooled_units, units_from_success

    figure = record.figure("resampled")
    success = figure.get("success") if record.ok else None
    if not success:
        return None
    per_seed = {int(s): units_from_success(v) for s, v in success.items() if seeds is None or int(s) in seeds}
    return pooled_units(per_seed) if per_seed else None


def _resampled_cells(record: BoardRecord) -> dict[str, Any]:
    """The resampled grid's robustness and final score with their bootstrap bounds (NaN without them)."""
    from workbench.bootstrap import stratified_interval

    cells: dict[str, Any] = dict.fromkeys(RESAMPLED_COLUMNS, math.nan)
    cells[RESAMPLED_MARK], cells[RESAMPLED_SEEDS] = "", ""
    units = resampled_units(record)
    if units is None:
        return cells
    rob = stratified_interval(units)
    perf = float(record.figure("performance").get("score", math.nan))
    for name, (est, low, high) in ((RESAMPLED_ROBUSTNESS, (rob.estimate, rob.low, rob.high)),
                                   (RESAMPLED_FINAL, (final_score(perf, rob.estimate), final_score(perf, rob.low),
                                                      final_score(perf, rob.high)))):  # fmt: skip
        cells[name], cells[name + LOW], cells[name + HIGH] = est, low, high
    cells[RESAMPLED_SEEDS] = " ".join(str(s) for s in sorted(int(k) for k in record.figure("resampled")["success"]))
    return cells


def _resampled_pair(a: BoardRecord, b: BoardRecord) -> float:
    """p of the paired bootstrap of two records' resampled finals on their shared held-out seeds (NaN without)."""
    from workbench.bootstrap import paired_bootstrap

    shared = sorted(set(a.figure("resampled").get("success", {})) & set(b.figure("resampled").get("success", {})),
                    key=int)  # fmt: skip
    if not shared:
        return math.nan
    seeds = [int(s) for s in shared]
    units_a, units_b = resampled_units(a, seeds), resampled_units(b, seeds)
    if units_a is None or units_b is None:
        return math.nan
    perf_a, perf_b = (float(r.figure("performance").get("score", math.nan)) for r in (a, b))
    return paired_bootstrap(units_a, units_b, shift=0.5 * (perf_a - perf_b), scale=0.5).p_value


def _row(record: BoardRecord) -> dict[str, Any]:
    perf = record.figure("performance")
    row: dict[str, Any] = {"Controller": record.controller, "Source": record.source}
    for key, name in PERFORMANCE_COLUMNS.items():
        row[name] = perf.get(key, math.nan)
    row |= _official_cells(record)
    combined = record.figure("combined").get("success_fraction") if record.ok else None
    row[COMBINED_COLUMN] = 100.0 * combined if combined is not None else math.nan
    row |= _resampled_cells(record)
    seeds = "published" if record.source == "published" else "-"
    return row | _provenance_cells(record, BOUND_COLUMN, seeds)


def _provenance_cells(record: BoardRecord, bound_column: str, source_seeds: str) -> dict[str, Any]:
    """Status, protocol, seeds, the plant's control bound and what produced a record (`PROVENANCE_COLUMNS`
    with ``bound_column`` for the bound; ``source_seeds``: the Seeds cell of a published or reference row)."""
    provenance = record.provenance
    computed = record.source == "workbench"
    return {
        "Status": "ok" if record.ok else f"{record.status or 'failed'}: {record.error}",
        "Protocol": record.protocol,
        "Seeds": " ".join(str(s) for s in record.seeds) or ("" if computed else source_seeds),
        bound_column: record.bound,
        "Config Hash": record.key[:12],
        "Versions": " ".join(f"{k}={v}" for k, v in sorted((provenance.get("versions") or {}).items())),
        "Platform": " | ".join(record.platforms or [provenance.get("platform", "")]),
        "Git Commit": provenance.get("git_commit", ""),
    }


def leaderboard_frame(records: Sequence[BoardRecord], published: Sequence[BoardRecord] = ()) -> pd.DataFrame:
    """Rows sorted by mean final score (then RealAI score, then name), failed controllers last with the reason;
    ``published`` rows (`workbench.suites.v2.published.published_records`) ranked among them; a reference row
    (``source="reference"``: the limit of the performance score) first and not ranked (its ``Rank`` empty).
    ``≈ Next`` marks a computed row whose final score is not significantly different from the next computed row's
    at 5 % (`official_test`: a paired bootstrap on the shared runs, or an unpaired one from the counts, named in
    ``Next Test``; ``Next p`` its p-value, 0 when no resample is on the far side of zero, empty without a test)."""
    frame = pd.DataFrame([_row(r) for r in [*records, *published]])
    if frame.empty:
        return pd.DataFrame(columns=COLUMNS)
    frame["_entry"] = frame["Source"] != REFERENCE_SOURCE
    frame = frame.sort_values(["_entry", "Final Score", "RealAI Score", "Controller"],
                              ascending=[True, False, False, True], na_position="last",
                              kind="mergesort").reset_index(drop=True)  # fmt: skip
    computed = {r.controller: r for r in records if r.ok and seed_scores(r)}
    ranked = [c for c in frame["Controller"] if c in computed]  # computed rows with seeds, best first
    below = dict(itertools.pairwise(ranked))
    tests = [official_test(computed[c], computed[below[c]]) if c in below else None for c in frame["Controller"]]
    frame["Next p"] = [t.p_value if t is not None else math.nan for t in tests]
    frame["≈ Next"] = ["≈" if t is not None and not t.significant else "" for t in tests]
    frame[NEXT_TEST] = [(PAIRED if t.paired else UNPAIRED) if t is not None else "" for t in tests]
    by_name = {r.controller: r for r in records if r.ok and r.figure("resampled").get("success")}
    resampled = [c for c in frame["Controller"] if c in by_name]  # rows with the resampled grid, in board order
    below_r = dict(itertools.pairwise(resampled))
    p_r = [_resampled_pair(by_name[c], by_name[below_r[c]]) if c in below_r else math.nan for c in frame["Controller"]]
    frame[RESAMPLED_P] = p_r
    frame[RESAMPLED_MARK] = ["≈" if math.isfinite(p) and p >= 0.05 else "" for p in p_r]
    ranks = itertools.count(1)
    rank = pd.Series([next(ranks) if entry else None for entry in frame["_entry"]], index=frame.index, dtype="Int64")
    frame.insert(0, "Rank", rank)
    return frame[COLUMNS]


def rank_text(rank: Any) -> str:
    """A board's rank as shown: the number, ``n/a`` for a row that is not ranked (a reference row)."""
    if rank is None or (isinstance(rank, float) and not math.isfinite(rank)) or rank is pd.NA:
        return "n/a"
    return str(int(rank))


def to_markdown(frame: pd.DataFrame) -> str:
    """Markdown table with the official rounding: times, energy and costs 2 decimals, smoothness 3, scores 3,
    robustness percentages (and the combined test's) 1 decimal, each robustness figure and the final score as
    ``value [low, high]`` of its 95 % interval (`bounds_text`), p with its floor (`workbench.bootstrap.p_text`);
    provenance columns other than status, seeds and the bound are left to the CSV, and so is ``Next Test`` when
    every test was of one kind (the note below the table says which)."""
    from workbench.bootstrap import p_text

    shown = frame.drop(columns=["Protocol", "Config Hash", "Versions", "Platform", "Git Commit"])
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
    shown["Rank"] = [rank_text(r) for r in frame["Rank"]]
    for name in INTERVAL_COLUMNS:
        bounds = zip(frame[name], frame[name + LOW], frame[name + HIGH], strict=True)
        shown[name] = [bounds_text(m, lo, hi, interval_digits(name), NO_WIDTH_MARK) for m, lo, hi in bounds]
        shown = shown.drop(columns=[name + LOW, name + HIGH])
    shown["Next p"] = [p_text(p) if finite_number(p) else "-" for p in frame["Next p"]]
    kinds = {k for k in frame[NEXT_TEST] if k}
    if len(kinds) < 2:
        shown = shown.drop(columns=NEXT_TEST)
    # missing: "-" (written here: pandas 3 turns a None put back into an object column into NaN again)
    shown = shown.map(lambda v: "-" if v is None or (isinstance(v, float) and math.isnan(v)) else v)
    shown = _resampled_markdown(frame, shown)
    notes = _no_width_note(frame) + _next_note(kinds)
    return shown.to_markdown(index=False, missingval="-", disable_numparse=True) + "\n" + notes


def finite_number(value: Any) -> bool:
    """Whether ``value`` is a finite int or float (not a bool, NaN, None or text): a cell that has a figure."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _resampled_markdown(frame: pd.DataFrame, shown: pd.DataFrame) -> pd.DataFrame:
    """The resampled columns as ``estimate [low, high]`` and p with its floor (`workbench.bootstrap.p_text`), or
    none of them when no row has them."""
    from workbench.bootstrap import p_text

    shown = shown.drop(columns=[c for c in RESAMPLED_COLUMNS if c.endswith((LOW, HIGH))])
    if not frame[RESAMPLED_FINAL].notna().any():
        return shown.drop(columns=[c for c in RESAMPLED_COLUMNS if c in shown.columns])
    for name in (RESAMPLED_ROBUSTNESS, RESAMPLED_FINAL):
        bounds = zip(frame[name], frame[name + LOW], frame[name + HIGH], strict=True)
        shown[name] = [bounds_text(m, lo, hi, 3, NO_WIDTH_MARK) or "-" for m, lo, hi in bounds]
    shown[RESAMPLED_P] = [p_text(p) if finite_number(p) else "-" for p in frame[RESAMPLED_P]]
    return shown


#: The mark of a v2 figure whose bootstrap interval has no width, explained below the table (`NO_WIDTH`).
NO_WIDTH_MARK = "†"
#: What such a figure means.
NO_WIDTH = ("every unit of the test succeeded, or none did: every resample is the sample itself, so its bootstrap "
            "interval has no width (a bootstrap cannot see failures its sample does not hold; by Wilson's "
            "interval, 21 successes out of 21 say at least 84.5 % at 95 %)")  # fmt: skip


def no_width(value: Any, low: Any, high: Any) -> bool:
    """Whether an interval ``[low, high]`` of ``value`` has no width (up to rounding); False without bounds."""
    return all(finite_number(v) for v in (value, low, high)) and high - low <= 1e-9 * max(1.0, abs(value))


def bounds_text(value: Any, low: Any, high: Any, digits: int, mark: str = "") -> str | None:
    """``"value [low, high]"`` at ``digits`` decimals; ``"value"`` without finite bounds (a published row), and
    ``"value" + mark`` when the interval has no width (`no_width`); None without a value."""
    if not finite_number(value):
        return None
    if no_width(value, low, high):
        return f"{value:.{digits}f}{mark}"
    if not (finite_number(low) and finite_number(high)):
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def _no_width_note(frame: pd.DataFrame) -> str:
    """The footnote of the figures marked `NO_WIDTH_MARK` (none when no figure is)."""
    names = [*INTERVAL_COLUMNS, *((RESAMPLED_ROBUSTNESS, RESAMPLED_FINAL) if RESAMPLED_FINAL in frame else ())]
    marked = any(no_width(m, lo, hi) for c in names
                 for m, lo, hi in zip(frame[c], frame[c + LOW], frame[c + HIGH], strict=True))  # fmt: skip
    return f"\n{NO_WIDTH_MARK} {NO_WIDTH[0].upper()}{NO_WIDTH[1:]}.\n" if marked else ""


def _next_note(kinds: set[str]) -> str:
    """Which bootstrap gave ``≈ Next`` and ``Next p`` (none without a test)."""
    from workbench.bootstrap import N_RESAMPLES, P_FLOOR

    if not kinds:
        return ""
    paired = "a paired bootstrap on the shared runs (both rows carry their runs' successes)"
    unpaired = ("an unpaired bootstrap from the sub-scores' counts (a row without its runs' successes; "
                "conservative: it leaves in what the shared runs have in common)")  # fmt: skip
    which = paired if kinds == {PAIRED} else unpaired if kinds == {UNPAIRED} else \
        f"{paired} where `Next Test` says `paired`, else {unpaired}"  # fmt: skip
    return (f"\n`≈ Next` and `Next p` compare a row's final score with the next computed row's by {which}, at 5 %; "
            f"a p below what {N_RESAMPLES} resamples resolve is shown as `< {P_FLOOR:.0e}`.\n")  # fmt: skip


def interval_digits(column: str) -> int:
    """Decimals of a column of `INTERVAL_COLUMNS`: 3 for the scores, 1 for the percentages."""
    return 3 if column in ("Overall Robustness Score", "Final Score") else 1


#: What a figure without an interval because every seed gave it means (a test that draws nothing from the seed).
SAME_ON_EVERY_SEED = "the same on every seed: this test draws nothing from the seed"
#: The mark of such a figure in ``leaderboard.md``, explained below the table.
SAME_MARK = "†"


def same_on_every_seed(mean: Any, half: Any) -> bool:
    """Whether a mean over seeds with half-width ``half`` is one value every seed gave (a zero width, up to the
    mean's rounding): the board shows it without an interval. False without a finite mean and width (one seed,
    a published row)."""
    finite = [isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in (mean, half)]
    return all(finite) and half <= 1e-9 * max(1.0, abs(mean))


def with_interval(mean: float, half: float, digits: int, mark: str = "") -> str | None:
    """``"mean ± half"`` at ``digits`` decimals; ``"mean"`` without a finite half-width, and ``"mean" + mark``
    when every seed gave the same value (`same_on_every_seed`); None without a mean."""
    if mean is None or not math.isfinite(mean):
        return None
    if same_on_every_seed(mean, half):
        return f"{mean:.{digits}f}{mark}"
    return f"{mean:.{digits}f}" + (f" ± {half:.{digits}f}" if half is not None and math.isfinite(half) else "")


def _same_note(frame: pd.DataFrame, columns: Sequence[str], unseeded: str) -> str:
    """The footnote of the figures marked `SAME_MARK` (none when no figure is)."""
    marked = any(same_on_every_seed(m, h) for c in columns
                 for m, h in zip(frame[c], frame[c + CI_SUFFIX], strict=True))  # fmt: skip
    return f"\n{SAME_MARK} the same on every seed ({unseeded} draw nothing from the seed): no interval.\n" if marked \
        else ""  # fmt: skip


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


def _cartpole_row(record: BoardRecord) -> dict[str, Any]:
    swingup = record.figure("swingup")
    row: dict[str, Any] = {"Controller": record.controller, "Source": record.source}
    for key, name in CARTPOLE_SWINGUP_COLUMNS.items():
        row[name] = swingup.get(key, math.nan) if record.ok else math.nan
    if record.ok and "swingup_time" in swingup and swingup["swingup_time"] is None:
        row["Swing-up Time [s]"] = math.inf  # no swing-up within the horizon (the score's inf)
    per_seed = seed_scores(record)
    for key, name in CARTPOLE_ROBUSTNESS_COLUMNS.items():
        scale = 1.0 if key == "overall" else 100.0
        interval = mean_interval([scale * rob[key] for rob in per_seed.values()])
        row[name], row[name + CI_SUFFIX] = interval.mean, interval.half_width
    return row | _provenance_cells(record, CARTPOLE_BOUND_COLUMN, "-")


def cartpole_leaderboard_frame(records: Sequence[BoardRecord]) -> pd.DataFrame:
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
        shown[name] = [with_interval(m, h, digits, SAME_MARK) for m, h in pairs]
        shown = shown.drop(columns=name + CI_SUFFIX)
    shown = shown.map(lambda v: "-" if v is None or (isinstance(v, float) and math.isnan(v)) else v)
    note = _same_note(frame, list(CARTPOLE_ROBUSTNESS_COLUMNS.values()), "the factors other than the noises")
    return shown.to_markdown(index=False, missingval="-", disable_numparse=True) + "\n" + note


# -- the board on a terminal: the key columns of either board, fitted to its width --------------------------------
#: The interval of a key column given by its ``low`` and ``high`` columns (the v2 board's bootstrap intervals).
_BOUNDS = "bounds"
#: (header, column, its interval: its ± column, `_BOUNDS` or None, decimals) of the v2 board's key columns.
_V2_KEY = (("Final", "Final Score", _BOUNDS, 3), ("Perf.", "RealAI Score", None, 3),
           ("Robust.", "Overall Robustness Score", _BOUNDS, 3), ("Comb.", COMBINED_COLUMN, None, 1))  # fmt: skip
_V2_CAPTION = (
    "Final: mean of Perf. (RealAI score) and Robust. (overall robustness), the mean over the seeds and below it "
    "its 95 % interval low–high (stratified bootstrap over the grid's runs and seeds); Comb.: our combined-disturbance "
    "test [% of runs]; ≈: not significantly better than the next; n/a: a reference row, not ranked"
)
_CARTPOLE_KEY = (("Swing-up [s]", "Swing-up Time [s]", None, 2),
                 ("Robust.", "Overall Robustness", "Overall Robustness" + CI_SUFFIX, 3),
                 ("Tip [m]", "Final Tip Distance [m]", None, 3))  # fmt: skip
_CARTPOLE_CAPTION = (
    "Swing-up: the paper's swing-up time (none: no swing-up); Robust.: our robustness grid, ± its "
    "95 % interval over the seeds (no ±: the same on every seed); Tip: final distance of the pole tip to upright"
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
    if RESAMPLED_FINAL in frame.columns and frame[RESAMPLED_FINAL].notna().any():
        key = (*key, ("Resampled", RESAMPLED_FINAL, None, 3))  # its interval left to the CSV: 80 columns
        caption += "; Resampled: the final score on our resampled grid (held-out seeds, not official)"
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
        cells = [rank_text(row["Rank"]), escape(str(row["Controller"])), escape(str(row["Source"]))]
        for _, column, interval, digits in key:
            if interval == _BOUNDS:
                cells.append(_bounds_cell(row.get(column), row.get(column + LOW), row.get(column + HIGH), digits))
            else:
                cells.append(_cell(row.get(column), row.get(interval) if interval else None, digits))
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


def _bounds_cell(value: Any, low: Any, high: Any, digits: int) -> str:
    """The value over its interval ``low–high`` on a second line, as narrow as the value with a ``±`` was (the value
    alone without bounds or width)."""
    if not finite_number(value):
        return "-"
    if no_width(value, low, high) or not (finite_number(low) and finite_number(high)):
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f}\n{low:.{digits}f}–{high:.{digits}f}"
