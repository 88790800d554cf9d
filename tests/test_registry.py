import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workbench import registry
from workbench.errors import ConfigError, DataFormatError, UnknownControllerError
from workbench.models.systems import get_system


def test_unknown_name_lists_known_names():
    with pytest.raises(UnknownControllerError) as info:
        registry.make("ref-ilqr-ricati", "pendubot")
    assert "ref-ilqr-riccati" in str(info.value) and "Did you mean" in str(info.value)


def test_module_and_file_specs(tmp_path):
    ctrl = registry.make("workbench.controllers.lqr:LQRConfig", "acrobot")  # any zero-argument callable
    assert ctrl.Q == (0.97, 0.93, 0.39, 0.26)
    f = tmp_path / "c.py"
    f.write_text("import numpy as np\nclass C:\n    def reset(self): pass\n"
                 "    def get_control_output(self, x, t): return np.ones(2)\n")  # fmt: skip
    assert np.array_equal(registry.make(f"{f}:C", "acrobot").get_control_output(np.zeros(4), 0.0), np.ones(2))
    f.write_text("def needs_args(a):\n    return a\n")
    with pytest.raises(ConfigError, match="zero-argument"):
        registry.make(f"{f}:needs_args", "acrobot")
    f.write_text("raise ImportError('broken plug-in')\n")
    with pytest.raises(ConfigError, match="broken plug-in"):
        registry.make(f"{f}:X", "acrobot")


def test_register_is_strict():
    with pytest.raises(ConfigError, match="already registered"):
        registry.register("lqr", "workbench.controllers.factories:lqr")
    with pytest.raises(ConfigError, match="module:attr"):
        registry.register("new-one", "workbench.controllers.factories")
    with pytest.raises(ConfigError, match="bound"):
        registry.register("new-one", "workbench.controllers.factories:lqr", bound=0.0)
    assert "new-one" not in registry.names()


def test_bound_per_entry():
    """The learned 3 Nm policies run under a 3 Nm plant, as the published EvolSAC entries (spec 1.5)."""
    assert registry.bound_of("sac") == registry.bound_of("evolsac") == 3.0
    assert registry.bound_of("tvlqr") == registry.bound_of("lqr") == 6.0
    assert registry.bound_of("workbench.controllers.lqr:LQRConfig") == 6.0  # plug-ins: the v2 default


def test_import_workbench_is_light():
    code = ("import sys, workbench, workbench.registry, workbench.cli; "
            "print('torch' in sys.modules, 'stable_baselines3' in sys.modules)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


@pytest.mark.parametrize("system", ["acrobot", "pendubot", "cartpole"])
def test_contract_of_every_registered_controller(system):
    """Output shape, finite values, torque (force) limits, reset determinism, batch == scalar:
    `check_controller`, the same function as `workbench check`, on every system's entries. An entry whose
    data files are not there yet (a learned policy still training) is left out and named in the skip reason."""
    from workbench.check import check_controller

    assert registry.names(system), f"no controller registered for the {system}"
    waiting = {name: registry.missing_files(name) for name in registry.names(system)}
    waiting = {name: files for name, files in waiting.items() if files}
    for name in registry.names(system):
        if name not in waiting:
            report = check_controller(name, system)
            assert report.passed, str(report)
    if waiting:
        pytest.skip("checked all but: " + "; ".join(f"{n} ({', '.join(f)} not there yet)" for n, f in waiting.items()))


def test_entry_point_of_an_installed_package(tmp_path):
    """A package that declares a ``workbench.controllers`` entry point is found by name, with no code of ours."""
    (tmp_path / "wb_demo_plugin.py").write_text(
        "import numpy as np\n"
        "class Zero:\n"
        "    def reset(self): pass\n"
        "    def get_control_output(self, x, t): return np.zeros(2)\n"
    )
    info = tmp_path / "wb_demo_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: wb-demo-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[workbench.controllers]\ndemo-zero = wb_demo_plugin:Zero\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    code = ("from workbench import registry; import numpy as np\n"
            "c = registry.make('demo-zero', 'acrobot')\n"
            "print(type(c).__name__, c.get_control_output(np.zeros(4), 0.0))\n"
            "try:\n    registry.make('demo-zeor', 'acrobot')\n"
            "except Exception as e:\n    print(type(e).__name__, e)\n")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Zero [0. 0.]" in proc.stdout
    assert "UnknownControllerError" in proc.stdout and "demo-zero" in proc.stdout  # listed as a known name
    cli = [sys.executable, "-m", "workbench.cli", "simulate", "--system", "acrobot", "--controller", "demo-zero",
           "--json"]  # fmt: skip
    sim = subprocess.run(cli, capture_output=True, text=True, env=env, timeout=300, cwd=Path(__file__).parents[1])
    assert sim.returncode == 0, sim.stderr
    result = json.loads(sim.stdout)
    assert result["success"] == 0 and result["energy"] == 0.0  # zero torque: hangs, scores 0


def test_policy_files_are_controller_specs(tmp_path):
    """A checkpoint runs without shipping it: an exported actor (.npz) or an SB3 zip as the spec."""
    from workbench.controllers.sac import SACController, shipped_policy_path

    npz = shipped_policy_path("pendubot", "sac")
    ctrl = registry.make(str(npz), "pendubot")
    assert isinstance(ctrl, SACController) and ctrl.torque == 3.0
    assert registry.bound_of(str(npz)) == 3.0
    shipped = registry.make("sac", "pendubot")
    x = np.array([0.3, -0.2, 1.0, 0.5])
    np.testing.assert_array_equal(ctrl.get_control_output(x, 0.0), shipped.get_control_output(x, 0.0))
    with pytest.raises(DataFormatError, match="acrobot"):  # trained for the pendubot
        registry.make(str(npz), "acrobot")
    with pytest.raises(DataFormatError, match="missing.npz"):
        registry.make(str(tmp_path / "missing.npz"), "pendubot")
    cli = [sys.executable, "-m", "workbench.cli", "simulate", "-s", "pendubot", "-c", str(tmp_path / "gone.zip")]
    proc = subprocess.run(cli, capture_output=True, text=True, timeout=300, cwd=Path(__file__).parents[1])
    assert proc.returncode != 0 and "gone.zip" in proc.stderr and "Traceback" not in proc.stderr


def test_build_passes_the_system_to_a_factory_whenever_one_argument_binds():
    from workbench.controllers.base import is_scalar_controller
    from workbench.registry import build

    class Named:
        def __init__(self, system: str = "acrobot", gain: float = 1.0) -> None:
            self.system = system

        def reset(self) -> None:
            pass

        def get_control_output(self, x, t):
            return np.zeros(2)

    def with_options(system, config=None):  # two parameters, one required: the old count called it without
        return Named(system)

    def keyword_only(*, gain=2.0):
        return Named()

    assert build(with_options, get_system("pendubot"))[0].system == "pendubot"
    assert build(Named, get_system("pendubot"))[0].system == "pendubot"  # a default never hides the system asked for
    assert build(keyword_only, get_system("pendubot"))[0].system == "acrobot"  # nothing binds: called without arguments
    assert is_scalar_controller(Named()) and not is_scalar_controller(object())
