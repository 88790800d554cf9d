"""The README and the documentation site: the README stays a short page for users whose links resolve, and the
site (mkdocs-material, the API reference from the docstrings) builds in strict mode, as `make docs` does."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def test_the_readme_is_a_short_page_for_users():
    text = README.read_text()
    assert len(text.splitlines()) <= 250
    for command in ("make setup", "make compare", "make test"):  # CI calls `make test`: the README names it
        assert command in text
    assert text.index("## Add your controller") < text.index("## Python API")  # the first thing a user does
    for internal in (r"\bissue \d+", r"\bspec \d", r"\.\./shared", r"\bpart \d\b"):
        assert re.search(internal, text, re.IGNORECASE) is None, internal


def test_the_readme_links_resolve():
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README.read_text())
    local = [link for link in links if "://" not in link]
    assert local, "the README links into docs/ and reports/"
    missing = [link for link in local if not (ROOT / link).exists()]
    assert missing == []


def test_the_docs_have_no_internal_references():
    for page in [README, *sorted((ROOT / "docs").rglob("*.md"))]:
        text = page.read_text()
        assert re.search(r"\bissue \d+|\.\./shared", text, re.IGNORECASE) is None, page


@pytest.mark.skipif(
    shutil.which("mkdocs") is None
    and not (Path(sys.executable).parent / "mkdocs").is_file()
    and not os.environ.get("CI"),
    reason="mkdocs is not installed (pip install -e '.[dev]')",
)
def test_the_docs_build_in_strict_mode(tmp_path):
    mkdocs = Path(sys.executable).parent / "mkdocs"
    command = [str(mkdocs) if mkdocs.is_file() else "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")]
    done = subprocess.run(
        command, cwd=ROOT, capture_output=True, text=True, timeout=300, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "WARNING" not in done.stderr, done.stderr[-3000:]
    api = (tmp_path / "site" / "reference" / "api" / "index.html").read_text()
    assert 'id="workbench.api.score"' in api and 'id="workbench.api.compare"' in api  # from the docstrings
