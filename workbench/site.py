"""A static HTML site of the leaderboards: ``reports/index.html`` and one page per controller.

A consumer of what `workbench.comparison.compare` wrote (``<system>/leaderboard.csv`` and
``<system>/records.json``); no simulation here. Static files only (a stylesheet and a small script shipped with
the package, copied beside the pages), no CDN: it works offline and from the file system. Regenerate it with
``python -m workbench.site reports`` (`workbench compare` does it after every run); ``--screenshot FILE`` also
opens it in headless Chromium and checks it (`browse`).
"""

from __future__ import annotations

import argparse
import html
import http.server
import json
import math
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import pandas as pd

from workbench.leaderboard import (
    CARTPOLE_COLUMNS,
    CARTPOLE_ROBUSTNESS_COLUMNS,
    CI_SUFFIX,
    COMBINED_COLUMN,
    INTERVAL_COLUMNS,
    PERFORMANCE_COLUMNS,
    ROBUSTNESS_COLUMNS,
    interval_digits,
    with_interval,
)
from workbench.models.tables import atomic_write

__all__ = ["browse", "write_site"]

_TABLE_COLUMNS = ["Rank", "Controller", "Source", "Final Score", "≈ Next", "RealAI Score", "Overall Robustness Score",
                  *[c for c in ROBUSTNESS_COLUMNS.values() if c != "Overall Robustness Score"], COMBINED_COLUMN,
                  *[c for c in PERFORMANCE_COLUMNS.values() if c != "RealAI Score"], "Seeds", "Plant Torque [Nm]",
                  "Status"]  # fmt: skip
_FIGURES = (("timeseries.png", "performance run (10 s)"), ("robustness.png", "robustness over the seeds"),
            ("swingup.gif", "swing-up"))  # fmt: skip


def _esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _number(value: Any, digits: int) -> str:
    return "-" if value is None or (isinstance(value, float) and not math.isfinite(value)) else f"{value:.{digits}f}"


def _whisker(mean: float, half: float) -> str:
    """An inline SVG bar (0 .. 1 over 100 px) with the interval as a whisker."""
    if not math.isfinite(mean):
        return ""
    x = max(0.0, min(1.0, mean)) * 100
    bar = f'<rect x="0" y="3" width="{x:.1f}" height="8" fill="#4a7fb5"/>'
    if math.isfinite(half) and half > 0:
        lo, hi = max(0.0, mean - half) * 100, min(1.0, mean + half) * 100
        bar += f'<line x1="{lo:.1f}" x2="{hi:.1f}" y1="7" y2="7" stroke="#111" stroke-width="1.5"/>'
        bar += "".join(f'<line x1="{v:.1f}" x2="{v:.1f}" y1="3" y2="11" stroke="#111"/>' for v in (lo, hi))
    return f'<svg class="whisker" width="104" height="14" role="img" aria-label="{mean:.3f}">{bar}</svg>'


def _cell(column: str, row: pd.Series, system: str, pages: set[str]) -> str:
    value = row[column]
    if column == "Controller":
        name = _esc(value)
        slug = _slug(str(value))
        link = f'<a href="{system}/{slug}/index.html">{name}</a>' if slug in pages else name
        return f'<td class="name" data-value="{name}">{link}</td>'
    if column in INTERVAL_COLUMNS:
        half = row.get(column + CI_SUFFIX, math.nan)
        text = with_interval(value, half, interval_digits(column)) or "-"
        whisker = _whisker(value, half) if column == "Final Score" else ""
        return f'<td data-value="{_esc(value)}">{text} {whisker}</td>'
    if column in _CARTPOLE_INTERVALS:
        text = with_interval(value, row.get(column + CI_SUFFIX, math.nan), _CARTPOLE_INTERVALS[column]) or "-"
        return f'<td data-value="{_esc(value)}">{text}</td>'
    if isinstance(value, float):
        digits = 3 if column in ("RealAI Score", "Torque Smoothness [Nm]") else 1 if column == COMBINED_COLUMN else 2
        return f'<td data-value="{_esc(value)}">{_number(value, digits)}</td>'
    missing = value is None or (isinstance(value, float) and math.isnan(value))
    return f'<td class="name">{_esc("" if missing else value)}</td>'


def _slug(name: str) -> str:
    from workbench.registry import slug

    return slug(name)


def _table(system: str, frame: pd.DataFrame, pages: set[str], columns: Sequence[str] = _TABLE_COLUMNS) -> str:
    head = "".join(f'<th class="{"name" if c in ("Controller", "Source", "Status", "Seeds") else ""}">{_esc(c)}</th>'
                   for c in columns)  # fmt: skip
    rows = []
    for _, row in frame.iterrows():
        css = ' class="failed"' if str(row["Status"]).startswith("failed") else ""
        cells = "".join(_cell(c, row, system, pages) for c in columns)
        rows.append(f'<tr data-source="{_esc(row["Source"])}"{css}>{cells}</tr>')
    return (
        f'<div class="filters" id="filter-{system}"><label>filter <input type="search" placeholder="name, status">'
        '</label><label><input type="checkbox" checked> published rows</label></div>'
        f'<table class="leaderboard" id="table-{system}" data-filter="filter-{system}"><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(rows)}</tbody></table>"
    )


