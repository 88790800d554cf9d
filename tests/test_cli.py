"""The command line through the real console script: results and one-line errors with a non-zero exit."""

import gzip
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*args, cwd=None):
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "workbench.cli", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, env=env, timeout=600)  # fmt: skip


def assert_one_line_error(proc, *needles):
    assert proc.returncode != 0
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


@pytest.fixture(scope="module")
def published_csv(tmp_path_factory, data_dir=Path(__file__).parent / "data"):
    path = tmp_path_factory.mktemp("csv") / "riccati.csv"
    path.write_bytes(gzip.decompress((data_dir / "pendubot_riccati_sim.csv.gz").read_bytes()))
    return path


def test_score_json(published_csv):
    proc = run("score", str(published_csv), "--system", "pendubot", "--json")
    assert proc.returncode == 0, proc.stderr
    crit = json.loads(proc.stdout)
    assert crit["success"] == 1
    assert abs(crit["score"] - 0.5360782661781311) < 1e-9


def test_simulate_writes_csv_and_plot(tmp_path):
    csv, png = tmp_path / "t.csv", tmp_path / "t.png"
    proc = run("simulate", "-s", "pendubot", "-c", "ref-ilqr-riccati", "--csv", str(csv), "--plot", str(png), "--json")
    assert proc.returncode == 0, proc.stderr
    assert abs(json.loads(proc.stdout.strip().splitlines()[-1])["score"] - 0.5360782661781311) < 1e-9
    assert len(csv.read_text().splitlines()) == 5001
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_list():
    proc = run("list")
    assert proc.returncode == 0
    assert "ref-ilqr-riccati" in proc.stdout and "lqr" in proc.stdout


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda lines: [lines[0].replace(",tau_con2", "")] + [l.rsplit(",", 1)[0] for l in lines[1:]], "tau_con2"),
        (lambda lines: lines[:-1], "expected 5000 rows"),
        (lambda lines: lines[:10] + [lines[10].replace(lines[10].split(",")[2], "nan", 1)] + lines[11:], "non-finite"),
    ],
)
def test_bad_csv(tmp_path, published_csv, edit, needle):
    lines = published_csv.read_text().splitlines()
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(edit(lines)) + "\n")
    assert_one_line_error(run("score", str(bad), "--system", "pendubot"), str(bad), needle)


def test_missing_file(tmp_path):
    assert_one_line_error(run("score", str(tmp_path / "nope.csv"), "--system", "acrobot"), "no such")


def test_unknown_system_and_controller():
    assert_one_line_error(run("simulate", "-s", "acrobt", "-c", "lqr"), "unknown system 'acrobt'", "acrobot")
    assert_one_line_error(
        run("simulate", "-s", "acrobot", "-c", "lqrr"), "unknown controller 'lqrr'", "Did you mean 'lqr'"
    )
    assert_one_line_error(run("simulate", "-s", "acrobot", "-c", "ref-ilqr-riccati"), "pendubot")


PLUGINS = '''
import numpy as np

class Raises:
    def reset(self):
        pass
    def get_control_output(self, x, t):
        if t > 0.5:
            raise RuntimeError("motor on fire")
        return np.zeros(2)

class ReturnsNaN:
    def reset(self):
        pass
    def get_control_output(self, x, t):
        return np.array([np.nan, 0.0])

class Swing:
    """Energy pumping on the pendubot's shoulder (a plug-in that runs to the end)."""
    def reset(self):
        pass
    def get_control_output(self, x, t):
        return np.array([np.clip(2.0 * x[2] + (0.5 if t < 0.2 else 0.0), -6, 6), 0.0])  # a kick, then pumping

NOT_CALLABLE = 3
'''


@pytest.fixture()
def plugin_file(tmp_path):
    path = tmp_path / "my_plugins.py"
    path.write_text(PLUGINS)
    return path


