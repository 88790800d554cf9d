"""The newcomer's path end to end: a fresh checkout, the README's plug-in, `check`, `compare` into a folder of the
user's, a board with every registered and published row beside the new one, and the checkout left clean."""

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def readme_controller() -> str:
    """The README's own first controller, as a newcomer copies it."""
    text = (ROOT / "README.md").read_text()
    return text.split("```python\n# my_controller.py\n", 1)[1].split("```", 1)[0]


def git_status(repo: Path) -> str:
    return subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=repo, capture_output=True,
                          text=True, check=True).stdout  # fmt: skip


def test_a_fresh_checkout_ranks_the_readmes_plugin_beside_every_committed_row(tmp_path):
    checkout = tmp_path / "workbench"
    subprocess.run(["git", "clone", "--quiet", str(ROOT), str(checkout)], check=True)
    mine = tmp_path / "mine"  # the user's own project folder, with modules named like ours
    mine.mkdir()
    (mine / "my_controller.py").write_text(readme_controller())
    (mine / "models.py").write_text("GAIN = 1.0\n")
    (mine / "controllers.py").write_text("GAINS = (1.0,)\n")
    env = {k: v for k, v in os.environ.items() if k != "WORKBENCH_COMMITTED_REPORTS"}  # the checkout's boards
    env.update(PYTHONPATH=str(checkout), COLUMNS="100", WORKBENCH_CACHE_DIR=str(tmp_path / "cache"))

    def workbench(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "workbench.cli", *args], cwd=mine, env=env, capture_output=True,
                              text=True, timeout=1200)  # fmt: skip

    where = subprocess.run([sys.executable, "-c", "import workbench; print(workbench.__file__)"], cwd=mine, env=env,
                           capture_output=True, text=True, check=True)  # fmt: skip
    assert Path(where.stdout.strip()).is_relative_to(checkout)  # the fresh checkout's code, not this one's

    check = workbench("check", "-s", "pendubot", "-c", "my_controller.py:MyController")
    assert check.returncode == 0, check.stdout + check.stderr

    spec = "my_controller.py:MyController"
    proc = workbench("compare", "-s", "pendubot", "-c", spec, "--seeds", "0", "--out", "my-runs")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "computed 1" in proc.stdout, proc.stdout  # only the new row: every registered figure is reused

    board = pd.read_csv(mine / "my-runs" / "pendubot" / "leaderboard.csv")
    committed = pd.read_csv(checkout / "reports" / "pendubot" / "leaderboard.csv")
    sources = board.groupby("Source")["Controller"].apply(set)
    assert sources["published"] == set(committed.loc[committed["Source"] == "published", "Controller"])
    registered = set(committed.loc[committed["Source"] == "workbench", "Controller"])
    assert registered <= set(board["Controller"])
    assert spec in set(board["Controller"])
    mine_row = board.loc[board["Controller"] == spec].iloc[0]
    assert mine_row["Swingup Success"] == 0  # it only damps the shoulder, as the README says

    performance = [c for c in committed.columns if c.startswith("RealAI")]
    same = board.set_index("Controller").loc[sorted(registered), performance]
    assert same.equals(committed.set_index("Controller").loc[sorted(registered), performance])
    assert git_status(checkout) == ""  # the user's run changed no tracked file and left nothing in the checkout