#: The cart-pole board's interval columns (`workbench.leaderboard.cartpole_leaderboard_frame`) and decimals.
_CARTPOLE_INTERVALS = {c: 3 if c == "Overall Robustness" else 1 for c in CARTPOLE_ROBUSTNESS_COLUMNS.values()}
_CARTPOLE_TABLE = [c for c in CARTPOLE_COLUMNS if not c.endswith(CI_SUFFIX) and c not in
                   ("Protocol", "Config Hash", "Versions", "Platform", "Git Commit")]  # fmt: skip


def _cartpole_section(system: str, frame: pd.DataFrame, out: Path) -> str:
    """The cart-pole's board (`workbench.cartpole_comparison`): its table and the best entry's swing-up GIF."""
    gifs = sorted((out / system).glob("*/swingup.gif"))
    gif = f'<img src="{system}/{gifs[0].parent.name}/swingup.gif" alt="the best swing-up">' if gifs else ""
    return (
        f'<h2 id="{system}">{_esc(system)}</h2><p class="note">Ranked by the EvolSAC paper\'s swing-up time (s, lower '
        "is better; the reference row is the time-optimal bound); the robustness columns are our own grid, not the "
        f'paper\'s. <a href="{system}/leaderboard.md">leaderboard.md</a> · <a href="{system}/leaderboard.csv">'
        f"leaderboard.csv</a></p>{_table(system, frame, set(), _CARTPOLE_TABLE)}{gif}"
    )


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
    half = ok["Final Score" + CI_SUFFIX].fillna(0.0)
    ax.barh(list(ok["Controller"]), ok["Final Score"], xerr=half, color=colours, capsize=3)
    ax.set_xlabel("final score (mean over seeds, 95 % interval; grey: published)")
    ax.set_xlim(0, 1)
    ax.set_title(f"{system}: final scores")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _controller_page(system: str, record: dict[str, Any], folder: Path) -> str:
    name = record["controller"]
    figures = "".join(f'<figure><img src="{f}" alt="{_esc(cap)}"><figcaption>{_esc(cap)}</figcaption></figure>'
                      for f, cap in _FIGURES if (folder / f).is_file())  # fmt: skip
    seeds = record.get("robustness_seeds") or {}
    keys = list(ROBUSTNESS_COLUMNS)
    seed_rows = "".join(
        f"<tr><td>{_esc(s)}</td>" + "".join(f"<td>{_number(v[k], 3)}</td>" for k in keys) + "</tr>"
        for s, v in sorted(seeds.items(), key=lambda kv: int(kv[0]))
    )
    head = "".join(f"<th>{_esc(k)}</th>" for k in keys)
    seed_table = "<p>no robustness run</p>"
    if seeds:
        seed_table = (
            f'<table class="leaderboard"><thead><tr><th>seed</th>{head}</tr></thead><tbody>{seed_rows}</tbody></table>'
        )
    combined = record.get("combined")
    if combined:
        seed_table += (
            f"<p>Combined-disturbance test (ours, not official; <code>workbench robustness --protocol combined</code>, "
            f"seed {_esc(combined['seed'])}): {100 * combined['success_fraction']:.1f} % of {_esc(combined['runs'])} "
            "runs end balanced.</p>"
        )
    perf = record.get("performance") or {}
    perf_table = "".join(f"<dt>{_esc(k)}</dt><dd>{_esc(v)}</dd>" for k, v in perf.items())
    config = {"spec": name, "plant torque [Nm]": record.get("plant_torque"), "protocol": record.get("protocol"),
              "config hash": record.get("key", "")[:12], **_registry_info(name)}  # fmt: skip
    files = [f for f in ("trajectory.csv.gz",) if (folder / f).is_file()]
    files += [
        f"robustness/seed-{s}.json.gz"
        for s in sorted(seeds, key=int)
        if (folder / f"robustness/seed-{s}.json.gz").is_file()
    ]
    links = " · ".join(f'<a href="{_esc(f)}">{_esc(f)}</a>' for f in files)
    body = (
        f'<p><a href="../../index.html">← all leaderboards</a></p><h1>{_esc(name)} <small>({_esc(system)})</small></h1>'
        f'<p class="note">status: {_esc(record.get("status"))} {_esc(record.get("error", ""))}</p>'
        f'<div class="figures">{figures}</div><h2>Performance (v2)</h2><dl>{perf_table}</dl>'
        f"<h2>Robustness per seed</h2>{seed_table}<h2>Configuration</h2><dl>"
        + "".join(f"<dt>{_esc(k)}</dt><dd><code>{_esc(v)}</code></dd>" for k, v in config.items())
        + "</dl><h2>Provenance</h2><dl>"
        + "".join(f"<dt>{_esc(k)}</dt><dd>{_esc(v)}</dd>" for k, v in _provenance(record).items())
        + f"</dl><h2>Files</h2><p>{links}</p>"
    )
    return _page(f"{name} on the {system}", body, depth=2)


