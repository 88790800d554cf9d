"""The verbs of the public API (`workbench` re-exports them): simulate, score, robustness, compare.

Each takes a controller as a spec string, a controller object or a factory (`workbench.registry.build`), so
that an in-memory controller is simulated, scored and ranked without writing a file. The results are the
library's value objects, each with ``to_frame()`` (pandas) and a table view in a notebook.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from workbench import registry
from workbench.errors import ConfigError
from workbench.models.systems import CARTPOLE_SWINGUP, V2_PERFORMANCE, V2_ROBUSTNESS, System, get_system

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from workbench.cartpole_protocol import CartPoleRobustnessResult, SwingupResult
    from workbench.comparison import CompareResult, Progress
    from workbench.distributed import RayBackend
    from workbench.perturbations import PerturbationProfile
    from workbench.protocols import PerformanceResult
    from workbench.registry import ControllerSource
    from workbench.robustness_grid import RobustnessResult
    from workbench.simulator import Scenario, SimulationConfig
    from workbench.trajectory import Rollouts, Trajectory

__all__ = ["compare", "robustness", "score", "simulate"]


def simulate(
    controller: ControllerSource,
    system: str,
    *,
    scenarios: Scenario | Sequence[Scenario] | None = None,
    config: SimulationConfig | None = None,
    seed: int = 0,
    x0: ArrayLike | None = None,
    plant_torque: float | None = None,
) -> Rollouts:
    """Simulate ``controller`` on ``system``: by default one rollout of its nominal plant.

    Parameters
    ----------
    controller : str, controller or factory
        Its control has the system's width: torques (2,) [Nm] of the double pendulum, the cart force (1,) [N].
    system : {"acrobot", "pendubot", "cartpole"}
    scenarios : Scenario or sequence of Scenario, optional
        One per rollout (plant, actuation, disturbances); default: the v2 performance scenario under
        ``plant_torque`` (default: the controller's own, `workbench.registry.plant_torque`), the cart-pole's
        nominal plant (`workbench.models.systems.System.nominal_parameters`) under the force bound ``plant_torque`` [N]
        (default 2.5).
    config : SimulationConfig, optional
        Time grid, initial state and integrator (default: the system's ``dt`` and ``horizon``, RK4, hanging:
        10 s at 2 ms for the double pendulum, 3 s at 10 ms for the cart-pole).
    seed : int
        Seed of the scenarios' noise.
    x0 : array_like, shape (B, 4), optional
        One initial state per rollout (the double pendulum's [rad, rad, rad/s, rad/s], the cart-pole's [m, rad,
        m/s, rad/s]).

    Returns
    -------
    Rollouts
        ``rollouts[i]`` is the `Trajectory` of rollout ``i``; ``rollouts[0].to_frame()`` a DataFrame.
    """
    from workbench.simulator import SimulationConfig
    from workbench.simulator import simulate as simulate_batch

    target = get_system(system)
    ctrl, _ = registry.build(controller, target.name)
    if scenarios is None:
        scenarios = default_scenario(target, controller, plant_torque)
    if config is None:
        config = SimulationConfig(dt=target.dt, t_final=target.horizon)
    return simulate_batch(ctrl, scenarios, config=config, seed=seed, x0=x0)


def default_scenario(target: System, controller: ControllerSource, bound: float | None) -> Scenario:
    """The v2 performance scenario where the system has it, else its nominal plant under ``bound``."""
    from workbench.protocols import performance_scenario
    from workbench.simulator import Scenario

    if V2_PERFORMANCE in target.protocols:
        return performance_scenario(target.name, registry.plant_torque(controller, bound))
    return Scenario(plant=target.nominal_parameters(bound), label="nominal")


def score(
    controller: ControllerSource | Trajectory, system: str, *, plant_torque: float | None = None
) -> PerformanceResult | SwingupResult:
    """The system's performance protocol: simulate ``controller`` (or take a `Trajectory`) and score it.

    The v2 performance protocol of the acrobot and the pendubot; the ``cartpole-swingup`` protocol of the
    cart-pole (`workbench.cartpole_protocol`).

    Parameters
    ----------
    controller : str, controller, factory or Trajectory
        A trajectory (e.g. `workbench.trajectory.read_trajectory_csv` of an official CSV) is scored as it is.
    system : {"acrobot", "pendubot", "cartpole"}
    plant_torque : float, optional
        Plant torque limit on the actuated joint [Nm] (default: the controller's own); for the cart-pole the
        force bound [N] (default 2.5).

    Returns
    -------
    PerformanceResult or SwingupResult
        ``.score`` (RealAI; the cart-pole's swing-up time [s], ``inf`` without one), ``.trajectory``;
        ``.to_frame()`` one row.
    """
    from workbench.protocols import PerformanceResult, run_performance
    from workbench.scores import performance_criteria
    from workbench.trajectory import Trajectory

    target = get_system(system)
    if CARTPOLE_SWINGUP in target.protocols:
        return _score_swingup(controller, target, plant_torque)
    target.require_protocol(V2_PERFORMANCE)
    system = target.name
    if isinstance(controller, Trajectory):
        from workbench.models.parameters import v2_parameters

        params = v2_parameters(system)
        return PerformanceResult(system, controller, performance_criteria(controller, l1=params.l1, l2=params.l2))
    ctrl, _ = registry.build(controller, system)
    return run_performance(ctrl, system, plant_torque=registry.plant_torque(controller, plant_torque))


def _score_swingup(controller: ControllerSource | Trajectory, target: System, bound: float | None) -> SwingupResult:
    from workbench.cartpole_protocol import run_swingup, score_swingup
    from workbench.trajectory import Trajectory

    if isinstance(controller, Trajectory):
        return score_swingup(controller, target.nominal_parameters(bound), target)
    ctrl, _ = registry.build(controller, target.name)
    return run_swingup(ctrl, target, force_limit=bound)


def robustness(
    controller: ControllerSource,
    system: str,
    *,
    seed: int = 0,
    plant_torque: float | None = None,
    perturbations: Sequence[PerturbationProfile] | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> RobustnessResult | CartPoleRobustnessResult:
    """The system's robustness protocol: the v2 722-run grid (spec 3.2); for the cart-pole our own grid
    (`workbench.cartpole_protocol`, 84 runs, one factor at a time; not the paper's).

    Parameters
    ----------
    controller : str, controller or factory
    system : {"acrobot", "pendubot"}
    seed : int
        Seed of the noise and of the perturbation profiles.
    plant_torque : float, optional
        Plant torque limit on the actuated joint [Nm] (default: the controller's own).
    perturbations : sequence of 50 PerturbationProfile, optional
        Replay given profiles (e.g. the published ones).
    progress : callable, optional
        ``progress(test, steps_done, n_steps)``.

    Returns
    -------
    RobustnessResult or CartPoleRobustnessResult
        ``.scores`` (six sub-scores, ``.overall``; the cart-pole's: a success fraction per factor and
        ``overall``), ``.runs``; ``.to_frame()`` one row per run.
    """
    from workbench.robustness_grid import run_robustness

    target = get_system(system)
    if CARTPOLE_SWINGUP in target.protocols:
        from workbench.cartpole_protocol import run_cartpole_robustness

        if perturbations is not None:
            raise ConfigError("the cart-pole's robustness grid has no perturbation profiles to replay")
        ctrl, _ = registry.build(controller, target.name)
        report = (lambda done, total: progress("grid", done, total)) if progress else None
        return run_cartpole_robustness(ctrl, target, seed=seed, force_limit=plant_torque, progress=report)
    target.require_protocol(V2_ROBUSTNESS)
    ctrl, _ = registry.build(controller, system)
    return run_robustness(ctrl, system, seed=seed, plant_torque=registry.plant_torque(controller, plant_torque),
                          perturbations=perturbations, progress=progress)  # fmt: skip


def compare(
    controllers: Sequence[ControllerSource],
    system: str,
    *,
    out: str | os.PathLike[str] = "reports",
    seeds: Sequence[int] = (0,),
    plant_torque: float | None = None,
    robustness: bool = True,
    force: bool = False,
    animations: bool = True,
    progress: Progress | None = None,
    published: bool = True,
    ray: RayBackend | None = None,
) -> CompareResult:
    """Rank ``controllers`` on the system's protocols and write the leaderboard under ``out/<system>/``: both v2
    protocols; for the cart-pole its swing-up and our robustness grid, beside the time-optimal bound
    (`workbench.cartpole_comparison`; ``plant_torque`` is then the force bound [N], ``published`` and ``ray``
    do not apply).

    Specs are cached (an unchanged spec or seed is not recomputed); objects and factories are computed every
    time. ``seeds``: the robustness grid's seeds (the leaderboard shows means and 95 % intervals over them);
    ``published``: add the official leaderboard's rows; ``ray``: a `workbench.distributed.RayBackend` to run the
    grids on. See `workbench.comparison.compare` for the rest.

    Returns
    -------
    CompareResult
        ``.to_frame()`` is the leaderboard.
    """
    from workbench.comparison import compare as compare_system

    return compare_system(system, controllers, out=out, seeds=seeds, plant_torque=plant_torque, robustness=robustness,
                          force=force, progress=progress, animations=animations, published=published,
                          ray=ray)  # fmt: skip
