"""A static HTML site of the leaderboards: ``reports/index.html`` and one page per controller.

A consumer of what `workbench.comparison.compare` wrote (``<system>/leaderboard.csv`` and
``<system>/records.json``); no simulation here. Static files only (a stylesheet and a small script shipped with
the package, copied beside the pages), no CDN: it works offline and from the file system. Regenerate it with
``python -m workbench.site reports`` (`workbench compare` does it after every run); ``--screenshot FILE`` also
opens it in headless Chromium and checks it (`browse`).
"""

from __future__ import annotations

import argparse
import gzip
import html
import http.server
import json
import math
from collections.abc import Callable, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import pandas as pd

from workbench.leaderboard import (
    BOUND_COLUMN,
    CARTPOLE_BOUND_COLUMN,
    CARTPOLE_COLUMNS,
    CARTPOLE_ROBUSTNESS_COLUMNS,
    CARTPOLE_SWINGUP_COLUMNS,
    CI_SUFFIX,
    COMBINED_COLUMN,
    HIGH,
    INTERVAL_COLUMNS,
    LOW,
    NEXT_TEST,
    NO_WIDTH,
    PAIRED,
    PERFORMANCE_COLUMNS,
    REFERENCE_SOURCE,
    RESAMPLED_FINAL,
    RESAMPLED_MARK,
    RESAMPLED_P,
    RESAMPLED_ROBUSTNESS,
    RESAMPLED_SEEDS,
    ROBUSTNESS_COLUMNS,
    SAME_ON_EVERY_SEED,
    finite_number,
    interval_digits,
    no_width,
    rank_text,
    same_on_every_seed,
    seed_finals,
    seed_scores,
)
from workbench.models.tables import atomic_write
from workbench.records import BoardRecord

__all__ = ["browse", "format_bounds", "format_interval", "format_value", "write_site"]

#: The v2 board's columns on the site: the ranking and the robustness test at first sight (`_MAIN_COLUMNS`), the
#: performance criteria and the provenance behind the "all columns" switch, so that the table fits a 1,400 px window.
_MAIN_COLUMNS = [
    "Rank",
    "Controller",
    "Final Score",
    "≈ Next",
    "RealAI Score",
    "Overall Robustness Score",
    *[c for c in ROBUSTNESS_COLUMNS.values() if c != "Overall Robustness Score"],
    COMBINED_COLUMN,
]
_TABLE_COLUMNS = [*_MAIN_COLUMNS, "Source", *[c for c in PERFORMANCE_COLUMNS.values() if c != "RealAI Score"],
                  "Seeds", BOUND_COLUMN, "Status"]  # fmt: skip
#: Our resampled grid's columns (not official), after the official ones on a board that has them: its final score
#: and test at first sight, its robustness and seeds behind "all columns".
_RESAMPLED_MAIN = [RESAMPLED_FINAL, RESAMPLED_MARK]
_RESAMPLED_MORE = [RESAMPLED_ROBUSTNESS, RESAMPLED_SEEDS]
#: The ``≈`` columns: the p-value beside each.
_NEXT_P = {"≈ Next": "Next p", RESAMPLED_MARK: RESAMPLED_P}
#: Decimals of each number the site shows (the boards' markdown rounding, `workbench.leaderboard.to_markdown`).
_DIGITS = {"Swingup Time [s]": 2, "Energy [J]": 2, "Torque Cost [N²m²]": 2, "Torque Smoothness [Nm]": 3,
           "Velocity Cost [m²/s²]": 2, "RealAI Score": 3, COMBINED_COLUMN: 1, BOUND_COLUMN: 1,
           "Swing-up Time [s]": 2, "Final Tip Distance [m]": 3, "Max Cart Excursion [m]": 2, CARTPOLE_BOUND_COLUMN: 1,
           **{c: interval_digits(c) for c in INTERVAL_COLUMNS}, RESAMPLED_FINAL: 3, RESAMPLED_ROBUSTNESS: 3,
           **{c: 3 if c == "Overall Robustness" else 1 for c in CARTPOLE_ROBUSTNESS_COLUMNS.values()}}  # fmt: skip
_SUCCESS_COLUMNS = ("Swingup Success", "Swing-up Success")
_TEXT_COLUMNS = ("Controller", "Source", "Status", "Seeds", RESAMPLED_SEEDS)
#: Columns drawn with their interval as a whisker (a bar from 0 to the mean on a 0-1 scale).
_WHISKER_COLUMNS = ("Final Score", "Overall Robustness Score", "Overall Robustness")
#: The title of a v2 figure with its bootstrap interval (``{}``: the interval).
_BOUNDS_TITLE = "the mean over the seeds; its 95 % interval {} (a stratified bootstrap of the grid's runs and seeds)"
_FIGURES = {
    "v2": (
        ("timeseries.png", "performance run (10 s)"),
        ("robustness.png", "robustness over the seeds"),
        ("swingup.gif", "swing-up"),
    ),
    "cartpole": (
        ("timeseries.png", "swing-up run (3 s) and the tip's distance to the upright tip"),
        ("robustness.png", "our robustness grid over the seeds"),
        ("swingup.gif", "swing-up"),
    ),
}


def _esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _number(value: Any, digits: int) -> str:
    return f"{value:.{digits}f}" if finite_number(value) else "-"


def format_value(column: str, value: Any) -> str:
    """A board's cell as the site shows it, on the index and on the controller pages alike: success as yes / no,
    numbers at the column's decimals (`_DIGITS`), ``inf`` kept (a cart-pole entry that never swings up)."""
    if column in _SUCCESS_COLUMNS:
        missing = value is None or (isinstance(value, float) and math.isnan(value))
        return "-" if missing else "yes" if bool(value) else "no"
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    if column in _DIGITS and isinstance(value, int | float) and not isinstance(value, bool):
        return _number(value, _DIGITS[column])
    missing = value is None or (isinstance(value, float) and math.isnan(value))
    return "-" if missing else str(value)


