"""A newcomer's first hour: safe defaults, failures that speak, names of plug-ins, short reprs, readable help."""

import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rich.console import Console

import workbench as wb
from workbench import api, registry
from workbench.errors import ConfigError, ControllerError

ROOT = Path(__file__).resolve().parents[1]

PLUGINS = """
import numpy as np

class Swing:
    def reset(self):
        pass
    def get_control_output(self, x, t):
        return np.array([np.clip(2.0 * x[2] + (0.5 if t < 0.2 else 0.0), -6, 6), 0.0])

class ReturnsNaN:
    def reset(self):
        pass
    def get_control_output(self, x, t):
        return np.array([np.nan, 0.0])

class Raises:
    def reset(self):
        pass
    def get_control_output(self, x, t):
        if t > 0.5:
            return self.motor(x)
        return np.zeros(2)
    def motor(self, x):
        raise RuntimeError("motor on fire")

class NoReset:
    def get_control_output(self, x, t):
        return np.zeros(2)

class RaisesAtOnce(Raises):
    def get_control_output(self, x, t):
        return self.motor(x)
"""
RAISE_LINE = 1 + PLUGINS.splitlines().index('        raise RuntimeError("motor on fire")')


def run(*args, cwd=None, columns=200):
    env = {**os.environ, "COLUMNS": str(columns)}
    return subprocess.run([sys.executable, "-m", "workbench.cli", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, env=env, timeout=600)  # fmt: skip


@pytest.fixture()
def plugins(tmp_path):
    path = tmp_path / "mine" / "my_plugins.py"
    path.parent.mkdir()
    path.write_text(PLUGINS)
    return path


class Flat:
    """A scalar controller with a setting (for the names of in-memory objects)."""

    def __init__(self, gain=0.0):
        self.gain = gain

    def reset(self):
        pass

    def get_control_output(self, x, t):
        return np.array([self.gain * x[2], 0.0])


class Returns:
    def __init__(self, value):
        self.value = value

    def reset(self):
        pass

    def get_control_output(self, x, t):
        return self.value


# -- 1. a user's compare never touches the committed boards --------------------------------------------------------


def git_status():
    return subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout  # fmt: skip


def test_a_users_compare_writes_to_its_own_folder_and_leaves_git_clean(plugins):
    runs = ROOT / "workbench-runs"
    existed = runs.exists()
    before = git_status()
    try:
        spec = os.path.relpath(plugins, ROOT) + ":Swing"  # typed as a relative path, '../..' and all
        proc = run("compare", "-s", "pendubot", "-c", spec, "--only-performance", "--no-registered", columns=80)
        assert proc.returncode == 0, proc.stderr
        assert git_status() == before
        board = pd.read_csv(runs / "pendubot" / "leaderboard.csv")
        assert list(board["Controller"]) == ["performance limit", "my_plugins.py:Swing"]  # not the typed path
        assert (runs / "pendubot" / "my_plugins.py_Swing").is_dir()  # its folder is not hidden
        lines = proc.stdout.split("computed 1")[0].splitlines()
        assert max(len(line) for line in lines) <= 80, proc.stdout  # the terminal board fits the terminal
        assert any("my_plugins.py:Swing" in line for line in lines) and "leaderboard.md" in proc.stdout
    finally:
        if not existed:
            shutil.rmtree(runs, ignore_errors=True)


def test_the_defaults_are_a_folder_of_the_users_and_make_compare_writes_reports():
    import inspect

    assert inspect.signature(wb.compare).parameters["out"].default == "workbench-runs"
    makefile = (ROOT / "Makefile").read_text()
    for target in ("compare-acrobot compare-pendubot:", "compare-cartpole:", "compare-acrobot-v3 compare-pendubot-v3:"):
        assert "--out reports" in makefile.split(target)[1].splitlines()[1], target  # the board targets write reports/
    assert "workbench-runs/" in (ROOT / ".gitignore").read_text().splitlines()


# -- 2. the API raises a typed error when a controller fails ------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "needle", "shown"),
    [
        (np.array([np.nan, 0.0]), "non-finite torque [nan, 0.0]", [np.nan, 0.0]),
        (np.zeros(3), "shape (3,)", np.zeros(3)),
        (0.5, "shape ()", 0.5),
    ],
)
def test_score_and_simulate_raise_a_controller_error_with_reason_time_and_value(value, needle, shown):
    for verb in (wb.score, wb.simulate):
        with pytest.raises(ControllerError) as info:
            verb(Returns(value), "pendubot")
        error = info.value
        assert needle in error.reason and needle in str(error)
        assert error.time == 0.0 and "t=0.0000 s" in str(error)
        np.testing.assert_array_equal(np.asarray(error.value, dtype=float), np.asarray(shown, dtype=float))
        assert "Returns" in str(error)


