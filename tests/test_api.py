"""The public Python API: exports, in-memory controllers through every verb, `check_controller` and
`workbench check`, the official-API compatibility class, and which errors the CLI turns into one line."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import workbench as wb
from workbench.controllers.official_api import AbstractController
from workbench.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def test_every_export_resolves_and_import_stays_light():
    code = "import sys, workbench as wb; print(sorted(set(wb.__all__) - set(dir(wb))), 'torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["[]", "False"]
    for name in wb.__all__:
        assert getattr(wb, name) is not None
    assert callable(wb.compare) and callable(wb.robustness)  # functions, not the modules of the same names
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        wb.simulat  # noqa: B018


def test_api_tour_runs(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "api_tour.py"), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "trajectory identical to tvlqr's: True" in proc.stdout
    assert "SaturatedTVLQR on the pendubot: PASS" in proc.stdout
    assert (tmp_path / "pendubot" / "leaderboard.csv").is_file()


class Hold:
    """A scalar controller object: PD on the actuated shoulder around the hanging state."""

    def reset(self) -> None:
        self.calls = 0

    def get_control_output(self, x, t):
        self.calls += 1
        return np.array([np.clip(-2.0 * x[0] - 0.5 * x[2], -6, 6), 0.0])


def test_objects_and_factories_go_through_every_verb(tmp_path):
    traj = wb.simulate(Hold(), "pendubot").__getitem__(0)
    assert traj.to_frame().shape == (5000, 7)
    assert wb.score(Hold(), "pendubot").score == 0.0  # it never swings up
    assert wb.score(traj, "pendubot").criteria == wb.score(Hold, "pendubot").criteria  # a trajectory, a class
    rob = wb.robustness(lambda system: wb.make("tvlqr", system), "pendubot")
    assert rob.to_frame().shape[0] == 722 and rob.scores.overall == wb.robustness("tvlqr", "pendubot").scores.overall
    first = wb.compare(
        [Hold(), Hold(), "lqr"], "pendubot", out=tmp_path, robustness=False, animations=False, published=False
    )
    entries = first.to_frame().query("Source != 'reference'")  # beside the score's limit
    assert "NA" not in first._repr_html_()  # the reference row's missing rank shows as "-" in a notebook
    assert list(entries["Controller"].sort_values()) == ["Hold", "Hold-2", "lqr"]
    again = wb.compare([Hold(), "lqr"], "pendubot", out=tmp_path, robustness=False, animations=False)
    assert again.reused == ("lqr",) and again.computed == ("Hold",)  # an object has no cache key
    assert not (tmp_path / "pendubot" / "cache" / "Hold.json").exists()
    with pytest.raises(ConfigError, match="not a controller"):
        wb.score(lambda: 42, "pendubot")
    with pytest.raises(ConfigError, match="spec string, a controller object or a factory"):
        wb.score(42, "pendubot")


class Broken:
    """Keeps a counter that reset() does not rebuild and exceeds the torque limit."""

    calls = 0

    def reset(self) -> None:
        pass

    def get_control_output(self, x, t):
        self.calls += 1
        return np.array([8.0 * np.sin(self.calls), 0.0])


class BatchOnly(wb.BatchControllerBase):
    """A batch controller whose rows depend on the batch: row i gets i * 0.01 Nm more."""

    def get_control_output_batch(self, x, t, index):
        u = np.zeros((len(index), 2))
        u[:, 0] = np.clip(-x[:, 0], -5, 5) + 0.01 * np.arange(len(index))
        return u


def test_check_controller_reports_each_failure_with_its_reason():
    good = wb.check_controller(Hold(), "pendubot")
    assert good.passed and [i.name for i in good.items] == [
        "interface", "deep copy", "shape", "finite", "torque limit", "reset determinism", "time per call"]  # fmt: skip
    assert good.to_frame()["passed"].all() and good.seconds_per_call > 0
    bad = wb.check_controller(Broken(), "pendubot")
    assert {i.name for i in bad.failures} == {"torque limit", "reset determinism"}
    assert "exceeds the limit 6 Nm" in str(bad) and "FAIL" in str(bad)
    batch = wb.check_controller(BatchOnly(), "pendubot")
    assert [i.name for i in batch.failures] == ["batch == scalar"] and "rollout 1 alone" in batch.failures[0].detail
    assert not wb.check_controller(object(), "pendubot").passed  # via `build`: not a controller at all
    with pytest.raises(ConfigError, match="n_states >= batch_rows"):
        wb.check_controller(BatchOnly(), "pendubot", n_states=3, batch_rows=5)
    slow = wb.check_controller(Hold(), "pendubot", max_seconds_per_call=1e-12)
    assert [i.name for i in slow.failures] == ["time per call"]

    class Raises(Hold):
        def get_control_output(self, x, t):
            raise RuntimeError("no model loaded")

    raised = wb.check_controller(Raises(), "pendubot")
    assert raised.failures[0].name == "shape" and "RuntimeError: no model loaded" in raised.failures[0].detail


def test_workbench_check_command_on_a_good_and_a_broken_plugin(tmp_path):
    plugin = tmp_path / "mine.py"
    plugin.write_text(
        "import numpy as np\n"
        "class Good:\n    def reset(self): pass\n"
        "    def get_control_output(self, x, t): return np.array([np.clip(-x[0], -6, 6), 0.0])\n"
        "class Bad:\n    calls = 0\n    def reset(self): pass\n"
        "    def get_control_output(self, x, t):\n        self.calls += 1\n        return np.array([self.calls, 0.0])\n"
    )
    cli = [sys.executable, "-m", "workbench.cli", "check", "-s", "pendubot", "-c"]
    good = subprocess.run([*cli, f"{plugin}:Good"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert good.returncode == 0, good.stderr
    assert "PASS" in good.stdout
    bad = subprocess.run([*cli, f"{plugin}:Bad"], capture_output=True, text=True, timeout=300, cwd=ROOT,
                         env={"COLUMNS": "200", "PATH": ""})  # fmt: skip
    assert bad.returncode == 1 and "FAIL" in bad.stdout and "reset determinism" in bad.stdout


def test_cli_prints_workbench_errors_as_one_line_and_bugs_with_their_traceback(tmp_path):
    plugin = tmp_path / "buggy.py"
    plugin.write_text("def factory():\n    return {}['missing']\n")
    cli = [sys.executable, "-m", "workbench.cli", "simulate", "-s", "pendubot", "-c"]
    bug = subprocess.run([*cli, f"{plugin}:factory"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert bug.returncode != 0 and "Traceback" in bug.stderr and "KeyError: 'missing'" in bug.stderr
    typo = subprocess.run([*cli, "tvlq"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert typo.returncode == 2 and "Traceback" not in typo.stderr
    assert typo.stderr.strip().startswith("error: unknown controller 'tvlq'") and "Did you mean 'tvlqr'" in typo.stderr


class Recording(AbstractController):
    """An official-style controller that records the order of the hooks."""

    def __init__(self, log):
        super().__init__()
        self.log = log

    def reset_(self):
        self.log.append("reset_")

    def init_(self):
        self.log.append("init_")
        self.set_friction_compensation(damping=[0.1, 0.0], coulomb_fric=[0.2, 0.0])

    def get_control_output_(self, x, t=None):
        self.log.append("get")
        return [-2.0 * x[0] - 0.5 * x[2], 0.0]


class NativeRecording:
    """The same law written natively, friction compensation included."""

    def reset(self):
        pass

    def get_control_output(self, x, t):
        law = np.array([-2.0 * x[0] - 0.5 * x[2], 0.0])
        friction = np.array([0.2 * np.arctan(100.0 * x[2]) + 0.1 * x[2], 0.0 * np.arctan(100.0 * x[3]) + 0.0 * x[3]])
        return law + friction + np.zeros(2)  # in the official order: law, + friction, + gravity


def test_an_official_style_controller_runs_with_the_official_call_order():
    log = []
    ctrl = Recording(log)
    config = wb.SimulationConfig(t_final=0.01)
    official = wb.simulate(ctrl, "pendubot", config=config)[0]
    assert log == []  # the simulator ran a deep copy: reset_, init_, then one call per step
    copy_log = []
    ctrl.log = copy_log
    wb.simulate(ctrl, "pendubot", config=config)
    assert copy_log == []
    ctrl.reset()
    assert copy_log == ["reset_", "init_"] and ctrl.u_hist[0].tolist() == [0.0, 0.0]
    ctrl.get_control_output(np.array([0.1, 0.0, 0.2, 0.0]), 0.0)
    assert copy_log[-1] == "get" and len(ctrl.x_hist) == len(ctrl.u_fric_hist) == 1
    np.testing.assert_allclose(ctrl.u_fric_hist[0], [0.2 * np.arctan(20.0) + 0.02, 0.0])
    # from a swinging start (at the hanging equilibrium both would stay at zero and prove nothing)
    start = dict(config=wb.SimulationConfig(t_final=2.0, x0=(0.3, 0.0, 0.5, 0.0)))
    native = wb.simulate(NativeRecording(), "pendubot", **start)[0]
    official = wb.simulate(Recording([]), "pendubot", **start)[0]
    assert np.abs(native.x[:, 0]).max() > 0.1 and np.abs(native.u[:, 0]).max() > 0.1  # it does move
    np.testing.assert_array_equal(official.x, native.x)  # the same arithmetic in the same order: same bits


def test_official_filters_and_gravity_compensation():
    ctrl = Recording([])
    ctrl.set_filter_args(filt="lowpass", filter_kwargs={"lowpass_alpha": 0.5}, velocity_cut=0.05)
    ctrl.init()
    first = ctrl.filter_measurement(np.array([1.0, 0.0, 0.01, 1.0]), np.zeros(2))
    second = ctrl.filter_measurement(np.array([0.0, 0.0, 0.01, 0.0]), np.zeros(2))
    np.testing.assert_allclose(first, [1.0, 0.0, 0.0, 1.0])  # velocity cut below 0.05 rad/s
    np.testing.assert_allclose(second, [0.5, 0.0, 0.0, 0.5])
    with pytest.raises(ConfigError, match="not available"):
        ctrl.set_filter_args(filt="kalman")
    p = wb.parameters("pendubot")
    ctrl.set_gravity_compensation(p)
    q1 = 0.3
    hold = ctrl.get_gravity_torque(np.array([q1, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(hold, [p.g * (p.m1 * p.r1 + p.m2 * p.l1 + p.m2 * p.r2) * np.sin(q1), 0.0])
