"""The HTML site of the leaderboards, opened in a real headless Chromium (Debian's package, `.ci/run` installs
it): no console errors, a click on a column header reorders the rows, every link and image resolves."""

import os
import shutil
from pathlib import Path

import pytest

from workbench.comparison import compare
from workbench.site import CHROMIUM, browse, write_site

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
    compare("pendubot", ["tvlqr", f"{plugin}:Zero"], out=out, seeds=(0, 1))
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


@needs_chromium
def test_site_in_headless_chromium(site, tmp_path):
    shot = tmp_path / "site.png"
    report = browse(site / "index.html", screenshot=shot)
    assert report["console_errors"] == []
    assert report["reordered"]  # the click on "RealAI Score" sorted the rows by it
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
