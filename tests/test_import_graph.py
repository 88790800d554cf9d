"""The house's shape: no import cycle, and nothing imported against models <- controllers <- workbench."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_no_import_cycle_and_one_import_direction():
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "import_graph.py"), str(ROOT)],
                          capture_output=True, text=True, check=True)  # fmt: skip
    lines = done.stdout.splitlines()
    assert "cycles (import-time): 0" in lines and "cycles (all imports): 0" in lines, done.stdout
    assert "imports against models <- controllers <- workbench: 0" in lines, done.stdout


def test_no_system_name_is_compared_as_a_string_outside_the_models_and_the_suites():
    import re

    pattern = re.compile(
        r"""(==|!=)\s*["'](acrobot|pendubot|cartpole)["']|["'](acrobot|pendubot|cartpole)["']\s*(==|!=)"""
    )
    found = []
    for folder in ("controllers", "workbench"):
        for path in (ROOT / folder).rglob("*.py"):
            rel = path.relative_to(ROOT).as_posix()
            if rel.startswith(("workbench/models/", "workbench/controllers/", "workbench/suites/")):
                continue
            found += [f"{rel}:{i}" for i, line in enumerate(path.read_text().splitlines(), 1) if pattern.search(line)]
    assert found == []
