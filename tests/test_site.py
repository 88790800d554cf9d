"""The HTML site of the leaderboards, opened in a real headless Chromium (Debian's package, `.ci/run` installs
it): no console errors, a click on a column header reorders the rows, every link and image resolves."""

import gzip
import json
import os
import re
import shutil
from pathlib import Path

import pytest

from workbench.comparison import compare
from workbench.leaderboard import NO_WIDTH
from workbench.models.systems import get_system
from workbench.site import CHROMIUM, browse, format_bounds, format_interval, format_value, write_site

REPORTS = Path(__file__).resolve().parents[1] / "reports"

ZERO = """
import numpy as np

class Zero:
    def reset(self):
        pass
    def get_control_output(self, x, t):
        return np.zeros(2)
"""

needs_chromium = pytest.mark.skipif(
    not Path(CHROMIUM).is_file() and not os.environ.get("CI"),  # in CI a missing browser is a failure
    reason=f"{CHROMIUM} is not installed (apt-get install chromium)",
)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("reports")
    plugin = out.parent / "zero_plugin.py"
    plugin.write_text(ZERO)
    compare(get_system("pendubot"), ["tvlqr", f"{plugin}:Zero"], out=out, seeds=(0, 1))
    return out


def test_site_pages_and_files(site):
    index = site / "index.html"
    text = index.read_text()
    assert "(published)" in text and 'href="pendubot/tvlqr/index.html"' in text and "site.js" in text
    assert "http://" not in text and "https://" not in text  # offline: no CDN
    page = (site / "pendubot" / "tvlqr" / "index.html").read_text()
    for part in ("timeseries.png", "robustness.png", "swingup.gif", "robustness/seed-1.json.gz", "baselines:tvlqr"):
        assert part in page
    assert (site / "pendubot" / "final_scores.png").is_file()
    assert write_site(site) == index  # regenerated from the files alone


def test_controller_pages_use_the_index_headings_rounding_and_units(site):
    page = (site / "pendubot" / "tvlqr" / "index.html").read_text()
    for heading in ("Swingup Time [s]", "Energy [J]", "Velocity Noise [%]", "Time delay [%]", "Final Score"):
        assert f"<th>{heading}</th>" in page
    assert "measurement_noise" not in page and "swingup_time" not in page  # the records' keys are not headings
    assert re.search(r"\d\.\d{5,}", page) is None  # rounded: no 1.6780000000000013
    assert "computed at commit" in page and "the checkout whose code computed these figures" in page


def test_the_index_marks_intervals_tests_and_success_one_way(site):
    text = (site / "index.html").read_text()
    assert "± " not in text.split('id="reading"')[0]  # the v2 board: bootstrap bounds, no Student half-widths
    bounds = re.findall(r'<span class="bounds">\[([\d.]+), ([\d.]+)\]</span>', text)
    assert bounds and all(float(lo) < float(hi) for lo, hi in bounds)  # a figure without width shows none
    assert re.search(r"p (= [\d.]+|&lt; 1e-04); paired bootstrap on the shared runs", text)  # a fresh compare
    cells = re.findall(r'<td class="next[^"]*"[^>]*>([^<]*)</td>', text)
    assert cells and set(cells) <= {"≈", "≠", "n/a"} and "n/a" in cells  # the published rows have no test
    success = re.findall(r"<td class=\"more\" data-value=\"[^\"]*\">(yes|no|[^<]*)</td>", text)
    assert "yes" in success and "no" in success and "True" not in success and "1" not in success
    whiskers = [float(b) - float(a) for a, b in re.findall(r'<line x1="([-\d.]+)" x2="([-\d.]+)" y1="6"', text)]
    assert whiskers and min(whiskers) >= 3 - 1e-6  # an interval stays visible however narrow


def test_the_model_heatmap_has_a_colour_bar(site, monkeypatch):
    from workbench import plotting

    folder = site / "pendubot" / "tvlqr" / "robustness"
    runs = {s: json.loads(gzip.decompress((folder / f"seed-{s}.json.gz").read_bytes()))["runs"] for s in (0, 1)}
    figures = []
    monkeypatch.setattr(plotting, "_save", lambda fig, path, *, dpi: figures.append(fig))
    plotting.plot_robustness(runs, site / "unused.png")
    (figure,) = figures
    assert len(figure.axes) == 7  # six panels and the model heatmap's colour bar
    assert any(ax.get_ylabel() == "success rate" and ax.get_label() == "<colorbar>" for ax in figure.axes)


def test_values_are_formatted_like_the_boards():
    assert format_value("Swingup Time [s]", 1.6780000000000013) == "1.68"
    assert format_value("Swingup Success", 1) == format_value("Swing-up Success", True) == "yes"
    assert format_value("Swing-up Success", False) == "no" and format_value("Swing-up Time [s]", float("inf")) == "inf"
    assert format_interval("Model [%]", 63.3, 0.0) == (
        "63.3",
        "the same on every seed: this test draws nothing from the seed",
    )
    assert format_interval("Model [%]", 57.142857142857, 7.1e-15)[0] == "57.1"  # equal seeds up to rounding
    assert format_interval("Final Score", 0.7261, 0.0061)[0] == "0.726 ± 0.006"
    assert format_interval("Final Score", 0.703, float("nan")) == ("0.703", "")  # a published row
    text, title = format_bounds("Final Score", 0.82018, 0.8131, 0.8272)
    assert text == "0.820" and "95 % interval [0.813, 0.827]" in title
    assert format_bounds("Model [%]", 100.0, 100.0, 100.0) == ("100.0", NO_WIDTH)  # every unit succeeded
    assert format_bounds("Final Score", 0.703, float("nan"), float("nan")) == ("0.703", "")  # a published row


