"""The AI Olympics v2 robustness protocol: the 722-run grid of spec 3.2, run as batches.

Six tests, each a batch of rollouts on the robustness plant (actuation selection matrix, spec 1.4) from the
hanging state for 10 s at dt 0.002 with RK4; a run succeeds when its final state is in the success box.
The controller keeps its own nominal model; only the plant changes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from workbench.models.double_pendulum.parameters import DoublePendulumParameters, v2_parameters
from workbench.models.errors import ConfigError
from workbench.models.systems import AI_OLYMPICS_V2, System
from workbench.perturbations import PerturbationProfile, random_profile
from workbench.results import ResultView, run_counts
from workbench.scores import RobustnessScores, final_state_success, free_cost
from workbench.simulator import Disturbances, Scenario, SimulationConfig, simulate
from workbench.trajectory import Rollouts

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "MODEL_TESTS",
    "N_VALUES",
    "SEEDED_TESTS",
    "TESTS",
    "UNSEEDED_TESTS",
    "GridRun",
    "RobustnessResult",
    "RunResult",
    "grid_scenarios",
    "merge",
    "model_parameter_values",
    "perturbation_profiles",
    "run_from_json",
    "run_robustness",
    "simulate_runs",
    "sub_scores",
]

N_VALUES = 21
N_REPETITIONS = 10
N_PERTURBATIONS = 50
#: Model-parameter tests, in the protocol's order.
MODEL_TESTS = ("Ir", "m1r1", "I1", "b1", "cf1", "m2r2", "m2", "I2", "b2", "cf2")
TESTS = ("model", "measurement_noise", "torque_noise", "responsiveness", "delay", "perturbation")
#: The tests whose runs draw nothing from the seed (no noise, no perturbation profile): the same runs under every
#: seed, so an evaluation over several seeds may run them once and `merge` them into each seed's result.
UNSEEDED_TESTS = ("model", "responsiveness", "delay")
#: The tests whose runs the seed draws (the two noise tests and the perturbation profiles).
SEEDED_TESTS = tuple(t for t in TESTS if t not in UNSEEDED_TESTS)
#: spawn key of the generator the perturbation profiles are drawn from (rollouts use (i, stream)).
PERTURBATION_SPAWN_KEY = (1_000_000,)


def model_parameter_values(name: str, nominal: DoublePendulumParameters) -> np.ndarray:
    """The 21 plant values of one model test (spec 3.2; ``m1r1``/``m2r2`` are products ``m r``)."""
    scale = np.linspace(0.75, 1.25, N_VALUES)
    match name:
        case "Ir":
            return np.linspace(0.0, 1e-4, N_VALUES)
        case "b1" | "b2":
            return np.linspace(-0.1, 0.1, N_VALUES)
        case "cf1" | "cf2":
            return np.linspace(-0.2, 0.2, N_VALUES)
        case "m1r1":
            return scale * (nominal.m1 * nominal.r1)
        case "m2r2":
            return scale * (nominal.m2 * nominal.r2)
        case "I1" | "I2" | "m2":
            return scale * getattr(nominal, name)
    raise ConfigError(f"unknown model test {name!r}; known: {', '.join(MODEL_TESTS)}")


def vary_parameter(nominal: DoublePendulumParameters, name: str, value: float) -> DoublePendulumParameters:
    """``nominal`` with the model test ``name`` (`MODEL_TESTS`) set to ``value`` (one of
    `model_parameter_values`): ``m1r1``/``m2r2`` change r through the product m r, with m and I fixed."""
    if name == "m1r1":  # r changes through m r with m and I fixed
        return nominal.replace(r1=value / nominal.m1)
    if name == "m2r2":
        return nominal.replace(r2=value / nominal.m2)
    return nominal.replace(**{name: float(value)})


def perturbation_profiles(seed: int, n: int = N_PERTURBATIONS) -> list[PerturbationProfile]:
    """``n`` profiles of the v2 protocol (3 pulses per joint, 1 s apart, sigma 0.05-0.1 s, |a| 0.5-5 Nm)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=PERTURBATION_SPAWN_KEY))
    return [random_profile(rng) for _ in range(n)]