def format_interval(column: str, mean: Any, half: Any) -> tuple[str, str]:
    """``(text, title)`` of a mean over seeds: ``"mean ± half"``, or the mean alone with a note in ``title``
    when every seed gave the same value (a test without noise) or there is no interval (one seed, a published
    row)."""
    if not finite_number(mean):
        return "-", ""
    text = format_value(column, mean)
    if not finite_number(half):
        return text, ""
    if same_on_every_seed(mean, half):
        return text, SAME_ON_EVERY_SEED
    return f"{text} ± {format_value(column, half)}", "mean ± half-width of the 95 % interval over the seeds"


def format_bounds(column: str, value: Any, low: Any, high: Any) -> tuple[str, str]:
    """``(text, title)`` of a v2 figure with its bootstrap interval: ``text`` the value (the interval is drawn
    apart, `_bounds_line`), ``title`` what the interval is, or why there is none (no width: every unit of the test
    succeeded or none did; no bounds: a published row)."""
    if not finite_number(value):
        return "-", ""
    text = format_value(column, value)
    if no_width(value, low, high):
        return text, NO_WIDTH
    if not (finite_number(low) and finite_number(high)):
        return text, ""
    return text, _BOUNDS_TITLE.format(f"[{format_value(column, low)}, {format_value(column, high)}]")


def _bounds_line(column: str, value: Any, low: Any, high: Any) -> str:
    """The interval ``[low, high]`` on its own line below the value (none without a width)."""
    if not all(finite_number(v) for v in (value, low, high)) or no_width(value, low, high):
        return ""
    return f'<span class="bounds">[{format_value(column, low)}, {format_value(column, high)}]</span>'


def _whisker(mean: float, low: float, high: float) -> str:
    """An inline SVG bar of the mean on a 0-1 scale (100 px) with its 95 % interval ``[low, high]`` as a dark
    whisker and caps taller than the bar, drawn at least 3 px wide so that a narrow interval stays visible."""
    if not finite_number(mean):
        return ""
    width = 100
    x = max(0.0, min(1.0, mean)) * width
    bar = f'<rect x="0" y="3" width="{x:.1f}" height="6" fill="#9dbbdb"/>'
    if finite_number(low) and finite_number(high) and high > low:
        lo, hi = max(0.0, low) * width, min(1.0, high) * width
        if hi - lo < 3:
            lo, hi = x - 1.5, x + 1.5
        bar += f'<line x1="{lo:.1f}" x2="{hi:.1f}" y1="6" y2="6" stroke="#111" stroke-width="2"/>'
        bar += "".join(f'<line x1="{v:.1f}" x2="{v:.1f}" y1="0" y2="12" stroke="#111" stroke-width="1.5"/>'
                       for v in (lo, hi))  # fmt: skip
    label = f"{mean:.3f}" + (f" [{low:.3f}, {high:.3f}]" if finite_number(low) and finite_number(high) else "")
    return f'<svg class="whisker" width="{width + 2}" height="12" role="img" aria-label="{label}">{bar}</svg>'


def _next_cell(row: pd.Series, column: str = "≈ Next") -> str:
    """``≈ Next`` (or ``Resampled ≈ Next``): ≈ not significantly different from the next computed row, ≠
    different (both with the bootstrap's p-value, `workbench.bootstrap.p_text`, and which bootstrap it was), n/a
    where no test applies (a published or reference row, the last computed row)."""
    from workbench.bootstrap import p_text

    p = row.get(_NEXT_P[column], math.nan)
    if not finite_number(p):
        return '<td class="next na" data-value="" title="no test: a published row or the last row">n/a</td>'
    same = str(row.get(column, "")) == "≈"
    symbol, words = ("≈", "not significantly different from") if same else ("≠", "significantly different from")
    kind = str(row.get(NEXT_TEST, "")) if column == "≈ Next" else PAIRED
    how = {"paired": "paired bootstrap on the shared runs", "unpaired": "unpaired bootstrap from the counts"}
    test = f"; {how[kind]}" if kind in how else ""
    title = f"{words} the next computed row (p {_p_words(p_text(p))}{test})"
    return f'<td class="next" data-value="{symbol}" title="{_esc(title)}">{symbol}</td>'


def _p_words(text: str) -> str:
    return text if text.startswith("<") else f"= {text}"


def _cell(column: str, row: pd.Series, system: str, pages: set[str], css: str) -> str:
    value = row[column]
    attr = f' class="{css}"' if css else ""
    if column == "Controller":
        name = _esc(value)
        slug = _slug(str(value))
        link = f'<a href="{system}/{slug}/index.html">{name}</a>' if slug in pages else name
        status = str(row.get("Status", "ok"))
        title = f' title="{_esc(status)}"' if status != "ok" else ""
        return f'<td class="name {css}" data-value="{name}"{title}>{link}</td>'
    if column in _NEXT_P:
        return _next_cell(row, column)
    if column == "Rank":
        text = rank_text(value)
        if text == "n/a":
            return f'<td class="na {css}" data-value="" title="not ranked: a reference row">n/a</td>'
        return f'<td{attr} data-value="{text}">{text}</td>'
    if column + LOW in row.index:
        low, high = row.get(column + LOW, math.nan), row.get(column + HIGH, math.nan)
        text, title = format_bounds(column, value, low, high)
        whisker = _whisker(value, low, high) if column in _WHISKER_COLUMNS else ""
        tip = f' title="{_esc(title)}"' if title else ""
        line = _bounds_line(column, value, low, high)
        return f'<td{attr} data-value="{_esc(value)}"{tip}>{text}{line}{whisker}</td>'
    if column + CI_SUFFIX in row.index:
        half = row.get(column + CI_SUFFIX, math.nan)
        text, title = format_interval(column, value, half)
        whisker = _whisker(value, value - half, value + half) if column in _WHISKER_COLUMNS else ""
        tip = f' title="{_esc(title)}"' if title else ""
        return f'<td{attr} data-value="{_esc(value)}"{tip}>{text}{whisker}</td>'
    if column in _TEXT_COLUMNS:
        return f'<td class="name {css}">{_esc(format_value(column, value))}</td>'
    return f'<td{attr} data-value="{_esc(value)}">{_esc(format_value(column, value))}</td>'


