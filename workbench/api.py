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
from workbench.models.systems import System, get_system
from workbench.suites.base import suite_of

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from workbench.comparison import CompareResult
    from workbench.distributed import RayBackend
    from workbench.perturbations import PerturbationProfile
    from workbench.registry import ControllerSource
    from workbench.simulator import Scenario, SimulationConfig
    from workbench.suites.base import Progress
    from workbench.suites.cartpole.protocol import CartPoleRobustnessResult, SwingupResult
    from workbench.suites.v2.combined import CombinedResult
    from workbench.suites.v2.grid import RobustnessResult
    from workbench.suites.v2.performance import PerformanceResult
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
    """The suite's nominal scenario: the v2 performance plant, the cart-pole's nominal one under ``bound``."""
    return suite_of(target).default_scenario(target, controller, bound)


def score(
    controller: ControllerSource | Trajectory,
    system: str,
    *,
    plant_torque: float | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> PerformanceResult | SwingupResult:
    """The system's performance protocol: simulate ``controller`` (or take a `Trajectory`) and score it.

    The v2 performance protocol of the acrobot and the pendubot; the ``cartpole-swingup`` protocol of the
    cart-pole (`workbench.suites.cartpole.protocol`).

    Parameters
    ----------
    controller : str, controller, factory or Trajectory
        A trajectory (e.g. `workbench.trajectory.read_trajectory_csv` of an official CSV) is scored as it is.
    system : {"acrobot", "pendubot", "cartpole"}
    plant_torque : float, optional
        Plant torque limit on the actuated joint [Nm] (default: the controller's own); for the cart-pole the
        force bound [N] (default 2.5).
    progress : callable, optional
        ``progress("performance", steps_done, n_steps)`` (`workbench.progress.ProgressCallback`).

    Returns
    -------
    PerformanceResult or SwingupResult
        ``.score`` (RealAI; the cart-pole's swing-up time [s], ``inf`` without one), ``.trajectory``;
        ``.to_frame()`` one row.
    """
    from workbench.trajectory import Trajectory

    target = get_system(system)
    suite = suite_of(target)
    if isinstance(controller, Trajectory):
        return suite.score_trajectory(controller, target, plant_torque)
    ctrl, _ = registry.build(controller, target.name)
    shown = (lambda done, total: progress("performance", done, total)) if progress else None
    return suite.score(ctrl, target, suite.bound(controller, target, plant_torque), progress=shown)


def robustness(
    controller: ControllerSource,
    system: str,
    *,
    seed: int = 0,
    plant_torque: float | None = None,
    perturbations: Sequence[PerturbationProfile] | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    protocol: str = "v2",
) -> RobustnessResult | CombinedResult | CartPoleRobustnessResult:
    """The system's robustness protocol: the v2 722-run grid (spec 3.2); for the cart-pole our own grid
    (`workbench.suites.cartpole.protocol`, 84 runs, one factor at a time; not the paper's).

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
    protocol : str
        ``"v2"``: the system's robustness grid; ``"combined"``: our combined-disturbance test of the acrobot and
        the pendubot (200 runs, not official; `workbench.suites.v2.combined`).

    Returns
    -------
    RobustnessResult, CombinedResult or CartPoleRobustnessResult
        ``.scores`` (six sub-scores, ``.overall``; the cart-pole's: a success fraction per factor and
        ``overall``), ``.runs``; ``.to_frame()`` one row per run.
    """
    target = get_system(system)
    suite = suite_of(target)
    suite.check_robustness(protocol, perturbations=perturbations is not None, ray=False)
    ctrl, _ = registry.build(controller, target.name)
    bound = suite.bound(controller, target, plant_torque)
    return suite.robustness(ctrl, target, protocol=protocol, seed=seed, bound=bound, perturbations=perturbations,
                            progress=progress)  # fmt: skip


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
    (`workbench.suites.cartpole.suite`; ``plant_torque`` is then the force bound [N], ``published`` and ``ray``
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
