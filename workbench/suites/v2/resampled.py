"""Our resampled v2 grid (ours, not official): the v2 grid with every test's points drawn from the seed.

The official grid (`workbench.suites.v2.grid`) tests fixed points: 21 values per model parameter, 21 torque
responsiveness factors, 21 delays and 21 levels of each noise are the same under every seed, so a held-out seed
re-tests only its noise draws and perturbation profiles, and a controller tuned on the fixed points is scored on
the points it was tuned on. This protocol keeps everything else of the v2 grid (spec 3.2): the same six tests in the
same order, the same ranges, 21 points per test, 10 repetitions per noise level, the same 50 perturbation profiles
of the seed, the same plant, horizon, success box and sub-scores (`workbench.suites.v2.grid.sub_scores`), and
draws the points from the seed:

- each model parameter: 21 values uniform in the test's range (the official values' smallest to largest);
- torque responsiveness: 21 factors uniform in [0.1, 2.0];
- measurement delay: 21 delays uniform over the simulator's steps in the range, 0-20 steps of 2 ms (0-40 ms);
- velocity and torque noise: 21 levels uniform in [0, 0.5] rad/s and [0, 1.1] Nm, 10 repetitions each;
- perturbations: the seed's 50 profiles, as in the official grid (`workbench.suites.v2.grid.perturbation_profiles`).

So every one of the 722 runs changes with the seed and a held-out seed re-tests the whole robustness score. Test
``k`` (in `POINT_TESTS` order) draws its points from ``SeedSequence(seed, spawn_key=(POINTS_SPAWN_KEY, k))``; run
``i`` of the grid draws its noise as in the official grid (its position is its seed key), so any split of the grid
into batches, locally or on Ray (`workbench.distributed`), gives every run the same scenario and the same noise.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from workbench.models.double_pendulum.parameters import DoublePendulumParameters, v2_parameters
from workbench.models.errors import ConfigError
from workbench.models.systems import AI_OLYMPICS_V2, System
from workbench.perturbations import PerturbationProfile
from workbench.simulator import Disturbances, Scenario
from workbench.suites.v2.grid import (
    MODEL_TESTS,
    N_PERTURBATIONS,
    N_REPETITIONS,
    N_VALUES,
    TESTS,
    GridRun,
    RobustnessResult,
    RunResult,
    assemble,
    check_tests,
    evaluate_runs,
    model_parameter_values,
    perturbation_profiles,
    vary_parameter,
)

__all__ = [
    "CLI_NAME",
    "DELAY_STEPS",
    "POINT_TESTS",
    "PROTOCOL",
    "RANGES",
    "ResampledResult",
    "draw_points",
    "official_points",
    "point_ranges",
    "resampled_runs",
    "run_resampled",
    "runs_at",
]

#: The protocol's name on the board and in its results (ours, not official).
PROTOCOL = "workbench-v2-resampled-v1"
#: Its ``--protocol`` name (`workbench robustness`).
CLI_NAME = "v2-resampled"
#: spawn key of the generators the points are drawn from (rollouts use (i, stream), the profiles (1_000_000,)).
POINTS_SPAWN_KEY = 2_000_000
#: The tests whose points are drawn, in the order of their generators: each model parameter, then the others.
POINT_TESTS = (*(f"model:{name}" for name in MODEL_TESTS), "measurement_noise", "torque_noise", "responsiveness",
               "delay")  # fmt: skip
#: The ranges of the tests other than the model's, as the official grid's points span them (spec 3.2; a test
#: checks them against `workbench.suites.v2.grid.grid_scenarios`): velocity noise sigma [rad/s], torque noise
#: sigma [Nm], the responsiveness factor, the delay [s].
RANGES = {"measurement_noise": (0.0, 0.5), "torque_noise": (0.0, 1.1), "responsiveness": (0.1, 2.0),
          "delay": (0.0, 0.04)}  # fmt: skip
#: The simulator's time step [s]: a delay acts in whole steps (``int(delay / dt)``), so delays are drawn as steps.
DT = 0.002
#: The delays of the range in steps (0-20 steps of 2 ms).
DELAY_STEPS = round(RANGES["delay"][1] / DT)


def point_ranges(system: System, bound: float = 6.0) -> dict[str, tuple[float, float]]:
    """The range of each test of `POINT_TESTS`: the smallest and largest official value (model parameters in the
    plant's units; ``m1r1``/``m2r2`` are products ``m r`` [kg m]), the others `RANGES`."""
    nominal = v2_parameters(system.name, bound)
    ranges = {}
    for name in MODEL_TESTS:
        values = model_parameter_values(name, nominal)
        ranges[f"model:{name}"] = (float(values.min()), float(values.max()))
    return ranges | dict(RANGES)


def official_points(system: System, bound: float = 6.0) -> dict[str, np.ndarray]:
    """The official grid's points of each test of `POINT_TESTS` (spec 3.2): what `runs_at` turns into the
    official grid's 722 runs."""
    nominal = v2_parameters(system.name, bound)
    points = {f"model:{name}": model_parameter_values(name, nominal) for name in MODEL_TESTS}
    for test, (low, high) in RANGES.items():
        points[test] = np.linspace(low, high, N_VALUES)
    return points


def draw_points(system: System, seed: int, bound: float = 6.0) -> dict[str, np.ndarray]:
    """The points of each test of `POINT_TESTS` under ``seed``: 21 values uniform in the test's range
    (`point_ranges`), sorted; delays uniform over the whole steps 0-20 [s] (module docstring)."""
    points = {}
    for k, (test, (low, high)) in enumerate(point_ranges(system, bound).items()):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(POINTS_SPAWN_KEY, k)))
        if test == "delay":
            points[test] = np.sort(rng.integers(0, DELAY_STEPS + 1, N_VALUES)) * DT
        else:
            points[test] = np.sort(rng.uniform(low, high, N_VALUES))
    return points