def _v2_columns(frame: pd.DataFrame) -> tuple[list[str], list[str]]:
    """A v2 board's columns on the site and those at first sight: the official ones, then our resampled grid's
    (when the board has them), then the rest behind "all columns"."""
    if RESAMPLED_FINAL not in frame.columns or not frame[RESAMPLED_FINAL].notna().any():
        return list(_TABLE_COLUMNS), list(_MAIN_COLUMNS)
    main = [*_MAIN_COLUMNS, *_RESAMPLED_MAIN]
    return [*main, *_RESAMPLED_MORE, *_TABLE_COLUMNS[len(_MAIN_COLUMNS) :]], main


def _slug(name: str) -> str:
    from workbench.registry import slug

    return slug(name)


def _table(system: str, frame: pd.DataFrame, pages: set[str], columns: Sequence[str], main: Sequence[str]) -> str:
    """The board as a sortable, filterable table; the columns not in ``main`` are hidden until "all columns"; the
    board's files linked beside the filters."""

    def css(c: str) -> str:
        return "more" if c not in main else ""

    head = "".join(f'<th class="{"name " if c in _TEXT_COLUMNS else ""}{css(c)}">{_esc(c)}</th>' for c in columns)
    return _table_shell(system, frame, head, lambda c, row: _cell(c, row, system, pages, css(c)), columns,
                        "performance criteria, provenance", "leaderboard")  # fmt: skip


def _table_shell(folder: str, frame: pd.DataFrame, head: str, cell: Callable[[str, pd.Series], str],
                 columns: Sequence[str], more: str, table_class: str) -> str:  # fmt: skip
    """A board's table with its filters and file links: ``head`` the header cells, ``cell(column, row)`` a cell;
    ``more`` says what "all columns" adds."""
    rows = []
    for _, row in frame.iterrows():
        failed = ' class="failed"' if not str(row["Status"]).startswith("ok") else ""
        cells = "".join(cell(c, row) for c in columns)
        rows.append(f'<tr data-source="{_esc(row["Source"])}"{failed}>{cells}</tr>')
    return (
        f'<div class="filters" id="filter-{folder}"><label>filter <input type="search" placeholder="name, status">'
        '</label><label><input type="checkbox" class="published" checked> published rows</label>'
        f'<label><input type="checkbox" class="more"> all columns ({more})</label>'
        f'<span><a href="{folder}/leaderboard.md">leaderboard.md</a> · <a href="{folder}/leaderboard.csv">'
        "leaderboard.csv</a></span></div>"
        f'<table class="{table_class}" id="table-{folder}" data-filter="filter-{folder}"><thead><tr>{head}</tr>'
        f"</thead><tbody>{''.join(rows)}</tbody></table>"
    )


_CARTPOLE_TABLE = [c for c in CARTPOLE_COLUMNS if not c.endswith(CI_SUFFIX) and c not in
                   ("Protocol", "Config Hash", "Versions", "Platform", "Git Commit")]  # fmt: skip
_CARTPOLE_MAIN = ["Rank", "Controller", "Swing-up Time [s]", "Swing-up Success", *CARTPOLE_ROBUSTNESS_COLUMNS.values()]


def _cartpole_section(system: str, frame: pd.DataFrame, out: Path, pages: set[str]) -> str:
    """The cart-pole's board (`workbench.cartpole_comparison`): its table and the best entry's swing-up GIF."""
    gifs = sorted((out / system).glob("*/swingup.gif"))
    gif = f'<img src="{system}/{gifs[0].parent.name}/swingup.gif" alt="the best swing-up">' if gifs else ""
    return (
        f'<h2 id="{system}">{_esc(system)}</h2><p class="note">Ranked by the EvolSAC paper\'s swing-up time (s, lower '
        "is better; the reference row is the limit of that time on this plant, not an entry); the robustness "
        "columns are our own grid, not the paper's.</p>"
        f"{_table(system, frame, pages, _CARTPOLE_TABLE, _CARTPOLE_MAIN)}{gif}"
    )


def _records(board: Path) -> list[BoardRecord]:
    """The records behind a board (its ``records.json``; none without one)."""
    path = board / "records.json"
    return [BoardRecord.from_json(r) for r in json.loads(path.read_text())] if path.is_file() else []


def _reference_notes(board: Path) -> str:
    """What the board's reference rows are (each record's ``note``: the v2 limit of the performance score)."""
    notes = [f"<b>{_esc(r.controller)}</b> (reference, not ranked): {_esc(r.note)}." for r in _records(board)
             if r.source == REFERENCE_SOURCE and r.note]  # fmt: skip
    return "".join(f'<p class="note">{note}</p>' for note in notes)


def _page(title: str, body: str, depth: int) -> str:
    up = "../" * depth
    return (
        f'<!doctype html><html lang="en"><head><meta charset="utf-8"><title>{_esc(title)}</title>'
        f'<link rel="stylesheet" href="{up}site.css"><script src="{up}site.js" defer></script>'
        f'<link rel="icon" href="data:,"></head><body>{body}</body></html>'
    )


