"""The verbs of the public API (`workbench` re-exports them): simulate, score, robustness, compare.

Each takes a controller as a spec string, a controller object or a factory (`workbench.registry.build`), so
that an in-memory controller is simulated, scored and ranked without writing a file. The results are the
library's value objects, each with ``to_frame()`` (pandas) and a table view in a notebook.
"""

from __future__ import annotations

import copy
import numbers
import os
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Literal

from workbench import registry
from workbench.errors import ConfigError, ControllerError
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

__all__ = ["USER_RUNS", "Failures", "check_seed", "compare", "robustness", "score", "simulate"]

#: Where a user's `compare` writes by default (a folder of theirs, never the committed ``reports/``).
USER_RUNS = "workbench-runs"
#: What `score` and `simulate` do when the controller fails (raises, returns a wrong shape or a non-finite
#: control): ``"raise"`` a `workbench.errors.ControllerError`, or ``"return"`` the result with the failure in
#: its trajectory (``.trajectory.failure``, ``Rollouts.failures``).
Failures = Literal["raise", "return"]


def simulate(
    controller: ControllerSource,
    system: str | System,
    *,
    scenarios: Scenario | Sequence[Scenario] | None = None,
    config: SimulationConfig | None = None,
    seed: int = 0,
    x0: ArrayLike | None = None,
    bound: float | None = None,
    failures: Failures = "raise",
) -> Rollouts:
    """Simulate ``controller`` on ``system``: by default one rollout of its nominal plant.

    Parameters
    ----------
    controller : str, controller or factory
        Its control has the system's width: torques (2,) [Nm] of the double pendulum, the cart force (1,) [N].
    system : str or System
        ``"acrobot"``, ``"pendubot"``, ``"cartpole"`` or the `System`.
    scenarios : Scenario or sequence of Scenario, optional
        One per rollout (plant, actuation, disturbances); default: the v2 performance scenario under
        ``bound`` (default: the controller's own, `workbench.registry.bound_of`), the cart-pole's
        nominal plant (`workbench.models.systems.System.nominal_parameters`) under the force bound ``bound`` [N]
        (default 2.5).
    config : SimulationConfig, optional
        Time grid, initial state and integrator (default: the system's ``dt`` and ``horizon``, RK4, hanging:
        10 s at 2 ms for the double pendulum, 3 s at 10 ms for the cart-pole).
    seed : int
        Seed of the scenarios' noise (an integer >= 0).
    x0 : array_like, shape (B, 4), optional
        One initial state per rollout (the double pendulum's [rad, rad, rad/s, rad/s], the cart-pole's [m, rad,
        m/s, rad/s]).
    failures : {"raise", "return"}
        A controller that raises, returns a wrong shape or a non-finite control: ``"raise"`` a
        `workbench.errors.ControllerError` (the first failed rollout's reason, time [s] and value; what the
        controller raised is its ``__cause__``), ``"return"`` the rollouts with ``.failures`` set.

    Returns
    -------
    Rollouts
        ``rollouts[i]`` is the `Trajectory` of rollout ``i``; ``rollouts[0].to_frame()`` a DataFrame.

    Raises
    ------
    ControllerError
        The controller failed in a rollout (unless ``failures="return"``).
    """
    from workbench.simulator import SimulationConfig
    from workbench.simulator import simulate as simulate_batch

    target = get_system(system)
    check_seed(seed)
    ctrl, name = registry.build(controller, target)
    if scenarios is None:
        scenarios = default_scenario(target, controller, bound)
    if config is None:
        config = SimulationConfig(dt=target.dt, t_final=target.horizon)
    watched = _watch(ctrl, failures)
    rollouts = simulate_batch(watched, scenarios, config=config, seed=seed, x0=x0)
    _raise_first(rollouts.failures, watched, name)
    return rollouts


def default_scenario(target: System, controller: ControllerSource, bound: float | None) -> Scenario:
    """The suite's nominal scenario: the v2 performance plant, the cart-pole's nominal one under ``bound``."""
    return suite_of(target).default_scenario(target, controller, bound)