def test_plugin_controller_that_raises_or_returns_nan(plugin_file):
    assert_one_line_error(run("simulate", "-s", "pendubot", "-c", f"{plugin_file}:Raises"), "motor on fire", "t=0.5")
    assert_one_line_error(run("simulate", "-s", "pendubot", "-c", f"{plugin_file}:ReturnsNaN"), "non-finite")
    assert_one_line_error(run("simulate", "-s", "pendubot", "-c", f"{plugin_file}:NOT_CALLABLE"), "not callable")
    assert_one_line_error(run("simulate", "-s", "pendubot", "-c", f"{plugin_file}:Missing"), "no attribute 'Missing'")
    assert_one_line_error(run("simulate", "-s", "pendubot", "-c", "nowhere/file.py:X"), "does not exist")


def test_plugin_that_runs(plugin_file):
    proc = run("simulate", "-s", "pendubot", "-c", f"{plugin_file}:Swing", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1])["success"] == 0


def test_robustness_with_published_profiles(tmp_path, data_dir=Path(__file__).parent / "data"):
    out = tmp_path / "rob.json"
    proc = run("robustness", "-s", "pendubot", "-c", "ref-ilqr-riccati", "--perturbations",
               str(data_dir / "pendubot_riccati_robustness.json"), "--json", str(out))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert len(result["runs"]) == 722
    assert abs(result["scores"]["model"] - 11 / 210) < 1e-12
    assert result["scores"]["perturbation"] == 0.0
    assert "overall" in proc.stdout


def test_bad_perturbation_file(tmp_path):
    bad = tmp_path / "p.json"
    bad.write_text(json.dumps({"mu": [[[1.0]]]}))
    assert_one_line_error(run("robustness", "-s", "pendubot", "-c", "lqr", "--perturbations", str(bad)), "sigma")


def test_trajopt_writes_a_reference_with_gains(tmp_path):
    from workbench.controllers.trajectory import read_reference_csv

    out = tmp_path / "swing.csv.gz"
    proc = run("trajopt", "-s", "pendubot", "--out", str(out), "--intervals", "80")
    assert proc.returncode == 0, proc.stderr
    ref = read_reference_csv(out)
    assert ref.dt == pytest.approx(0.002)
    assert abs(ref.x[-1, 0] - 3.14159) < 0.05 and (ref.K[:, 0] != 0).any() and (ref.K[:, 1] == 0).all()


def test_trajopt_failure_is_one_line(tmp_path):
    proc = run("trajopt", "-s", "acrobot", "--out", str(tmp_path / "x.csv"), "--horizon", "0.4", "--intervals", "40")
    assert_one_line_error(proc, "IPOPT", "solver status")


def test_the_cartpole_is_listed_with_its_protocols_and_the_v2_commands_refuse_it(published_csv):
    listing = run("list")
    listed = "cartpole (cartpole-swingup-v1, workbench-cartpole-robustness-v1)"
    assert listing.returncode == 0 and listed in listing.stdout, listing.stderr
    # the cart-pole's score and simulate run its swing-up protocol (tests/test_cartpole_protocol.py): a double
    # pendulum's CSV or entry is refused with the reason
    assert_one_line_error(run("score", str(published_csv), "--system", "cartpole"), "missing column(s) s, theta")
    assert_one_line_error(run("simulate", "-s", "cartpole", "-c", "tvlqr"), "not the cartpole")


def test_progress_off_a_terminal_is_a_line_per_stage_and_every_half_minute():
    """`make compare > log` and CI get progress too: a line when a task starts, changes stage or completes, and
    at most every 30 s in between."""
    import io

    from workbench.progress import LineProgress

    now = [0.0]
    stream = io.StringIO()
    with LineProgress(stream, clock=lambda: now[0]) as bar:
        task = bar.add_task("tvlqr", total=100)
        for done in range(1, 101):
            now[0] += 1.0
            bar.update(task, completed=done, description="tvlqr: performance" if done > 50 else None)
        bar.update(task, completed=100)  # done already: no new line
    lines = stream.getvalue().splitlines()
    assert lines[0] == "tvlqr  0/100 (0 %)  0 s"
    assert lines[1] == "tvlqr  30/100 (30 %)  30 s"  # the half minute
    assert lines[2] == "tvlqr: performance  51/100 (51 %)  51 s"  # a new stage
    assert lines[3] == "tvlqr: performance  81/100 (81 %)  81 s"
    assert lines[4] == "tvlqr: performance  100/100 (100 %)  100 s" and len(lines) == 5