def _bar_chart(frame: pd.DataFrame, path: Path, system: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = frame[frame["Final Score"].notna()].iloc[::-1]
    fig, ax = plt.subplots(figsize=(8, 0.35 * len(ok) + 1.2))
    colours = ["#b0b0b0" if s == "published" else "#4a7fb5" for s in ok["Source"]]
    if "Final Score" + LOW in ok.columns:  # the bootstrap interval: its bounds need not be symmetric
        below = (ok["Final Score"] - ok["Final Score" + LOW]).fillna(0.0).clip(lower=0.0)
        above = (ok["Final Score" + HIGH] - ok["Final Score"]).fillna(0.0).clip(lower=0.0)
        errors: Any = [below.to_numpy(), above.to_numpy()]
    else:  # a board written before it (the half-width of a Student interval)
        errors = ok["Final Score" + CI_SUFFIX].fillna(0.0).to_numpy()
    ax.barh(list(ok["Controller"]), ok["Final Score"], xerr=errors, color=colours, capsize=3)
    ax.set_xlabel("final score (mean over seeds, 95 % interval of the grid's sample; grey: published)")
    ax.set_xlim(0, 1)
    ax.set_title(f"{system}: final scores")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _one_row_table(columns: Sequence[str], row: pd.Series | dict[str, Any]) -> str:
    """A table of one row with the index's headings and its formatting (intervals and tests included)."""
    head = "".join(f"<th>{_esc(c)}</th>" for c in columns)
    cells = "".join(_page_cell(c, row) for c in columns)
    return f'<table class="leaderboard"><thead><tr>{head}</tr></thead><tbody><tr>{cells}</tr></tbody></table>'


def _page_cell(column: str, row: pd.Series | dict[str, Any]) -> str:
    """A board's figure on a controller page: the value with its interval (bootstrap bounds below it, or ``±``
    the cart-pole's half-width), a test's mark with its p-value, or the value alone."""
    value = row.get(column, math.nan)
    if column in _NEXT_P:
        return _next_cell(pd.Series(row) if isinstance(row, dict) else row, column)
    if column + LOW in row:
        low, high = row.get(column + LOW, math.nan), row.get(column + HIGH, math.nan)
        text, title = format_bounds(column, value, low, high)
        tip = f' title="{_esc(title)}"' if title else ""
        return f"<td{tip}>{_esc(text)}{_bounds_line(column, value, low, high)}</td>"
    if column + CI_SUFFIX in row:
        text, title = format_interval(column, value, row.get(column + CI_SUFFIX, math.nan))
        return f'<td title="{_esc(title)}">{_esc(text)}</td>' if title else f"<td>{_esc(text)}</td>"
    return f"<td>{_esc(format_value(column, value))}</td>"


def _seed_table(record: BoardRecord, columns: dict[str, str], frame_row: pd.Series | None, v2: bool) -> str:
    """Each seed's robustness under the index's headings (percentages; the overall score and, on the v2 boards,
    the seed's final score as fractions), and the board's figures with their intervals below them."""
    seeds = seed_scores(record)
    if not seeds:
        return "<p>no robustness run</p>"
    shown = [*columns.values(), *(["Final Score"] if v2 else [])]
    table = _per_seed_table(seeds, columns, seed_finals(record) if v2 else {})
    bounds = frame_row is not None and shown[-1] + LOW in frame_row.index  # a v2 board with bootstrap intervals
    if bounds:
        note = ("The board's row: the mean over the seeds and its 95 % interval, a stratified bootstrap of each "
                "test's runs (the noise tests' levels) pooled over the seeds, the model, responsiveness and delay "
                "tests (the same runs under every seed) counted once; a figure without one: every unit of the "
                "test succeeded, or none did.")  # fmt: skip
    else:
        unseeded = "the model, responsiveness and delay tests" if v2 else "the factors other than the noises"
        note = f"A figure without ± in the mean row is the same on every seed ({unseeded} draw nothing from the seed)."
    if frame_row is not None and (bounds or len(seeds) > 1):
        label = "board [95 %]" if bounds else "mean ± 95 %"
        table += f'<tr class="mean"><td>{label}</td>{"".join(_page_cell(c, frame_row) for c in shown)}</tr>'
    head = "".join(f"<th>{_esc(c)}</th>" for c in shown)
    return (f'<table class="leaderboard"><thead><tr><th>seed</th>{head}</tr></thead><tbody>{table}</tbody>'
            f'</table><p class="note">{note}</p>')  # fmt: skip


def _per_seed_table(seeds: dict[int, Any], columns: dict[str, str], finals: dict[int, float]) -> str:
    """The rows of each seed's robustness (and, given ``finals``, its final score)."""
    rows = []
    for seed in sorted(seeds):
        cells = [format_value(name, seeds[seed][key] * (1.0 if key == "overall" else 100.0))
                 for key, name in columns.items()]  # fmt: skip
        if finals:
            cells.append(format_value("Final Score", finals[seed]))
        rows.append(f"<tr><td>{seed}</td>" + "".join(f"<td>{_esc(c)}</td>" for c in cells) + "</tr>")
    return "".join(rows)


def _resampled_section(record: BoardRecord, frame_row: pd.Series | None) -> str:
    """Our resampled grid's figures on a v2 controller page (none without them): each held-out seed's sub-scores,
    and the board's resampled robustness and final score with their intervals and test."""
    from workbench.scores import final_score

    figure = record.figure("resampled")
    scores = {int(k): v for k, v in (figure.get("scores") or {}).items()}
    if not scores:
        return ""
    perf = record.figure("performance").get("score", math.nan)
    finals = {seed: final_score(perf, v["overall"]) for seed, v in scores.items()}
    shown = [*ROBUSTNESS_COLUMNS.values(), "Final Score"]
    head = "".join(f"<th>{_esc(c)}</th>" for c in shown)
    table = _per_seed_table(scores, ROBUSTNESS_COLUMNS, finals)
    summary = ""
    if frame_row is not None and finite_number(frame_row.get(RESAMPLED_FINAL)):
        summary = _one_row_table([RESAMPLED_FINAL, RESAMPLED_MARK, RESAMPLED_ROBUSTNESS], frame_row)
    return (
        f"<h2>Resampled grid (ours, not official: {_esc(figure.get('protocol', ''))}), per held-out seed</h2>"
        f"{summary}"
        f'<table class="leaderboard"><thead><tr><th>seed</th>{head}</tr></thead><tbody>{table}</tbody></table>'
        '<p class="note">'
        "The v2 grid's tests, ranges, repetitions and success rule with every test's points drawn from the seed "
        "(<code>workbench robustness --protocol v2-resampled</code>): no part of its robustness is the same under "
        "every seed. Its intervals: a stratified bootstrap of every run of every held-out seed.</p>"
    )


def _controller_page(system: str, record: BoardRecord, folder: Path, frame_row: pd.Series | None) -> str:
    """A controller's page: its figures, the board's figures with the index's headings, rounding and units, each
    seed's robustness, its configuration and what computed it."""
    name = record.controller
    v2 = "swingup" not in record.figures
    figures = "".join(f'<figure><img src="{f}" alt="{_esc(cap)}"><figcaption>{_esc(cap)}</figcaption></figure>'
                      for f, cap in _FIGURES["v2" if v2 else "cartpole"] if (folder / f).is_file())  # fmt: skip
    row: pd.Series | dict[str, Any] = frame_row if frame_row is not None else {}
    info = _registry_info(name)
    description = f'<p class="description">{_esc(info["description"])}</p>' if info.get("description") else ""
    if v2:
        summary = _one_row_table(["Final Score", "≈ Next", "RealAI Score", "Overall Robustness Score",
                                  COMBINED_COLUMN], row) if frame_row is not None else ""  # fmt: skip
        performance = (
            "<h2>Performance (v2 performance protocol: one noise-free run)</h2>"
            + _one_row_table(list(PERFORMANCE_COLUMNS.values()), row if frame_row is not None else
                             {n: record.figure("performance").get(k) for k, n in PERFORMANCE_COLUMNS.items()})
        )  # fmt: skip
        robustness = "<h2>Robustness per seed (v2 robustness grid, 722 runs a seed)</h2>" + _seed_table(
            record, ROBUSTNESS_COLUMNS, frame_row, v2=True
        )
        combined = record.figure("combined")
        if combined:
            robustness += (
                f"<p>{_esc(COMBINED_COLUMN)}: {100 * combined['success_fraction']:.1f} % of {_esc(combined['runs'])} "
                "runs end balanced (our combined-disturbance test, not official, not in the final score; "
                f"<code>workbench robustness --protocol combined</code>, seed {_esc(combined['seed'])}).</p>"
            )
        robustness += _resampled_section(record, frame_row)
        bound = ("bound [Nm]", record.bound)
    else:
        summary = ""
        swingup = record.figure("swingup")
        values = row if frame_row is not None else {n: swingup.get(k) for k, n in CARTPOLE_SWINGUP_COLUMNS.items()}
        performance = "<h2>Swing-up (cartpole-swingup: from hanging at rest, 3 s)</h2>" + _one_row_table(
            list(CARTPOLE_SWINGUP_COLUMNS.values()), values
        )
        robustness = "<h2>Robustness per seed (our cart-pole grid, 84 runs a seed)</h2>" + _seed_table(
            record, CARTPOLE_ROBUSTNESS_COLUMNS, frame_row, v2=False
        )
        bound = ("bound [N]", record.bound)
    config = {"spec": name, bound[0]: bound[1], "protocol": record.protocol, "config hash": record.key[:12],
              **info}  # fmt: skip
    seeds = record.robustness_seeds
    files = [f for f in ("trajectory.csv.gz",) if (folder / f).is_file()]
    files += [f"robustness/seed-{s}.json.gz" for s in sorted(seeds, key=int)
              if (folder / f"robustness/seed-{s}.json.gz").is_file()]  # fmt: skip
    links = " · ".join(f'<a href="{_esc(f)}">{_esc(f)}</a>' for f in files)
    status_line = "" if record.ok else f'<p class="failed">{_esc(record.status)}: {_esc(record.error)}</p>'
    body = (
        f'<p><a href="../../index.html">← all leaderboards</a></p><h1>{_esc(name)} <small>({_esc(system)})</small></h1>'
        f'{description}{status_line}{summary}{performance}{robustness}<div class="figures">{figures}</div>'
        "<h2>Configuration</h2><dl>"
        + "".join(f"<dt>{_esc(k)}</dt><dd><code>{_esc(v)}</code></dd>" for k, v in config.items())
        + "</dl><h2>Provenance</h2><dl>"
        + "".join(f"<dt>{_esc(k)}</dt><dd>{_esc(v)}</dd>" for k, v in _provenance(record).items())
        + f"</dl><h2>Files</h2><p>{links}</p>"
    )
    return _page(f"{name} on the {system}", body, depth=2)


def _provenance(record: BoardRecord) -> dict[str, str]:
    prov = record.provenance
    commit = prov.get("git_commit", "")
    return {
        "computed at commit": _commit_note(commit),
        "platform": " | ".join(record.platforms or [prov.get("platform", "")]),
        "versions": " ".join(f"{k}={v}" for k, v in sorted((prov.get("versions") or {}).items())),
        "seeds": " ".join(str(s) for s in record.seeds) or "-",
    }


def _commit_note(commit: str) -> str:
    what = ("the checkout whose code computed these figures (a cached result is kept while every file it depends on "
            "is unchanged, so it can be older than the site)")  # fmt: skip
    return f"{commit}: {what}" if commit else f"unknown (not computed in a git checkout); {what}"


def _registry_info(name: str) -> dict[str, str]:
    from workbench import registry

    if name not in registry.names():
        return {}
    entry = registry.entry(name)
    return {"entry point": entry.entry_point, "description": entry.description}


def _pages(out: Path, system: str, frame: pd.DataFrame) -> set[str]:
    """Write a page for each record of ``out/<system>/records.json`` that has a folder; their folder names."""
    rows = {str(r["Controller"]): r for _, r in frame.iterrows()}
    pages = set()
    for record in _records(out / system):
        folder = out / system / _slug(record.controller)
        if folder.is_dir():
            page = _controller_page(system, record, folder, rows.get(record.controller))
            atomic_write(folder / "index.html", page)
            pages.add(folder.name)
    return pages


# -- the v3 boards (`workbench.suites.v3.suite`: ``<system>-v3/``) ---------------------------------------------------

#: The v3 board's columns on the site, each with who it belongs to: the official rules' figures, ours (the seeded
#: variant, not official) or neither; `_V3_MORE` behind the "all columns" switch.
_V3_COLUMNS = {"Rank": "", "Controller": "", "Source": "", "Score official": "official",
               "Uptime official [s]": "official", "#swingups official": "official",
               "Score v3-seeded (ours)": "ours", "Seeds": "ours", "Status": ""}  # fmt: skip
_V3_MORE = ("Status",)
_V3_DIGITS = {"Score official": 3, "Uptime official [s]": 2, "Score v3-seeded (ours)": 3}
_V3_TITLES = {
    "official": "the official rules under the legacy schedule of the system's seed (one 60 s run)",
    "ours": "ours, not official: one 60 s run per seed with its own schedule; mean ± 95 % interval (Student t)",
}


def _is_v3_board(frame: pd.DataFrame) -> bool:
    from workbench.suites.v3.suite import COLUMNS

    return set(COLUMNS) <= set(frame.columns)


def _v3_cell(column: str, row: pd.Series, folder: str, pages: set[str], css: str) -> str:
    value: Any = row.get(column)
    attr = f' class="{css}"' if css else ""
    if column == "Controller":
        return _cell(column, row, folder, pages, css)
    if column == "Score v3-seeded (ours)":
        half = row.get("Score v3-seeded CI", math.nan)
        text, title = _v3_seeded_text(value, half)
        tip = f' title="{_esc(title)}"' if title else ""
        return f'<td{attr} data-value="{_esc(value)}"{tip}>{text}{_whisker(value, value - half, value + half)}</td>'
    if column in _V3_DIGITS:
        return f'<td{attr} data-value="{_esc(value)}">{_number(value, _V3_DIGITS[column])}</td>'
    if column in ("Rank", "#swingups official"):
        return f'<td{attr} data-value="{_esc(value)}">{int(value) if finite_number(value) else "-"}</td>'
    return f'<td class="name {css}">{_esc(format_value(column, value))}</td>'


def _v3_seeded_text(mean: Any, half: Any) -> tuple[str, str]:
    """``(text, title)`` of the seeded mean: ``"mean ± half"`` at the board's 3 decimals, or the mean alone
    (one seed)."""
    if not finite_number(mean):
        return "-", ""
    if finite_number(half) and half > 0:
        return f"{mean:.3f} ± {half:.3f}", "mean ± half-width of the 95 % interval (Student t) over the seeds"
    return f"{mean:.3f}", "one seed: no interval"


def _v3_table(folder: str, frame: pd.DataFrame, pages: set[str]) -> str:
    """The v3 board as a sortable, filterable table: the official figures and ours told apart by their headings
    (a class and a tooltip each), the seeded mean with its interval as a whisker."""

    def css(c: str) -> str:
        return " ".join(x for x in (_V3_COLUMNS[c], "more" if c in _V3_MORE else "") if x)

    head = "".join(
        f'<th class="{"name " if c in _TEXT_COLUMNS else ""}{css(c)}"'
        + (f' title="{_esc(_V3_TITLES[_V3_COLUMNS[c]])}"' if _V3_COLUMNS[c] else "")
        + f">{_esc(c)}</th>"
        for c in _V3_COLUMNS
    )
    return _table_shell(folder, frame, head, lambda c, row: _v3_cell(c, row, folder, pages, css(c)), list(_V3_COLUMNS),
                        "status", "leaderboard v3")  # fmt: skip


def _v3_section(folder: str, frame: pd.DataFrame, out: Path) -> str:
    """A v3 board (``<system>-v3``): what its columns mean, its table and each computed entry's page."""
    from workbench.suites.base import seed_text
    from workbench.suites.v3.protocol import OFFICIAL_SEEDS

    system = folder.removesuffix("-v3")
    records = _records(out / folder)
    pages = _v3_pages(out, folder, frame, records)
    seeds = sorted({s for r in records for s in r.seeds})
    shown = f"seeds {_esc(seed_text(seeds))}" if seeds else "no seeded runs"
    figures = "".join(
        f'<figure><img src="{folder}/{page}/timeseries.png" alt="{_esc(page)}: the official-mode run">'
        f"<figcaption>{_esc(page)}: the official-mode run (60 s, 50 Hz samples)</figcaption></figure>"
        for page in sorted(pages)
        if (out / folder / page / "timeseries.png").is_file()
    )
    return (
        f'<h2 id="{folder}">{_esc(system)}: AI Olympics v3 (ICRA 2025) <small>({shown})</small></h2>'
        '<p class="note">One 60 s run from hanging at rest under 15 resets (a PID drives the links for 0.2 s towards '
        "a random configuration); score = time with the end effector above 90 % of its reach / 60 s, higher is "
        "better. Ranked by the official-mode score. <b>official</b> columns: the official rules under the legacy "
        f"schedule of seed {OFFICIAL_SEEDS.get(system, '-')} (one draw of a chaotic run: comparable to a published "
        "figure statistically, not bit for bit). <b>ours</b> (v3-seeded, not official): one run per seed with its "
        "own schedule, mean ± 95 % interval (Student t) over the seeds. Grey rows: the official leaderboard's "
        "published figures (official columns only, not recomputed).</p>"
        f'{_v3_table(folder, frame, pages)}<div class="figures">{figures}</div>'
    )


def _v3_pages(out: Path, folder: str, frame: pd.DataFrame, records: Sequence[BoardRecord]) -> set[str]:
    """Write a page for each v3 record that has a folder; their folder names."""
    rows = {str(r["Controller"]): r for _, r in frame.iterrows()}
    pages = set()
    for record in records:
        entry = out / folder / _slug(record.controller)
        if entry.is_dir():
            atomic_write(entry / "index.html", _v3_page(folder, record, entry, rows.get(record.controller)))
            pages.add(entry.name)
    return pages


def _v3_seed_rows(record: BoardRecord, entry: Path) -> list[tuple[int, dict[str, Any]]]:
    """Each seed's criteria: from ``seeded.json.gz`` when it is there, else the record's scores alone."""
    seeded = record.figures.get("seeded") or {}
    seeds, scores = list(seeded.get("seeds") or []), list(seeded.get("scores") or [])
    path = entry / "seeded.json.gz"
    if path.is_file():
        runs = json.loads(gzip.decompress(path.read_bytes())).get("runs") or []
        if len(runs) == len(seeds):
            return list(zip(seeds, runs, strict=True))
    return [(s, {"score": v}) for s, v in zip(seeds, scores, strict=True)]


def _v3_page(folder: str, record: BoardRecord, entry: Path, row: pd.Series | None) -> str:
    """A v3 entry's page: the official-mode figures, each seed's run and the seeded mean, the plot, its
    configuration and what computed it."""
    name = record.controller
    official = record.figures.get("official") or {}
    info = _registry_info(name)
    description = f'<p class="description">{_esc(info["description"])}</p>' if info.get("description") else ""
    status = record.status
    status_line = "" if status == "ok" else f'<p class="failed">{_esc(status)}: {_esc(record.error)}</p>'
    head = "<tr><th>score</th><th>uptime [s]</th><th>#swingups</th></tr>"
    main = (
        f'<h2>Official mode (the official rules, legacy schedule)</h2><table class="leaderboard"><thead>{head}'
        f"</thead><tbody><tr><td>{_number(official.get('score'), 3)}</td><td>{_number(official.get('uptime'), 2)}"
        f"</td><td>{_esc(official.get('swingups', '-'))}</td></tr></tbody></table>"
    )
    seed_rows = "".join(
        f"<tr><td>{_esc(seed)}</td><td>{_number(run.get('score'), 3)}</td><td>{_number(run.get('uptime'), 2)}</td>"
        f"<td>{_esc(run.get('swingups', '-'))}</td></tr>"
        for seed, run in _v3_seed_rows(record, entry)
    )
    if row is not None and finite_number(row.get("Score v3-seeded (ours)")):
        text, title = _v3_seeded_text(row["Score v3-seeded (ours)"], row.get("Score v3-seeded CI", math.nan))
        seed_rows += (
            f'<tr class="mean"><td>mean ± 95 %</td><td title="{_esc(title)}">{_esc(text)}</td><td></td><td></td></tr>'
        )
    seeded = (
        '<h2>v3-seeded (ours, not official): one run per seed</h2><table class="leaderboard"><thead><tr><th>seed</th>'
        f"<th>score</th><th>uptime [s]</th><th>#swingups</th></tr></thead><tbody>{seed_rows}</tbody></table>"
        if seed_rows
        else "<p>no seeded run</p>"
    )
    figure = (
        '<div class="figures"><figure><img src="timeseries.png" alt="the official-mode run"><figcaption>the '
        "official-mode run (60 s; every 10th step of the 2 ms run)</figcaption></figure></div>"
        if (entry / "timeseries.png").is_file()
        else ""
    )
    config = {"spec": name, "bound [Nm]": record.bound, "protocol": record.protocol,
              "config hash": record.key[:12], **info}  # fmt: skip
    files = [f for f in ("trajectory-50hz.csv.gz", "seeded.json.gz") if (entry / f).is_file()]
    links = " · ".join(f'<a href="{_esc(f)}">{_esc(f)}</a>' for f in files)
    body = (
        f'<p><a href="../../index.html#{folder}">← all leaderboards</a></p><h1>{_esc(name)} <small>({_esc(folder)})'
        f"</small></h1>{description}{status_line}{main}{seeded}{figure}<h2>Configuration</h2><dl>"
        + "".join(f"<dt>{_esc(k)}</dt><dd><code>{_esc(v)}</code></dd>" for k, v in config.items())
        + "</dl><h2>Provenance</h2><dl>"
        + "".join(f"<dt>{_esc(k)}</dt><dd>{_esc(v)}</dd>" for k, v in _provenance(record).items())
        + f'</dl><h2>Files</h2><p>{links}</p><p class="note">trajectory-50hz.csv.gz: every 10th step of the '
        "official-mode run, rounded to 1e-4 (for plots; not the full run).</p>"
    )
    return _page(f"{name} on the {folder}", body, depth=2)


def write_site(out: str | Path, systems: Sequence[str] | None = None) -> Path:
    """Write ``out/index.html`` (every system's leaderboard), the bar charts and the controller pages."""
    out = Path(out)
    systems = systems or sorted(p.parent.name for p in out.glob("*/leaderboard.csv"))
    for name in ("site.css", "site.js"):
        atomic_write(out / name, resources.files("workbench").joinpath(f"site/{name}").read_text())
    sections = []
    for system in systems:
        frame = pd.read_csv(out / system / "leaderboard.csv", keep_default_na=True)
        if _is_v3_board(frame):
            sections.append(_v3_section(system, frame, out))
            continue
        if set(CARTPOLE_COLUMNS) <= set(frame.columns):
            sections.append(_cartpole_section(system, frame, out, _pages(out, system, frame)))
            continue
        if COMBINED_COLUMN not in frame.columns:  # a board from before the combined test: its cells are empty
            frame[COMBINED_COLUMN] = math.nan
        if "Next p" not in frame.columns:
            frame["Next p"] = math.nan
        interval = {"Final Score" + LOW, "Final Score" + CI_SUFFIX} & set(frame.columns)  # ± : before the bootstrap
        if not set(_TABLE_COLUMNS) <= set(frame.columns) or not interval:  # written by an older version
            sections.append(f"<h2>{_esc(system)}</h2><p>The leaderboard of this system was written by an older "
                            "version of the workbench: run <code>workbench compare</code> again.</p>")  # fmt: skip
            continue
        pages = _pages(out, system, frame)
        _bar_chart(frame, out / system / "final_scores.png", system)
        columns, main = _v2_columns(frame)
        sections.append(
            f'<h2 id="{system}">{_esc(system)}</h2>'
            f"{_table(system, frame, pages, columns, main)}{_reference_notes(out / system)}"
            f'<img src="{system}/final_scores.png" alt="final scores of the {_esc(system)} with intervals">'
        )
    body = (
        '<h1>workbench leaderboards</h1><p class="note">The AI Olympics v2 boards are ranked by the final score (mean '
        "of the RealAI performance score and the overall robustness), with its 95 % interval below it; grey rows: "
        "the official leaderboard's published figures. The cart-pole and v3 boards say below how they rank. "
        '<a href="#reading">How to read the boards</a></p>'
        + "".join(sections)
        + '<h2 id="reading">How to read the boards</h2><p class="note">Final score = mean of the RealAI '
        "performance score and the overall robustness score. Robustness figures: the mean over the seeds (the "
        "official figure), ranked by the mean, with its 95 % interval [low, high] below it: a stratified bootstrap "
        "of the grid's own sample, each test's runs (the noise tests' levels) resampled within the test and pooled "
        "over the seeds, the model, responsiveness and delay tests (the same runs under every seed) counted once. A "
        "figure without an interval: every unit of its test succeeded, or none did (no resample can differ), or a "
        "published row. The bars show the mean on a 0-1 scale and its interval as a whisker (at least 3 px wide so "
        "that a narrow one stays visible). ≈ Next: ≈ not significantly different from the next computed row (5 %: "
        "a paired bootstrap on the shared runs when both rows carry their runs' successes, else an unpaired one "
        "from the sub-scores' counts; hover for the p-value and the test), ≠ different, n/a no test. Grey rows are "
        "the official leaderboard's published figures (not recomputed). Combined [%]: our own combined-disturbance "
        "test (not official, not in the final score; 200 runs, every disturbance at once). Resampled Final and "
        "Resampled ≈ Next (with Resampled Robustness and its seeds behind “all columns”), on a board that has them: "
        "our resampled grid (not official), the v2 grid with every test's points drawn from held-out seeds, with "
        "the same bootstrap. Click a column header to sort, type to filter; “all columns” shows the performance "
        "criteria and the provenance.</p>"
    )
    index = out / "index.html"
    atomic_write(index, _page("workbench leaderboards", body, depth=0))
    return index


def browse(index: str | Path, screenshot: str | Path | None = None, *, width: int = 1400) -> dict[str, Any]:
    """Open ``index`` in headless Chromium (Debian's ``/usr/bin/chromium``, driven by Playwright) over a local
    HTTP server on 127.0.0.1, in a window ``width`` px wide, and report what a reader would meet: console
    errors, how wide the page is, whether the "all columns" switch shows the hidden columns, whether a click on
    the first table's "RealAI Score" header sorts its rows by it, and every link and image that does not resolve.

    Returns
    -------
    dict
        ``console_errors`` (list), ``page_width`` (int, px: the index's scroll width with the default columns;
        at most ``width`` when every table fits the window), ``more_columns`` (bool: "all columns" showed the
        first table's hidden columns), ``reordered`` (bool), ``broken_links`` (list), ``broken_images`` (list),
        ``pages`` (the pages visited).
    """
    import functools
    import threading
    import urllib.request
    from urllib.parse import urljoin

    from playwright.sync_api import sync_playwright

    index = Path(index).resolve()
    handler = functools.partial(_QuietHandler, directory=str(index.parent))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    base = f"http://127.0.0.1:{server.server_address[1]}/"
    report: dict[str, Any] = {"console_errors": [], "broken_links": [], "broken_images": [], "pages": []}
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": width, "height": 1000})
            errors: list[str] = report["console_errors"]

            def on_console(message: Any) -> None:
                if message.type == "error":
                    errors.append(message.text)

            page.on("console", on_console)
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto(base + index.name, wait_until="load")
            if screenshot is not None:
                page.screenshot(path=str(screenshot), full_page=False)
            report["page_width"] = page.evaluate("document.documentElement.scrollWidth")
            report["more_columns"] = _more_columns(page)
            report["reordered"] = _click_reorders(page)
            to_visit = [base + index.name] + [urljoin(base, h) for h in _links(page) if h.endswith(".html")]
            for url in dict.fromkeys(to_visit):
                page.goto(url, wait_until="load")
                report["pages"].append(url)
                broken = page.eval_on_selector_all("img", _BROKEN_IMAGES)
                report["broken_images"] += [f"{url}: {src}" for src in broken]
                for href in _links(page):
                    target = urljoin(url, href)
                    try:
                        urllib.request.urlopen(urllib.request.Request(target, method="HEAD"), timeout=10).close()
                    except OSError as exc:
                        report["broken_links"].append(f"{url} -> {href}: {exc}")
            browser.close()
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)
    return report