def score(
    controller: ControllerSource | Trajectory,
    system: str | System,
    *,
    bound: float | None = None,
    progress: Callable[[str, int, int], None] | bool | None = None,
    failures: Failures = "raise",
) -> PerformanceResult | SwingupResult:
    """The system's performance protocol: simulate ``controller`` (or take a `Trajectory`) and score it.

    The v2 performance protocol of the acrobot and the pendubot; the ``cartpole-swingup`` protocol of the
    cart-pole (`workbench.suites.cartpole.protocol`).

    Parameters
    ----------
    controller : str, controller, factory or Trajectory
        A trajectory (e.g. `workbench.trajectory.read_trajectory_csv` of an official CSV) is scored as it is.
    system : str or System
        ``"acrobot"``, ``"pendubot"``, ``"cartpole"`` or the `System`.
    bound : float, optional
        Plant torque limit on the actuated joint [Nm] (default: the controller's own); for the cart-pole the
        force bound [N] (default 2.5).
    progress : callable or bool, optional
        ``progress("performance", steps_done, n_steps)`` (`workbench.progress.ProgressCallback`); True: a
        progress bar (tqdm, in a notebook too).
    failures : {"raise", "return"}
        A controller that raises, returns a wrong shape or a non-finite control: ``"raise"`` a
        `workbench.errors.ControllerError` with the reason, the time [s] and the value (what the controller
        raised is its ``__cause__``); ``"return"`` the result, scored as a run without a swing-up, with the
        reason in ``.trajectory.failure``.

    Returns
    -------
    PerformanceResult or SwingupResult
        ``.score`` (RealAI; the cart-pole's swing-up time [s], ``inf`` without one), ``.trajectory``;
        ``.to_frame()`` one row.

    Raises
    ------
    ControllerError
        The controller failed (unless ``failures="return"``).
    """
    from workbench.trajectory import Trajectory

    target = get_system(system)
    suite = suite_of(target)
    if isinstance(controller, Trajectory):
        return suite.score_trajectory(controller, target, bound)
    ctrl, name = registry.build(controller, target)
    report = _progress(progress)
    shown = (lambda done, total: report("performance", done, total)) if report else None
    watched = _watch(ctrl, failures)
    result = suite.score(watched, target, suite.bound(controller, target, bound), progress=shown)
    _raise_first((result.trajectory.failure,), watched, name)
    return result


def robustness(
    controller: ControllerSource,
    system: str | System,
    *,
    seed: int = 0,
    bound: float | None = None,
    perturbations: Sequence[PerturbationProfile] | None = None,
    progress: Callable[[str, int, int], None] | bool | None = None,
    protocol: str = "v2",
) -> RobustnessResult | CombinedResult | CartPoleRobustnessResult:
    """The system's robustness protocol: the v2 722-run grid (spec 3.2); for the cart-pole our own grid
    (`workbench.suites.cartpole.protocol`, 84 runs, one factor at a time; not the paper's).

    Parameters
    ----------
    controller : str, controller or factory
    system : str or System
        ``"acrobot"``, ``"pendubot"``, ``"cartpole"`` or the `System`.
    seed : int
        Seed of the noise and of the perturbation profiles (an integer >= 0).
    bound : float, optional
        Plant torque limit on the actuated joint [Nm] (default: the controller's own).
    perturbations : sequence of 50 PerturbationProfile, optional
        Replay given profiles (e.g. the published ones).
    progress : callable or bool, optional
        ``progress(test, steps_done, n_steps)``; True: a progress bar per test (tqdm, in a notebook too).
    protocol : str
        ``"v2"``: the system's robustness grid; ``"combined"``: our combined-disturbance test of the acrobot and
        the pendubot (200 runs, not official; `workbench.suites.v2.combined`); ``"v2-resampled"``: our resampled
        grid of the acrobot and the pendubot (not official: the v2 grid with every test's points drawn from
        ``seed``; `workbench.suites.v2.resampled`).

    Returns
    -------
    RobustnessResult, CombinedResult or CartPoleRobustnessResult
        ``.scores`` (six sub-scores, ``.overall``; the cart-pole's: a success fraction per factor and
        ``overall``), ``.runs``; ``.to_frame()`` one row per run. A run whose controller failed is a failed
        run (its ``failure`` says why), as the protocol counts it.
    """
    target = get_system(system)
    suite = suite_of(target)
    check_seed(seed)
    suite.check_robustness(protocol, perturbations=perturbations is not None, ray=False)
    ctrl, _ = registry.build(controller, target)
    bound = suite.bound(controller, target, bound)
    return suite.robustness(ctrl, target, protocol=protocol, seed=seed, bound=bound, perturbations=perturbations,
                            progress=_progress(progress))  # fmt: skip