@dataclass(frozen=True)
class GridRun:
    """One run of a one-factor-at-a-time grid: what is varied, its value, the repetition, the scenario."""

    test: str
    parameter: str
    value: float
    repetition: int
    scenario: Scenario


def grid_scenarios(
    system: System, *, perturbations: Sequence[PerturbationProfile], bound: float = 6.0
) -> list[GridRun]:
    """The 722 runs of the grid, in the protocol's order (model, noises, responsiveness, delay, perturbations)."""
    nominal = v2_parameters(system.name, bound)
    (active,) = system.actuated
    runs: list[GridRun] = []

    def add(test: str, parameter: str, value: float, rep: int, plant: DoublePendulumParameters, **dist: Any) -> None:
        label = f"{test}:{parameter}={value:.6g}" + (f"#{rep}" if test.endswith("noise") else "")
        scen = Scenario(plant=plant, actuation="selection", disturbances=Disturbances(**dist), label=label)
        runs.append(GridRun(test, parameter, float(value), rep, scen))

    for name in MODEL_TESTS:
        for v in model_parameter_values(name, nominal):
            add("model", name, v, 0, vary_parameter(nominal, name, v))
    for sigma in np.linspace(0.0, 0.5, N_VALUES):
        for rep in range(N_REPETITIONS):
            add("measurement_noise", "sigma", sigma, rep, nominal, measurement_noise=(0.0, 0.0, sigma, sigma))
    for sigma in np.linspace(0.0, 1.1, N_VALUES):
        noise = [0.0, 0.0]
        noise[active] = sigma  # only joints with a torque limit (spec 3.2)
        for rep in range(N_REPETITIONS):
            add("torque_noise", "sigma", sigma, rep, nominal, torque_noise=tuple(noise))
    for k in np.linspace(0.1, 2.0, N_VALUES):
        add("responsiveness", "k", k, 0, nominal, responsiveness=k)
    for d in np.linspace(0.0, 0.04, N_VALUES):
        add("delay", "delay", d, 0, nominal, delay=d, delay_mode="posvel")
    if len(perturbations) != N_PERTURBATIONS:
        raise ConfigError(f"the protocol uses {N_PERTURBATIONS} perturbation profiles, got {len(perturbations)}")
    for i, profile in enumerate(perturbations):
        add("perturbation", "profile", i, 0, nominal, perturbation=profile)
    return runs


@dataclass(frozen=True)
class RunResult:
    """One run of the grid."""

    test: str
    parameter: str
    value: float
    repetition: int
    success: bool
    free_cost: float
    failure: str | None


