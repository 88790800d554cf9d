"""The workbench's public Python API.

    import workbench as wb

    ctrl = wb.make("tvlqr", "pendubot")              # a registered name, a plug-in spec or a policy file
    result = wb.score(ctrl, "pendubot")              # the v2 performance protocol: trajectory and criteria
    rob = wb.robustness(ctrl, "pendubot", seed=0)    # the 722-run v2 robustness grid
    board = wb.compare([ctrl, "ilqr-riccati"], "pendubot")   # a leaderboard (specs, objects or factories)
    report = wb.check_controller(MyController(), "pendubot") # the contract the built-ins pass

Every function takes a controller as a spec, a controller object (`Controller` / `BatchController`) or a
factory. Results convert with ``to_frame()`` (pandas) and show as tables in a notebook. Names are imported on
first use, so ``import workbench`` stays light (no torch, no stable-baselines3, no CasADi).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# public name -> "module:attribute", imported on first use
_EXPORTS = {
    "make": "workbench.registry:make",
    "register": "workbench.registry:register",
    "names": "workbench.registry:names",
    "simulate": "workbench.api:simulate",
    "score": "workbench.api:score",
    "robustness": "workbench.api:robustness",
    "compare": "workbench.api:compare",
    "check_controller": "workbench.check:check_controller",
    "CheckReport": "workbench.check:CheckReport",
    "parameters": "workbench.models.double_pendulum.parameters:v2_parameters",
    "DoublePendulumParameters": "workbench.models.double_pendulum.parameters:DoublePendulumParameters",
    "Controller": "workbench.controllers.base:Controller",
    "BatchController": "workbench.controllers.base:BatchController",
    "BatchControllerBase": "workbench.controllers.base:BatchControllerBase",
    "OfficialController": "workbench.controllers.official_api:AbstractController",
    "wrap_angle_errors": "workbench.controllers.base:wrap_angle_errors",
    "Trajectory": "workbench.trajectory:Trajectory",
    "Rollouts": "workbench.trajectory:Rollouts",
    "read_trajectory_csv": "workbench.trajectory:read_trajectory_csv",
    "Scenario": "workbench.simulator:Scenario",
    "Disturbances": "workbench.simulator:Disturbances",
    "SimulationConfig": "workbench.simulator:SimulationConfig",
    "WorkbenchError": "workbench.errors:WorkbenchError",
    "ConfigError": "workbench.errors:ConfigError",
    "ControllerError": "workbench.errors:ControllerError",
    "UnknownControllerError": "workbench.errors:UnknownControllerError",
}

__all__ = [
    "BatchController",
    "BatchControllerBase",
    "CheckReport",
    "ConfigError",
    "Controller",
    "ControllerError",
    "Disturbances",
    "DoublePendulumParameters",
    "OfficialController",
    "Rollouts",
    "Scenario",
    "SimulationConfig",
    "Trajectory",
    "UnknownControllerError",
    "WorkbenchError",
    "__version__",
    "check_controller",
    "compare",
    "make",
    "names",
    "parameters",
    "read_trajectory_csv",
    "register",
    "robustness",
    "score",
    "simulate",
    "wrap_angle_errors",
]

if TYPE_CHECKING:
    from workbench.api import compare, robustness, score, simulate
    from workbench.check import CheckReport, check_controller
    from workbench.controllers.base import BatchController, BatchControllerBase, Controller, wrap_angle_errors
    from workbench.controllers.official_api import AbstractController as OfficialController
    from workbench.errors import ConfigError, ControllerError, UnknownControllerError, WorkbenchError
    from workbench.models.double_pendulum.parameters import DoublePendulumParameters
    from workbench.models.double_pendulum.parameters import v2_parameters as parameters
    from workbench.registry import make, names, register
    from workbench.simulator import Disturbances, Scenario, SimulationConfig
    from workbench.trajectory import Rollouts, Trajectory, read_trajectory_csv


def __getattr__(name: str) -> Any:
    target = _EXPORTS.get(name)
    if target is None:
        raise AttributeError(f"module 'workbench' has no attribute {name!r}")
    module, _, attr = target.partition(":")
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