def compare(
    controllers: Sequence[ControllerSource],
    system: str | System,
    *,
    out: str | os.PathLike[str] = USER_RUNS,
    names: Sequence[str | None] | None = None,
    seeds: Sequence[int] = (0,),
    bound: float | None = None,
    robustness: bool = True,
    force: bool = False,
    animations: bool = True,
    progress: Progress | bool | None = None,
    published: bool = True,
    ray: RayBackend | None = None,
    suite: str | None = None,
    resampled_seeds: Sequence[int] = (),
) -> CompareResult:
    """Rank ``controllers`` on the system's protocols and write the leaderboard under ``out/<system>/`` (default
    ``./workbench-runs/<system>/``; the committed boards in ``reports/`` are `make compare`'s): both v2
    protocols; for the cart-pole its swing-up and our robustness grid, beside the time-optimal bound
    (`workbench.suites.cartpole.suite`; ``bound`` is then the force bound [N], ``published`` and ``ray``
    do not apply).

    Specs are cached (an unchanged spec or seed is not recomputed); objects and factories are computed every
    time. ``seeds``: the robustness grid's seeds (a v2 board shows the means over them, each with the 95 % interval
    of the grid's sample, a stratified bootstrap of its runs, `workbench.bootstrap`; the cart-pole's board, Student
    intervals over them);
    ``published``: add the official leaderboard's rows; ``ray``: a `workbench.distributed.RayBackend` to run the
    grids on; ``progress``: ``progress(task, done, total)`` or True for bars (tqdm). See
    `workbench.comparison.compare` for the rest.

    ``suite``: another of the system's suites by name (``"v3"``: the ICRA 2025 protocol, its board under
    ``out/<system>-v3/``).

    ``resampled_seeds``: held-out seeds of our resampled grid (the acrobot and the pendubot; ours, not official:
    `workbench.suites.v2.resampled`); each is a whole grid, none by default. The board then has its robustness and
    final score with bootstrap intervals after the official columns.

    ``names``: the row name of each controller (None: its default, `workbench.registry.label`: a spec itself,
    a plug-in file's ``file.py:attr``, an object's class and a digest of its settings).

    Returns
    -------
    CompareResult
        ``.to_frame()`` is the leaderboard.

    Raises
    ------
    ConfigError
        ``names`` does not have one entry per controller, or two different controllers go by one name.
    """
    from workbench.comparison import compare as compare_system

    sources = named_controllers(controllers, names)
    seeds = [check_seed(s, "seeds") for s in seeds]
    resampled = [check_seed(s, "resampled_seeds") for s in resampled_seeds]
    return compare_system(get_system(system), sources, out=out, seeds=seeds, bound=bound, robustness=robustness,
                          force=force, progress=_progress(progress), animations=animations, published=published,
                          ray=ray, suite=suite, resampled_seeds=resampled)  # fmt: skip


def named_controllers(
    controllers: Sequence[ControllerSource], names: Sequence[str | None] | None = None
) -> list[ControllerSource]:
    """The controllers of a compare under their row names: ``names[i]`` (when given and not None) or their
    `workbench.registry.label`; a `ConfigError` when two different specs would share a row."""
    if names is not None and len(names) != len(controllers):
        raise ConfigError(f"names must have one entry per controller: {len(names)} names for "
                          f"{len(controllers)} controllers")  # fmt: skip
    given = list(names) if names is not None else [None] * len(controllers)
    sources = [registry.named(c, n) if n is not None else c for c, n in zip(controllers, given, strict=True)]
    seen: dict[str, str] = {}
    for source in sources:
        if not isinstance(source, str):  # objects and factories sharing a name are numbered by the compare
            continue
        name = registry.label(source)
        other = seen.setdefault(name, source)
        if registry.spec_of(other) != registry.spec_of(source):
            raise ConfigError(f"{registry.spec_of(other)!r} and {registry.spec_of(source)!r} would both be "
                              f"the row {name!r}: name them (--name, or names= in Python)")  # fmt: skip
    return sources