@pytest.fixture(scope="module")
def committed_site(tmp_path_factory):
    """The site of the committed boards (`reports/`), written into a copy: the real tables, cart-pole included."""
    out = tmp_path_factory.mktemp("committed") / "reports"
    shutil.copytree(REPORTS, out, ignore=shutil.ignore_patterns("index.html", "site.css", "site.js"))
    write_site(out)
    return out


def test_cartpole_rows_have_pages(committed_site):
    text = (committed_site / "index.html").read_text()
    assert 'href="cartpole/cartpole-min-time-tvlqr/index.html"' in text
    page = (committed_site / "cartpole" / "cartpole-min-time-tvlqr" / "index.html").read_text()
    for heading in ("Swing-up Time [s]", "Pole Length [%]", "Overall Robustness"):
        assert f"<th>{heading}</th>" in page
    assert re.search(r"\d\.\d{5,}", page) is None


@needs_chromium
def test_the_committed_boards_fit_a_1400_px_window(committed_site):
    report = browse(committed_site / "index.html", width=1400)
    assert report["page_width"] <= 1400  # every table readable without scrolling sideways
    assert report["more_columns"]  # the performance criteria and provenance are one switch away
    assert report["console_errors"] == [] and report["broken_links"] == [] and report["broken_images"] == []


@needs_chromium
def test_site_in_headless_chromium(site, tmp_path):
    shot = tmp_path / "site.png"
    report = browse(site / "index.html", screenshot=shot)
    assert report["console_errors"] == []
    assert report["reordered"]  # the click on "RealAI Score" sorted the rows by it
    assert report["page_width"] <= 1400 and report["more_columns"]
    assert report["broken_links"] == [] and report["broken_images"] == []
    assert len(report["pages"]) == 3  # the index and both controllers' pages
    assert shot.stat().st_size > 10_000
    saved = Path(os.environ.get("WORKBENCH_TEST_ARTIFACTS", tmp_path)) / "site-screenshot.png"
    saved.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(shot, saved)


@needs_chromium
def test_a_broken_image_and_link_are_reported(site, tmp_path):
    broken = tmp_path / "site"
    shutil.copytree(site, broken)
    (broken / "pendubot" / "final_scores.png").unlink()
    (broken / "pendubot" / "leaderboard.md").unlink()
    report = browse(broken / "index.html")
    assert any("final_scores.png" in b for b in report["broken_images"])
    assert any("leaderboard.md" in b for b in report["broken_links"])


@pytest.fixture(scope="module")
def v3_site(site, tmp_path_factory):
    """The v2 site with a tiny v3 board beside it (the LQR alone, two seeds: about 5 s)."""
    out = tmp_path_factory.mktemp("v3") / "reports"
    shutil.copytree(site, out)
    compare(get_system("pendubot"), ["lqr"], out=out, seeds=(1, 2), suite="v3")
    return out


def test_the_v3_board_has_its_panel(v3_site):
    text = (v3_site / "index.html").read_text()
    panel = text[text.index('<h2 id="pendubot-v3">') :]
    assert "older version" not in panel  # not the fallback of a board the site does not know
    table = panel[panel.index('<table class="leaderboard v3" id="table-pendubot-v3"') : panel.index("</table>")]
    head = re.findall(r"<th[^>]*>([^<]*)</th>", table)
    assert head[:4] == ["Rank", "Controller", "Source", "Score official"] and "Score v3-seeded (ours)" in head
    assert re.search(r'<th class="official"[^>]*>Score official</th>', table)  # which figures are official ...
    assert re.search(r'<th class="ours"[^>]*>Score v3-seeded \(ours\)</th>', table)  # ... and which ours
    rows = re.findall(r'<tr data-source="(\w+)"', table)
    assert rows.count("published") == 5 and rows.count("workbench") == 1
    assert "VIMPPI (published)" in table and 'href="pendubot-v3/lqr/index.html"' in table
    assert re.search(r"\d\.\d{3} ± \d\.\d{3}<svg", table)  # the seeded mean with its interval and whisker
    assert 'src="pendubot-v3/lqr/timeseries.png"' in panel
    page = (v3_site / "pendubot-v3" / "lqr" / "index.html").read_text()
    assert page.count("<tr><td>1</td>") == 1 and page.count("<tr><td>2</td>") == 1 and "mean ± 95 %" in page
    assert 'href="trajectory-50hz.csv.gz"' in page and 'src="timeseries.png"' in page
    assert 'id="pendubot"' in text  # the v2 board stays


@needs_chromium
def test_the_v3_panel_in_headless_chromium(v3_site):
    report = browse(v3_site / "index.html")
    assert report["console_errors"] == [] and report["broken_links"] == [] and report["broken_images"] == []
    assert report["page_width"] <= 1400 and any(p.endswith("pendubot-v3/lqr/index.html") for p in report["pages"])
