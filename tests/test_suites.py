"""A system names its suites; `workbench compare --suite` picks one and writes its own board."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from workbench import registry
from workbench.errors import ConfigError
from workbench.models.systems import get_system
from workbench.suites.base import board_folder, suite_of


def test_a_system_s_suites_by_name_and_their_board_folders():
    acrobot = get_system("acrobot")
    assert suite_of(acrobot).key == "v2" and suite_of(acrobot, "v2") is suite_of(acrobot)
    v3 = suite_of(acrobot, "v3")
    assert v3.key == "v3" and suite_of(get_system("pendubot"), v3.name) is v3  # by short name or protocol name
    assert board_folder(Path("out"), acrobot, suite_of(acrobot)) == Path("out/acrobot")
    assert board_folder(Path("out"), acrobot, v3) == Path("out/acrobot-v3")
    with pytest.raises(ConfigError, match="the cartpole has no suite 'v3'; its suites: cartpole"):
        suite_of(get_system("cartpole"), "v3")


def test_an_entry_is_ranked_on_its_suites_only():
    assert registry.entry("v3-global").ranked_on("v3", own=False)
    assert not registry.entry("v3-global").ranked_on("v2", own=True)
    assert registry.entry("lqr").ranked_on("v2", own=True) and not registry.entry("lqr").ranked_on("v3", own=False)


def test_compare_on_the_v3_suite_writes_its_own_board_beside_the_published_rows(tmp_path):
    done = subprocess.run([sys.executable, "-m", "workbench.cli", "compare", "-s", "pendubot", "--suite", "v3",
                           "--no-registered", "-c", "lqr", "--seeds", "100", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600, check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    board = pd.read_csv(tmp_path / "pendubot-v3" / "leaderboard.csv")
    assert set(board["Source"]) == {"published", "workbench"} and "lqr" in set(board["Controller"])
    assert not (tmp_path / "pendubot" / "leaderboard.csv").exists()  # the v2 board is not touched