def test_a_controller_that_raises_keeps_its_exception_and_the_place_in_the_users_code(plugins):
    with pytest.raises(ControllerError) as info:
        wb.score(f"{plugins}:Raises", "pendubot")
    error = info.value
    assert isinstance(error.__cause__, RuntimeError) and "motor on fire" in str(error)
    assert 0.5 <= error.time < 0.51 and error.value is None
    assert error.location == f"{plugins}:{RAISE_LINE}" and f"my_plugins.py:{RAISE_LINE}" in str(error)
    report = wb.check_controller(f"{plugins}:RaisesAtOnce", "pendubot")  # the contract check says where too
    assert not report.passed and f"my_plugins.py:{RAISE_LINE}" in str(report)


def test_named_rows_are_cached_as_their_specs(plugins, tmp_path):
    first = wb.compare([f"{plugins}:Swing", Flat(1.0)], "pendubot", out=tmp_path, names=["swing", "flat"],
                       robustness=False, animations=False, published=False)  # fmt: skip
    entries = first.to_frame().query("Source != 'reference'")["Controller"]  # beside the score's limit
    assert sorted(entries) == ["flat", "swing"] and set(first.computed) == {"swing", "flat"}
    assert (tmp_path / "pendubot" / "swing").is_dir()
    again = wb.compare([f"{plugins}:Swing"], "pendubot", out=tmp_path, names=["swing"], robustness=False,
                       animations=False, published=False)  # fmt: skip
    assert again.reused == ("swing",)


def test_failures_as_results_when_asked_and_the_grid_keeps_them_as_failed_runs():
    result = wb.score(Returns(np.array([np.nan, 0.0])), "pendubot", failures="return")
    assert result.score == 0.0 and "non-finite" in result.trajectory.failure
    rollouts = wb.simulate(Returns(np.zeros(3)), "pendubot", failures="return")
    assert "shape (3,)" in rollouts.failures[0]
    grid = wb.robustness(Returns(np.array([np.nan])), "cartpole")  # 84 short runs
    assert grid.overall == 0.0 and all(r.failure and "non-finite" in r.failure for r in grid.runs)


# -- 4. bad input speaks -----------------------------------------------------------------------------------------


def test_a_negative_seed_is_a_config_error_naming_the_range():
    with pytest.raises(ConfigError, match=r"integer >= 0.*got -1"):
        wb.robustness("lqr", "pendubot", seed=-1)
    proc = run("robustness", "-s", "pendubot", "-c", "lqr", "--seed", "-1")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and ">= 0" in proc.stderr, proc.stderr


def test_not_a_controller_messages(plugins):
    with pytest.raises(ConfigError, match=r"no reset\(\) method"):
        wb.score(f"{plugins}:NoReset", "pendubot")
    with pytest.raises(ConfigError, match="got an int"):
        wb.score(3, "pendubot")


def test_the_cli_keeps_brackets_shows_the_users_line_and_a_traceback_with_debug(plugins, tmp_path):
    proc = run("simulate", "-s", "pendubot", "-c", f"{plugins}:ReturnsNaN")
    assert proc.returncode == 2 and "[nan, 0.0]" in proc.stderr, proc.stderr
    proc = run("simulate", "-s", "pendubot", "-c", f"{plugins}:Raises")
    assert proc.returncode == 2 and f"my_plugins.py:{RAISE_LINE}" in proc.stderr and "Traceback" not in proc.stderr
    proc = run("--debug", "simulate", "-s", "pendubot", "-c", f"{plugins}:Raises")
    assert proc.returncode != 0 and "Traceback" in proc.stderr and 'raise RuntimeError("motor on fire")' in proc.stderr
    missing = tmp_path / "nonexistent" / "dir"
    proc = run("simulate", "-s", "pendubot", "-c", "lqr", "--csv", str(missing / "t.csv"))
    assert proc.returncode == 2 and "does not exist" in proc.stderr and not missing.parent.exists(), proc.stderr


# -- 5. names of plug-ins ----------------------------------------------------------------------------------------


def test_plugin_names_do_not_depend_on_the_typed_path(tmp_path):
    name = registry.label("../mine/my_pendubot.py:EnergyLQR")
    assert name == "my_pendubot.py:EnergyLQR" and registry.label("mine/my_pendubot.py:EnergyLQR") == name
    assert registry.spec_of(name) == "../mine/my_pendubot.py:EnergyLQR"
    assert not registry.slug(name).startswith(".") and not registry.slug(".hidden").startswith(".")
    assert registry.label("lqr") == "lqr"