def check_seed(seed: Any, what: str = "seed") -> int:
    """``seed`` as an int, or a `ConfigError` naming the valid range (integers >= 0, numpy's seeds)."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ConfigError(f"{what} must be an integer >= 0 (0, 1, 2, ...), got {seed!r}")
    return int(seed)


def _progress(progress: Callable[[str, int, int], None] | bool | None) -> Callable[[str, int, int], None] | None:
    """The progress callback of a verb's ``progress`` argument: True gives one tqdm bar per task
    (``tqdm.auto``: a widget in a notebook, text on a terminal)."""
    if progress is True:
        return _TqdmProgress()
    return progress or None


class _TqdmProgress:
    """``progress(task, done, total)`` as one `tqdm.auto` bar per task, closed when the task completes."""

    def __init__(self) -> None:
        self._bars: dict[str, Any] = {}

    def __call__(self, task: str, done: int, total: int) -> None:
        from tqdm.auto import tqdm

        bar = self._bars.get(task)
        if bar is None:
            bar = self._bars[task] = tqdm(total=total, desc=task, unit="step", leave=True)
        bar.total = total
        bar.update(done - bar.n)
        if done >= total:
            bar.close()


# -- controller failures as typed errors -------------------------------------------------------------------------


class _Seen:
    """What one copy of a watched controller last returned, and what it raised."""

    def __init__(self) -> None:
        self.output: Any = None
        self.error: BaseException | None = None


class _WatchedScalar:
    """A scalar controller that notes its outputs and exceptions for the error of a failed rollout (the
    simulator keeps only their text); one `_Seen` per deep copy, i.e. per rollout, in the copies' order."""

    def __init__(self, inner: Any, seen: list[_Seen]) -> None:
        self._inner, self._seen, self._mine = inner, seen, _Seen()

    def __deepcopy__(self, memo: dict[int, Any]) -> _WatchedScalar:
        clone = _WatchedScalar(copy.deepcopy(self._inner, memo), self._seen)
        self._seen.append(clone._mine)
        return clone

    def reset(self) -> None:
        self._inner.reset()

    def get_control_output(self, x: Any, t: float) -> Any:
        try:
            u = self._inner.get_control_output(x, t)
        except Exception as exc:
            self._mine.error = exc
            raise
        self._mine.output = u
        return u


class _WatchedBatch:
    """A batch controller that notes its last output and exception (see `_WatchedScalar`)."""

    def __init__(self, inner: Any, seen: list[_Seen]) -> None:
        self._inner, self._mine = inner, _Seen()
        seen.append(self._mine)

    def reset_batch(self, n: int) -> None:
        self._inner.reset_batch(n)

    def get_control_output_batch(self, x: Any, t: float, index: Any) -> Any:
        try:
            u = self._inner.get_control_output_batch(x, t, index)
        except Exception as exc:
            self._mine.error = exc
            raise
        self._mine.output = u
        return u


def _watch(controller: Any, failures: Failures) -> Any:
    """``controller`` as the simulator will call it: watched when its failures are to raise."""
    from workbench.controllers.base import is_batch_controller, is_scalar_controller

    if failures not in ("raise", "return"):
        raise ConfigError(f"failures must be 'raise' or 'return', got {failures!r}")
    if failures == "return":
        return controller
    if is_batch_controller(controller):
        return _WatchedBatch(controller, [])
    if is_scalar_controller(controller):
        return _WatchedScalar(controller, [])
    return controller  # not a controller: the simulator says so


def _raise_first(failures: Sequence[str | None], watched: Any, name: str) -> None:
    """Raise the `ControllerError` of the first failed rollout of a watched controller (nothing otherwise)."""
    if not isinstance(watched, _WatchedScalar | _WatchedBatch):
        return
    failed = [i for i, f in enumerate(failures) if f is not None]
    if not failed:
        return
    i = failed[0]
    seen = watched._seen if isinstance(watched, _WatchedScalar) else [watched._mine]
    noted = seen[i] if isinstance(watched, _WatchedScalar) and i < len(seen) else seen[0] if seen else _Seen()
    value = noted.output if noted.error is None else None
    if isinstance(watched, _WatchedBatch) and "non-finite" in (failures[i] or ""):
        value = None  # a batch's output holds every row: the failure text names the failed row's value
    rollout = i if len(failures) > 1 else None
    error = ControllerError.from_failure(failures[i] or "", controller=name, value=value, rollout=rollout,
                                         cause=noted.error)  # fmt: skip
    raise error from noted.error