_BROKEN_IMAGES = "imgs => imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src)"
#: Debian's Chromium, and the flags this machine's closed network needs (no background connections).
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]  # fmt: skip


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    """A static file server without its per-request log lines."""

    def log_message(self, format: str, *args: Any) -> None:
        pass


def _links(page: Any) -> list[str]:
    hrefs: list[str] = page.eval_on_selector_all("a[href]", "as => as.map(a => a.getAttribute('href'))")
    return [h for h in hrefs if not h.startswith(("#", "data:"))]


def _more_columns(page: Any) -> bool:
    """Tick the first table's "all columns" switch: do its hidden headers show (and hide again when unticked)?"""
    hidden = "table.leaderboard th.more"
    if page.locator(hidden).count() == 0:
        return False
    before = page.locator(hidden).first.is_visible()
    page.locator(".filters input.more").first.check()
    shown = page.locator(hidden).first.is_visible()
    page.locator(".filters input.more").first.uncheck()
    return bool(not before and shown and not page.locator(hidden).first.is_visible())


def _click_reorders(page: Any) -> bool:
    """Click the first table's "RealAI Score" header: do the rows come in another order, sorted by it?"""
    table = "table.leaderboard"
    names = f"Array.from(document.querySelector('{table}').tBodies[0].rows).map(r => r.cells[1].textContent)"
    header = page.locator(f"{table} th:text-is('RealAI Score')")
    if header.count() == 0:  # the first table is not a v2 board (a folder of v3 boards only)
        return False
    before = page.evaluate(names)
    header.first.click()
    after = page.evaluate(names)
    column = _TABLE_COLUMNS.index("RealAI Score")  # the first table is a v2 board
    values = page.evaluate(f"Array.from(document.querySelector('{table}').tBodies[0].rows)"
                           f".map(r => parseFloat(r.cells[{column}].dataset.value))")  # fmt: skip
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return bool(after != before and finite == sorted(finite))


def main() -> None:
    parser = argparse.ArgumentParser(description="Write the HTML site of a reports folder (and check it).")
    parser.add_argument("reports", nargs="?", default="reports")
    parser.add_argument("--screenshot", help="also open it in headless Chromium, check it, save a screenshot")
    args = parser.parse_args()
    index = write_site(args.reports)
    print(f"wrote {index}")
    if args.screenshot:
        report = browse(index, args.screenshot)
        print(json.dumps({k: v for k, v in report.items() if k != "pages"}, indent=1), f"{len(report['pages'])} pages")


if __name__ == "__main__":
    main()