def test_two_configurations_of_one_class_are_two_rows_and_names_can_be_given(plugins):
    assert registry.label(Flat(0.0)) != registry.label(Flat(1.0))
    assert registry.label(Flat(1.0)) == registry.label(Flat(1.0))
    assert registry.label(Flat(1.0)).startswith("Flat-")
    named = api.named_controllers([f"{plugins}:Swing", Flat(1.0), "lqr"], ["swing", "flat", None])
    assert [registry.label(s) for s in named] == ["swing", "flat", "lqr"]
    assert registry.spec_of(named[0]) == f"{plugins}:Swing"
    assert registry.bound_of(named[0]) == registry.bound_of(f"{plugins}:Swing")
    assert wb.make(named[0], "pendubot").__class__.__name__ == "Swing"
    with pytest.raises(ConfigError, match="one entry per controller"):
        api.named_controllers(["lqr", "tvlqr"], ["a"])
    with pytest.raises(ConfigError, match="both be the row"):
        api.named_controllers(["a/x.py:C", "b/x.py:C"])
    proc = run("compare", "-s", "pendubot", "-c", "lqr", "-c", "tvlqr", "--name", "one")
    assert proc.returncode == 2 and "one --name per --controller" in proc.stderr


# -- 6. printing does not flood ----------------------------------------------------------------------------------


def test_results_print_in_a_few_lines(capsys):
    from workbench.suites.v2.grid import RunResult, assemble

    result = wb.score("lqr", "pendubot", progress=True)
    assert "performance" in capsys.readouterr().err  # a tqdm bar
    text = repr(result)
    assert text.startswith("PerformanceResult(system='pendubot')") and "score=" in text
    assert len(text.splitlines()) <= 4 and str(result) == text
    runs = [RunResult("model", "Ir", 0.0, 0, i % 2 == 0, 1.0, "controller raised X at t=0.1 s" if i < 3 else None)
            for i in range(722)]  # fmt: skip
    grid = assemble("pendubot", 0, runs, [])
    text = repr(grid)
    assert len(text.splitlines()) <= 6 and len(text) < 800, text
    assert "722 runs: 361 successful, 3 failed" in text and "overall=" in text
    assert "<table" in grid._repr_html_() and grid.to_frame().shape[0] == 722
    assert repr(result.trajectory).startswith("Trajectory(5000 rows")
    assert repr(wb.make("tvlqr-robust", "pendubot")) == "<EstimatedController 'tvlqr-robust'>"


# -- 7. the command line's help ----------------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["compare", "robustness", "simulate", "score", "check", "trajopt", "site"])
def test_help_at_80_columns_shows_every_option_whole(command):
    import typer

    from workbench.cli import app

    click_command = typer.main.get_command(app).commands[command]
    proc = run(command, "--help", columns=80)
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert max(len(line) for line in text.splitlines()) <= 80
    for param in click_command.params:
        for name in getattr(param, "opts", []):
            if name.startswith("--"):
                assert name in text, (name, text)
    assert "<bool>" not in text and "`" not in text and "{" not in text and "…" not in text


def test_version_site_and_trajopt_systems(tmp_path):
    proc = run("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"workbench {wb.__version__}"
    assert "site" in run("--help").stdout
    proc = run("site", str(tmp_path))
    assert proc.returncode == 2 and "no compare" in proc.stderr
    help_text = run("trajopt", "--help", columns=80).stdout
    assert "acrobot" in help_text and "cartpole" not in help_text
    proc = run("trajopt", "-s", "cartpole", "--out", str(tmp_path / "x.csv"))
    assert proc.returncode == 2 and "cartpole" in proc.stderr and not (tmp_path / "x.csv").exists()


# -- 3. a compact board and no warnings on identical values -------------------------------------------------------


def test_the_terminal_board_fits_80_columns_and_keeps_the_key_columns():
    from workbench.leaderboard import terminal_board

    for system in ("pendubot", "cartpole"):
        frame = pd.read_csv(ROOT / "reports" / system / "leaderboard.csv")
        console = Console(width=80, record=True, file=open(os.devnull, "w"))  # noqa: SIM115
        console.print(terminal_board(frame, title=system))
        text = console.export_text()
        assert max(len(line) for line in text.splitlines()) <= 80
        headers = ("Final", "Perf.", "Robust.", "Comb.") if system == "pendubot" else ("Swing-up [s]", "Robust.")
        assert all(h in text for h in headers) and "…" not in text
        assert str(frame["Controller"][0])[:10] in text


def test_differences_equal_up_to_rounding_give_no_warning_and_a_deterministic_p():
    from workbench.statistics import paired_test

    a = {s: 0.6590 + 0.5 * r for s, r in enumerate([0.93, 0.94, 0.92, 0.95, 0.93])}
    b = {s: 0.6590 + 0.5 * (r - 0.0936508) for s, r in enumerate([0.93, 0.94, 0.92, 0.95, 0.93])}
    assert np.ptp([a[s] - b[s] for s in a]) > 0  # equal in exact arithmetic, not in floats
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        test = paired_test(a, b)
        same = paired_test(a, dict(a))
    assert test.p_value == 0.0 and test.significant
    assert same.p_value == 1.0 and not same.significant