def runs_at(system: System, points: Mapping[str, np.ndarray], *, perturbations: Sequence[PerturbationProfile],
            bound: float = 6.0) -> list[GridRun]:  # fmt: skip
    """The 722 runs of a v2 grid at the given points (`POINT_TESTS` -> values), in the protocol's order (model,
    noises, responsiveness, delay, perturbations): `official_points` give the official grid's runs
    (`workbench.suites.v2.grid.grid_scenarios`), `draw_points` the resampled grid's."""
    missing = set(POINT_TESTS) - set(points)
    if missing:
        raise ConfigError(f"points of {sorted(missing)} missing; a grid needs {', '.join(POINT_TESTS)}")
    if len(perturbations) != N_PERTURBATIONS:
        raise ConfigError(f"the protocol uses {N_PERTURBATIONS} perturbation profiles, got {len(perturbations)}")
    nominal = v2_parameters(system.name, bound)
    (active,) = system.actuated
    runs: list[GridRun] = []

    def add(test: str, parameter: str, value: float, rep: int, plant: DoublePendulumParameters, **dist: Any) -> None:
        label = f"{test}:{parameter}={value:.6g}" + (f"#{rep}" if test.endswith("noise") else "")
        scen = Scenario(plant=plant, actuation="selection", disturbances=Disturbances(**dist), label=label)
        runs.append(GridRun(test, parameter, float(value), rep, scen))

    for name in MODEL_TESTS:
        for v in points[f"model:{name}"]:
            add("model", name, v, 0, vary_parameter(nominal, name, v))
    for sigma in points["measurement_noise"]:
        for rep in range(N_REPETITIONS):
            add("measurement_noise", "sigma", sigma, rep, nominal, measurement_noise=(0.0, 0.0, sigma, sigma))
    for sigma in points["torque_noise"]:
        noise = [0.0, 0.0]
        noise[active] = sigma  # only joints with a torque limit (spec 3.2)
        for rep in range(N_REPETITIONS):
            add("torque_noise", "sigma", sigma, rep, nominal, torque_noise=tuple(noise))
    for k in points["responsiveness"]:
        add("responsiveness", "k", k, 0, nominal, responsiveness=k)
    for d in points["delay"]:
        add("delay", "delay", d, 0, nominal, delay=d, delay_mode="posvel")
    for i, profile in enumerate(perturbations):
        add("perturbation", "profile", i, 0, nominal, perturbation=profile)
    return runs


def resampled_runs(system: System, *, seed: int, bound: float = 6.0,
                   perturbations: Sequence[PerturbationProfile] | None = None) -> list[GridRun]:  # fmt: skip
    """The 722 runs of the resampled grid under ``seed`` (``perturbations``: the seed's profiles, drawn when not
    given; a Ray worker is handed them)."""
    profiles = list(perturbations) if perturbations is not None else perturbation_profiles(seed)
    return runs_at(system, draw_points(system, seed, bound), perturbations=profiles, bound=bound)


@dataclass(frozen=True, repr=False)
class ResampledResult(RobustnessResult):
    """A `workbench.suites.v2.grid.RobustnessResult` of the resampled grid (its JSON names this protocol)."""

    def to_json(self) -> dict[str, Any]:
        return super().to_json() | {"protocol": PROTOCOL}

    @classmethod
    def of(cls, result: RobustnessResult) -> ResampledResult:
        """``result`` (the grid's assembled runs) as a result of this protocol."""
        return cls(**{f.name: getattr(result, f.name) for f in fields(result)})


def run_resampled(
    controller: Any,
    system: System,
    *,
    seed: int = 0,
    bound: float = 6.0,
    tests: Sequence[str] = TESTS,
    progress: Callable[[str, int, int], None] | None = None,
    backend: str = "auto",
) -> ResampledResult:
    """Run the resampled grid on ``controller``, one batch per test (as
    `workbench.suites.v2.grid.run_robustness` runs the official one).

    Parameters
    ----------
    controller : object
        Batch or scalar controller (see `workbench.simulator.simulate`).
    system : System
        The acrobot or the pendubot.
    seed : int
        Seed of the points, the noise and the perturbation profiles.
    bound : float
        Plant torque limit on the actuated joint [Nm].
    tests : sequence of str
        Subset of `workbench.suites.v2.grid.TESTS` to run (sub-scores of skipped tests are NaN).
    progress : callable, optional
        ``progress(test, steps_done, n_steps)`` during each test's batch.
    backend : {"auto", "c", "casadi"}
        The simulator's plant backend.
    """
    system.require_protocol(AI_OLYMPICS_V2)
    check_tests(tests)
    profiles = perturbation_profiles(seed)
    runs = resampled_runs(system, seed=seed, bound=bound, perturbations=profiles)
    results: list[RunResult] = []
    for test in TESTS:
        if test not in tests:
            continue
        positions = [i for i, r in enumerate(runs) if r.test == test]
        report = (lambda done, total, _t=test: progress(_t, done, total)) if progress else None
        results += evaluate_runs(controller, runs, positions, seed=seed, progress=report, backend=backend)
    return ResampledResult.of(assemble(system.name, seed, results, profiles))