@dataclass(frozen=True, repr=False)
class RobustnessResult(ResultView):
    """Sub-scores and per-run results of a robustness run (``print`` shows the scores and the number of runs
    and failures; ``to_frame()`` one row per run, ``scores_frame()`` the scores)."""

    system: str
    seed: int
    scores: RobustnessScores
    runs: tuple[RunResult, ...]
    perturbations: tuple[PerturbationProfile, ...] = field(repr=False)

    def summary(self) -> dict[str, float]:
        """The six sub-scores and ``overall``."""
        return self.scores.as_dict()

    def figures(self) -> dict[str, Any]:
        """The six sub-scores and ``overall``."""
        return dict(self.summary())

    def identity(self) -> dict[str, Any]:
        return {"system": self.system, "seed": self.seed}

    def counts(self) -> str:
        return run_counts(self.runs)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict: scores, per-run results and the perturbation profiles used (to replay them)."""
        return {
            "protocol": "ai-olympics-v2",
            "system": self.system,
            "seed": self.seed,
            "scores": self.scores.as_dict(),
            "runs": [{**asdict(r), "free_cost": r.free_cost if np.isfinite(r.free_cost) else None} for r in self.runs],
            "perturbation": {
                k: [getattr(p, k).tolist() for p in self.perturbations] for k in ("mu", "sigma", "amplitude")
            },
        }

    def to_frame(self) -> pd.DataFrame:
        """One row per grid run: test, parameter, value, repetition, success, free cost, failure."""
        import pandas as pd

        return pd.DataFrame([asdict(r) for r in self.runs])

    def scores_frame(self) -> pd.DataFrame:
        """One row: the six sub-scores and the overall robustness."""
        import pandas as pd

        return pd.DataFrame([{"system": self.system, "seed": self.seed, **self.scores.as_dict()}])


def sub_scores(runs: Sequence[RunResult]) -> RobustnessScores:
    """The six sub-scores of spec 3.2 from per-run results (noise: levels with > 5/10 successes).

    A test without runs scores NaN.
    """

    def frac(test: str) -> float:
        flags = [r.success for r in runs if r.test == test]
        return sum(flags) / len(flags) if flags else float("nan")

    def levels(test: str) -> float:
        by_level: dict[float, list[bool]] = {}
        for r in runs:
            if r.test == test:
                by_level.setdefault(r.value, []).append(r.success)
        if not by_level:
            return float("nan")
        return sum(float(np.mean(v)) > 0.5 for v in by_level.values()) / len(by_level)

    return RobustnessScores(
        model=frac("model"),
        measurement_noise=levels("measurement_noise"),
        torque_noise=levels("torque_noise"),
        responsiveness=frac("responsiveness"),
        delay=frac("delay"),
        perturbation=frac("perturbation"),
    )


def run_robustness(
    controller: Any,
    system: System,
    *,
    seed: int = 0,
    perturbations: Sequence[PerturbationProfile] | None = None,
    bound: float = 6.0,
    tests: Sequence[str] = TESTS,
    progress: Callable[[str, int, int], None] | None = None,
    backend: str = "auto",
) -> RobustnessResult:
    """Run the v2 robustness grid on ``controller``, one batch per test.

    Parameters
    ----------
    controller : object
        Batch or scalar controller (see `workbench.simulator.simulate`).
    system : System
        The acrobot or the pendubot.
    seed : int
        Seed of the noise and, unless ``perturbations`` is given, of the perturbation profiles. The rollout
        of grid run ``i`` (in protocol order) draws from ``SeedSequence(seed, spawn_key=(i, stream))``.
    perturbations : sequence of 50 PerturbationProfile, optional
        Replay given profiles (e.g. the published ones) instead of drawing them.
    bound : float
        Plant torque limit on the actuated joint [Nm] (6; the published EvolSAC runs used 3, spec 1.5).
    tests : sequence of str
        Subset of `TESTS` to run (all by default; sub-scores of skipped tests are NaN).
    progress : callable, optional
        ``progress(test, steps_done, n_steps)`` during each test's batch.
    """
    system.require_protocol(AI_OLYMPICS_V2)
    check_tests(tests)
    profiles = list(perturbations) if perturbations is not None else perturbation_profiles(seed)
    runs = grid_scenarios(system, perturbations=profiles, bound=bound)
    results: list[RunResult] = []
    for test in TESTS:
        if test not in tests:
            continue
        positions = [i for i, r in enumerate(runs) if r.test == test]
        report = (lambda done, total, _t=test: progress(_t, done, total)) if progress else None
        results += evaluate_runs(controller, runs, positions, seed=seed, progress=report, backend=backend)
    return assemble(system.name, seed, results, profiles)


def check_tests(tests: Sequence[str]) -> None:
    """`ConfigError` naming the tests of ``tests`` that the protocol does not have."""
    unknown = set(tests) - set(TESTS)
    if unknown:
        raise ConfigError(f"unknown robustness test(s) {sorted(unknown)}; known: {', '.join(TESTS)}")


def assemble(system: str, seed: int, results: Sequence[RunResult], profiles: Sequence[PerturbationProfile]
             ) -> RobustnessResult:  # fmt: skip
    """The result of a grid from its runs' results (in the protocol's order)."""
    return RobustnessResult(system=system, seed=seed, scores=sub_scores(results), runs=tuple(results),
                            perturbations=tuple(profiles))  # fmt: skip


def run_from_json(data: dict[str, Any]) -> RunResult:
    """A `RunResult` from a dict of its fields (`dataclasses.asdict`, or a `RobustnessResult.to_json` entry,
    where a free cost that is not finite is None: NaN here)."""
    cost = data["free_cost"]
    return RunResult(str(data["test"]), str(data["parameter"]), float(data["value"]), int(data["repetition"]),
                     bool(data["success"]), float("nan") if cost is None else float(cost), data["failure"])  # fmt: skip


def merge(seeded: RobustnessResult, unseeded: Sequence[RunResult]) -> RobustnessResult:
    """The grid's result under ``seeded.seed`` from a result of the seeded tests (`SEEDED_TESTS`) and the runs of
    the unseeded ones (`UNSEEDED_TESTS`, from any seed: they are the same runs), in the protocol's order."""
    tests = {r.test for r in seeded.runs}
    if tests - set(SEEDED_TESTS) or {r.test for r in unseeded} - set(UNSEEDED_TESTS):
        raise ConfigError(f"merge takes the seeded tests' result and the unseeded tests' runs, got {sorted(tests)} "
                          f"and {sorted({r.test for r in unseeded})}")  # fmt: skip
    runs = sorted([*unseeded, *seeded.runs], key=lambda r: TESTS.index(r.test))  # stable: each test's own order
    return assemble(seeded.system, seeded.seed, runs, seeded.perturbations)