def _provenance(record: dict[str, Any]) -> dict[str, str]:
    prov = record.get("provenance") or {}
    return {
        "git commit": prov.get("git_commit", ""),
        "platform": " | ".join(record.get("platforms") or [prov.get("platform", "")]),
        "versions": " ".join(f"{k}={v}" for k, v in sorted((prov.get("versions") or {}).items())),
        "seeds": " ".join(str(s) for s in record.get("seeds", [])),
    }


def _registry_info(name: str) -> dict[str, str]:
    from workbench import registry

    if name not in registry.names():
        return {}
    entry = registry.entry(name)
    return {"entry point": entry.entry_point, "description": entry.description}


def write_site(out: str | Path, systems: Sequence[str] | None = None) -> Path:
    """Write ``out/index.html`` (every system's leaderboard), the bar charts and the controller pages."""
    out = Path(out)
    systems = systems or sorted(p.parent.name for p in out.glob("*/leaderboard.csv"))
    for name in ("site.css", "site.js"):
        atomic_write(out / name, resources.files("workbench").joinpath(f"site/{name}").read_text())
    sections = []
    for system in systems:
        frame = pd.read_csv(out / system / "leaderboard.csv", keep_default_na=True)
        if set(CARTPOLE_COLUMNS) <= set(frame.columns):
            sections.append(_cartpole_section(system, frame, out))
            continue
        if COMBINED_COLUMN not in frame.columns:  # a board from before the combined test: its cells are empty
            frame[COMBINED_COLUMN] = math.nan
        if not {*_TABLE_COLUMNS, "Final Score" + CI_SUFFIX} <= set(frame.columns):  # written by an older version
            sections.append(f"<h2>{_esc(system)}</h2><p>The leaderboard of this system was written by an older "
                            "version of the workbench: run <code>workbench compare</code> again.</p>")  # fmt: skip
            continue
        records_path = out / system / "records.json"
        records = json.loads(records_path.read_text()) if records_path.is_file() else []
        pages = set()
        for record in records:
            folder = out / system / _slug(record["controller"])
            if folder.is_dir():
                atomic_write(folder / "index.html", _controller_page(system, record, folder))
                pages.add(folder.name)
        _bar_chart(frame, out / system / "final_scores.png", system)
        sections.append(
            f'<h2 id="{system}">{_esc(system)}</h2><p><a href="{system}/leaderboard.md">leaderboard.md</a> · '
            f'<a href="{system}/leaderboard.csv">leaderboard.csv</a></p>{_table(system, frame, pages)}'
            f'<img src="{system}/final_scores.png" alt="final scores of the {_esc(system)} with intervals">'
        )
    body = (
        '<h1>AI Olympics v2 leaderboards (workbench)</h1><p class="note">Final score = mean of the RealAI '
        "performance score and the overall robustness score. Robustness figures: mean over the seeds ± the "
        "half-width of the 95 % interval (Student t), ranked by the mean; ≈ marks a row not significantly "
        "different from the next computed row (paired t test, 5 %). Grey rows are the official leaderboard's "
        "published figures (not recomputed). Combined [%]: our own combined-disturbance test (not official, not in "
        "the final score; 200 runs, every disturbance at once). Click a column header to sort; type to filter.</p>"
        + "".join(sections)
    )
    index = out / "index.html"
    atomic_write(index, _page("AI Olympics v2 leaderboards", body, depth=0))
    return index


def browse(index: str | Path, screenshot: str | Path | None = None) -> dict[str, Any]:
    """Open ``index`` in headless Chromium (Debian's ``/usr/bin/chromium``, driven by Playwright) over a local
    HTTP server on 127.0.0.1, and report what a reader would meet: console errors, whether a click on the
    first table's "RealAI Score" header sorts its rows by it, and every link and image that does not resolve.

    Returns
    -------
    dict
        ``console_errors`` (list), ``reordered`` (bool), ``broken_links`` (list), ``broken_images`` (list),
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
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            errors: list[str] = report["console_errors"]

            def on_console(message: Any) -> None:
                if message.type == "error":
                    errors.append(message.text)

            page.on("console", on_console)
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto(base + index.name, wait_until="load")
            if screenshot is not None:
                page.screenshot(path=str(screenshot), full_page=False)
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


def _click_reorders(page: Any) -> bool:
    """Click the first table's "RealAI Score" header: do the rows come in another order, sorted by it?"""
    table = "table.leaderboard"
    names = f"Array.from(document.querySelector('{table}').tBodies[0].rows).map(r => r.cells[1].textContent)"
    before = page.evaluate(names)
    page.click(f"{table} th:text-is('RealAI Score')")
    after = page.evaluate(names)
    column = _TABLE_COLUMNS.index("RealAI Score")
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