def simulate_runs(
    controller: Any,
    runs: Sequence[GridRun],
    positions: Sequence[int],
    *,
    seed: int,
    config: SimulationConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
    backend: str = "auto",
) -> Rollouts:
    """Simulate the grid runs at ``positions`` as one batch (any plant model; default config: the v2 grid's).

    Rollout ``i`` of the grid draws its noise from ``SeedSequence(seed, spawn_key=(i, stream))`` whatever the
    batch around it (its position is its seed key), so any split of a grid into batches gives each run the
    same noise.
    """
    return simulate(controller, [runs[i].scenario for i in positions], config=config or SimulationConfig(),
                    seed=seed, progress=progress, backend=backend, seed_keys=list(positions))  # type: ignore[arg-type]  # fmt: skip


def evaluate_runs(
    controller: Any,
    runs: Sequence[GridRun],
    positions: Sequence[int],
    *,
    seed: int,
    progress: Callable[[int, int], None] | None = None,
    backend: str = "auto",
) -> list[RunResult]:
    """Simulate the grid runs at ``positions`` as one batch and judge each (success, free cost, failure).

    Rollout ``i`` of the grid draws its noise from ``SeedSequence(seed, spawn_key=(i, stream))`` whatever the
    batch around it, so any split of the grid into batches gives each run the same noise; a batch controller
    whose rows do not depend on the batch (every built-in but the float32 networks, `workbench.check`) gives
    the same numbers bit for bit.
    """
    rollouts = simulate_runs(controller, runs, positions, seed=seed, progress=progress, backend=backend)
    ok = final_state_success(rollouts.x_final) & np.array([f is None for f in rollouts.failures])
    results = []
    for k, i in enumerate(positions):
        r = runs[i]
        cost = free_cost(rollouts.x[k], rollouts.u[k], rollouts.x_final[k])
        results.append(RunResult(r.test, r.parameter, r.value, r.repetition, bool(ok[k]), cost, rollouts.failures[k]))
    return results
