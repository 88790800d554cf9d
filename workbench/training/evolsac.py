"""EvolSAC: SNES (EvoTorch) fine-tuning of a SAC actor directly on the trajectory-level v2 score (spec 5.2).

Every generation, the whole population (and the noiseless centre of the search distribution) is simulated as
one batched rollout on the compiled simulator; no files, no process per candidate. The fitness is the
leaderboard's own v2 performance score, with the paper's robustness trick: Gaussian noise on the actor's
pre-tanh output at every 2 ms step. ``objective="robust"`` adds the success fraction over a fixed, seeded
sample of the robustness grid's conditions.

Layout of an output directory::

    config.json            the EvolSACConfig (a resumed run must match it, apart from the generations)
    start_actor.npz        the actor fine-tuning started from
    checkpoint.npz         next search distribution (centre, sigma), generator state (0.54 MB for [256, 256])
    generations.csv        per generation: best, mean, the centre's noiseless fitness and score, ...
    best/actor.npz         the centre with the best noiseless fitness so far
    centres/gNNNNN.npz     the centre of every ``keep_every``-th generation (for `select_centres`)
    selection.csv, .png    full-protocol scores of the kept centres (written by `select_centres`)
    finetuning_curve.png
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from workbench.controllers.evolsac import ActorLayout, ActorPopulation, PopulationController
from workbench.controllers.sac import DEFAULT_TORQUE, MLPActor, load_actor
from workbench.errors import ConfigError, DataFormatError
from workbench.models.double_pendulum.parameters import as_double_pendulum
from workbench.models.systems import CARTPOLE_SUITE, V2_SUITE, get_system
from workbench.scores import final_state_success, performance_criteria
from workbench.simulator import Scenario, SimulationConfig, simulate
from workbench.suites.v2.grid import TESTS, grid_scenarios, perturbation_profiles
from workbench.suites.v2.performance import performance_scenario
from workbench.training.fitness import FitnessResult
from workbench.training.runlog import append_row, read_rows, save_figure
from workbench.trajectory import Rollouts

if TYPE_CHECKING:
    from workbench.distributed import RayBackend

__all__ = [
    "CandidateFitness", "EvolSACConfig", "FitnessResult", "PopulationFitness", "SNESSearch", "finetune_evolsac",
    "population_fitness", "robust_conditions", "sac_action_std",
]  # fmt: skip

#: Weight bytes of the candidates simulated together (about half this machine's 8 MB L3 cache).
CACHE_BYTES = 4 * 2**20

#: Noise stream of the performance rollout (beyond the 722 grid positions, which the grid runs keep).
_PERFORMANCE_KEY = 1_000_000


@dataclass(frozen=True, kw_only=True)
class EvolSACConfig:
    """An SNES fine-tuning run.

    Attributes
    ----------
    system : {"acrobot", "pendubot", "cartpole"}
        The cart-pole's fitness is minus its swing-up time (`population_fitness`; ``action_noise`` must be 0,
        its run is the protocol's deterministic one).
    generations : int
        SNES generations in all (a resumed run may raise it).
    popsize : int
        Candidates per generation.
    sigma : float
        Initial standard deviation of the search distribution (every parameter).
    objective : {"performance", "robust", "tiebreak"}
        ``performance``: the v2 performance score (the cart-pole: minus its swing-up time). ``robust``: mean of
        that score and the success fraction over ``robust_conditions`` runs sampled (seeded by ``seed``) from the
        robustness grid. ``tiebreak`` (the cart-pole only): minus the swing-up time, ties broken by the run's
        mean tip distance (`CartPoleFitness`).
    parameters : {"hidden", "all"}
        Which actor parameters move (see `workbench.controllers.evolsac.ActorLayout`).
    action_noise : float
        σ of the pre-tanh action noise during fine-tuning (the SAC policy's average std, or 0.1). Drawn afresh at
        every 2 ms step, it saturates the torque-smoothness criterion (σ = 0.02 already gives the 7.75 M pendubot
        SAC policy a smoothness of 0.097 Nm against 0.040 without noise, tanh(π 0.97) = 0.996), so the fitness
        cannot see smoothness; 0 scores the noiseless rollout, the leaderboard's own.
    robust_conditions : int
        Grid runs in the robust fitness (stratified over the six tests).
    resample_conditions : bool
        Draw the robust fitness' grid runs afresh every generation (seeded by ``seed`` and the generation; all
        candidates of a generation share them) instead of one fixed sample: a fixed dozen can be overfitted
        (on the acrobot, 12 fixed conditions rose to 11/12 while the full grid stayed at 0.50-0.55).
    center_learning_rate, stdev_learning_rate : float or None
        SNES step sizes (None: EvoTorch's defaults, 1 and ``0.2 (3 + ln n) / sqrt(n)``).
    seed : int
        Seed of SNES, of the action noise and of the condition sample.
    plant_torque : float
        Plant torque limit on the actuated joint [Nm]: 3, the leaderboard's for the learned entries (their
        action scale). Runs made before this default ran under 6 Nm, which differs only where torque noise or a
        perturbation pushes the applied torque past 3 Nm.
    plant : str or None
        The cart-pole's parameter set of the fitness runs (`workbench.training.cartpole_env.cartpole_plant`;
        None: the nominal plant); the double pendulum's must be None.
    """

    system: str
    generations: int = 100
    popsize: int = 40
    sigma: float = 0.0075
    objective: Literal["performance", "robust", "tiebreak"] = "performance"
    parameters: Literal["hidden", "all"] = "hidden"
    action_noise: float = 0.1
    robust_conditions: int = 12
    resample_conditions: bool = False
    center_learning_rate: float | None = None
    stdev_learning_rate: float | None = None
    seed: int = 0
    plant_torque: float = DEFAULT_TORQUE
    plant: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "system", _fine_tunable(self.system))
        if self.objective not in ("performance", "robust", "tiebreak"):
            raise ConfigError(f"objective must be 'performance', 'robust' or 'tiebreak', got {self.objective!r}")
        cartpole = get_system(self.system).suite == CARTPOLE_SUITE
        if self.plant is not None and not cartpole:
            raise ConfigError(f"plant is the cart-pole's parameter set; the {self.system} takes plant_torque")
        if self.objective not in _OBJECTIVES[get_system(self.system).suite]:
            raise ConfigError("objective 'tiebreak' is the cart-pole's (swing-up time, ties broken by distance)")
        if self.parameters not in ("hidden", "all"):
            raise ConfigError(f"parameters must be 'hidden' or 'all', got {self.parameters!r}")
        for name in ("generations", "popsize", "robust_conditions"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.popsize < 2:
            raise ConfigError("SNES needs popsize >= 2")
        if not (self.sigma > 0 and np.isfinite(self.sigma)):
            raise ConfigError(f"sigma must be > 0, got {self.sigma!r}")
        if not (self.action_noise >= 0 and np.isfinite(self.action_noise)):
            raise ConfigError(f"action_noise must be >= 0, got {self.action_noise!r}")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> EvolSACConfig:
        return cls(**data)


#: The SNES objectives on each suite's performance protocol (`workbench.models.systems.System.suite`).
_OBJECTIVES = {V2_SUITE: ("performance", "robust"), CARTPOLE_SUITE: ("performance", "robust", "tiebreak")}


def _fine_tunable(system: str) -> str:
    """``system`` if SNES can fine-tune on it (its suite has a fitness: the double pendulum's, the cart-pole's)."""
    target = get_system(system)
    if target.suite not in _OBJECTIVES:
        raise ConfigError(f"SNES has no fitness on the {target.name}'s protocols")
    return target.name


def population_fitness(layout: ActorLayout, config: EvolSACConfig, *, threads: int = 1) -> Any:
    """The batched fitness of the system's protocol: `PopulationFitness` (the v2 performance score, double
    pendulum) or `workbench.training.cartpole_fitness.CartPoleFitness` (minus the cart-pole swing-up time)."""
    if get_system(config.system).suite == CARTPOLE_SUITE:
        from workbench.training.cartpole_fitness import CartPoleFitness

        return CartPoleFitness(layout, tie_break=config.objective == "tiebreak", plant=config.plant)
    return PopulationFitness(layout, config, threads=threads)


def robust_conditions(
    system: str,
    n: int,
    seed: int,
    plant_torque: float = DEFAULT_TORQUE,
    *,
    generation: int | None = None,
    runs: Any = None,
) -> list[tuple[int, Scenario]]:
    """A sample of ``n`` robustness-grid runs: ``(grid position, scenario)``, stratified over the tests.

    Tests take turns (model, noises, responsiveness, delay, perturbation, model, ...); within a test the run is
    drawn without replacement by ``default_rng(seed)`` (and ``generation``, for a fresh sample per generation).
    Perturbation profiles are those of ``seed``. ``runs``: the grid (`grid_scenarios`), if already built.
    """
    if runs is None:
        runs = grid_scenarios(get_system(system), perturbations=perturbation_profiles(seed), bound=plant_torque)
    key = (7,) if generation is None else (7, int(generation))
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))
    pools = {t: list(rng.permutation([i for i, r in enumerate(runs) if r.test == t])) for t in TESTS}
    picked: list[int] = []
    while len(picked) < n and any(pools.values()):
        for t in TESTS:
            if pools[t] and len(picked) < n:
                picked.append(int(pools[t].pop()))
    return [(i, runs[i].scenario) for i in picked]


class PopulationFitness:
    """The fitness of a whole population as one batched simulation.

    Parameters
    ----------
    layout : ActorLayout
        Maps flat parameter vectors to actors.
    config : EvolSACConfig
    threads : int
        Batches of candidates simulated at once in threads (the matrix products release the GIL); results do
        not depend on it.
    """

    def __init__(self, layout: ActorLayout, config: EvolSACConfig, *, threads: int = 1) -> None:
        if threads < 1:
            raise ConfigError(f"threads must be >= 1, got {threads}")
        self.layout, self.config, self.threads = layout, config, int(threads)
        target = get_system(config.system)
        self.perf_scenario = performance_scenario(target, config.plant_torque)
        self._grid = None
        if config.objective == "robust":
            self._grid = grid_scenarios(target, perturbations=perturbation_profiles(config.seed),
                                        bound=config.plant_torque)  # fmt: skip
        self.keys, self.scenarios = self._draw(None)  # the fixed sample (with resampling: its size)
        meta = layout.base.metadata
        self.torque = float(meta.get("torque", 3.0))
        self.max_velocity = float(meta.get("max_velocity", 50.0))
        self.sim_config = SimulationConfig()

    def conditions(self, generation: int) -> tuple[list[int], list[Scenario]]:
        """Noise keys and scenarios of one candidate's rollouts in ``generation``: the performance protocol
        first, then the robust objective's grid runs (the fixed sample, or the one drawn for ``generation``
        with `EvolSACConfig.resample_conditions`)."""
        if self.config.resample_conditions:
            return self._draw(generation)
        return self.keys, self.scenarios

    def _draw(self, generation: int | None) -> tuple[list[int], list[Scenario]]:
        cfg = self.config
        conditions: list[tuple[int, Scenario]] = [(_PERFORMANCE_KEY, self.perf_scenario)]
        if cfg.objective == "robust":
            conditions += robust_conditions(cfg.system, cfg.robust_conditions, cfg.seed, cfg.plant_torque,
                                            generation=generation, runs=self._grid)  # fmt: skip
        return [k for k, _ in conditions], [s for _, s in conditions]

    def simulate(
        self,
        flat: np.ndarray,
        *,
        generation: int,
        action_noise: float | Sequence[float] | None = None,
        progress: Callable[[int, int], None] | None = None,
    ) -> Rollouts:
        """The rollouts of candidates ``flat`` (P, layout.size) in generation ``generation``: P K rows, row
        ``c K + k`` is candidate ``c`` under condition ``k`` (0: the performance protocol).

        Generation ``g`` draws its action noise from ``SeedSequence(seed(seed, g), spawn_key=(condition,))``, the
        same for every candidate; the grid conditions keep the noise streams of their grid positions. A
        candidate therefore gets the same rollouts alone as in any population of the same generation.
        ``action_noise`` (one σ, or one per candidate) defaults to the config's.
        """
        flat = np.atleast_2d(np.asarray(flat, dtype=np.float32))
        p = flat.shape[0]
        chunk = max(1, min(self.candidates_per_batch // self.threads, -(-p // self.threads)))
        starts = list(range(0, p, chunk))
        conditions = self.conditions(generation)  # drawn once for all chunks
        if self.threads == 1 or len(starts) == 1:
            parts = [self._simulate_chunk(flat[i : i + chunk], generation, conditions, action_noise, i, progress)
                     for i in starts]  # fmt: skip
        else:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(max_workers=self.threads) as pool:
                parts = list(pool.map(lambda i: self._simulate_chunk(flat[i : i + chunk], generation, conditions,
                                                                     action_noise, i, None), starts))  # fmt: skip
        if len(parts) == 1:
            return parts[0]
        return Rollouts(
            t=parts[0].t, x=np.concatenate([r.x for r in parts]), u=np.concatenate([r.u for r in parts]),
            x_final=np.concatenate([r.x_final for r in parts]), t_final=parts[0].t_final,
            failures=tuple(f for r in parts for f in r.failures), metadata=tuple(m for r in parts for m in r.metadata),
        )  # fmt: skip

    @property
    def candidates_per_batch(self) -> int:
        """Candidates simulated together by one thread: as many as keep their weights within `CACHE_BYTES`.

        A batch step multiplies every candidate's matrices once; beyond the cache, memory traffic dominates
        (41 candidates of [256, 256] take 2x longer as one batch than as three).
        """
        return max(1, CACHE_BYTES // (4 * self.layout.base.n_parameters))

    def _simulate_chunk(
        self,
        flat: np.ndarray,
        generation: int,
        conditions: tuple[list[int], list[Scenario]],
        action_noise: float | Sequence[float] | None,
        first: int,
        progress: Callable[[int, int], None] | None,
    ) -> Rollouts:
        p = flat.shape[0]
        keys, scenarios = conditions
        population = ActorPopulation(self.layout, flat, rows_per_candidate=len(scenarios))
        noise = self.config.action_noise if action_noise is None else action_noise
        sigma: float | Sequence[float] = (
            noise if np.ndim(noise) == 0 else list(np.asarray(noise, dtype=float)[first : first + p])
        )
        n_steps = len(np.arange(0.0, self.sim_config.t_final, self.sim_config.dt))
        controller = PopulationController(
            population, self.config.system, action_noise=sigma, noise_seed=self._noise_seed(generation),
            noise_keys=keys, n_steps=n_steps + 8, dt=self.sim_config.dt, torque=self.torque,
            max_velocity=self.max_velocity,
        )  # fmt: skip
        return simulate(
            controller, scenarios * p, config=self.sim_config, seed=self.config.seed,
            seed_keys=keys * p, progress=progress,
        )  # fmt: skip

    def evaluate(
        self,
        flat: np.ndarray,
        *,
        generation: int,
        action_noise: float | Sequence[float] | None = None,
        progress: Callable[[int, int], None] | None = None,
    ) -> FitnessResult:
        """Fitness of the candidates ``flat`` (P, layout.size) in generation ``generation`` (see `simulate`)."""
        flat = np.atleast_2d(np.asarray(flat, dtype=np.float32))
        p, k = flat.shape[0], len(self.scenarios)  # the same number of conditions in every generation
        rollouts = self.simulate(flat, generation=generation, action_noise=action_noise, progress=progress)
        plant = as_double_pendulum(self.perf_scenario.plant)
        l1, l2 = plant.l1, plant.l2
        perf = np.zeros(p)
        for c in range(p):
            score = performance_criteria(rollouts[c * k], l1=l1, l2=l2).score
            perf[c] = score if np.isfinite(score) else 0.0
        if k == 1:
            return FitnessResult(perf.copy(), perf, np.full(p, np.nan))
        ok = final_state_success(rollouts.x_final) & np.array([f is None for f in rollouts.failures])
        frac = ok.reshape(p, k)[:, 1:].mean(axis=1)
        return FitnessResult(0.5 * (perf + frac), perf, frac)

    def _noise_seed(self, generation: int) -> int:
        return int(np.random.SeedSequence([self.config.seed, generation]).generate_state(1)[0])


class CandidateFitness:
    """The fitness of candidates alone, for a process of its own (a Ray actor of `SNESSearch`'s ``remote``).

    It pickles as the start actor and the config; the batched `PopulationFitness` is built on first use, in the
    process that evaluates. ``fitness(candidates (p, D), generation) -> (p,)`` gives what the local run's
    `PopulationFitness.evaluate` gives those candidates (under the config's action noise): a candidate's rollouts
    do not depend on its population (up to float32 rounding across batch shapes on another BLAS, see
    `workbench.check`).
    """

    def __init__(self, base: MLPActor, config: EvolSACConfig) -> None:
        self.base, self.config = base, config
        self._fitness: Any = None

    def __getstate__(self) -> dict[str, Any]:
        return {"base": self.base, "config": self.config}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["base"], state["config"])  # type: ignore[misc]

    def __call__(self, candidates: np.ndarray, generation: int) -> np.ndarray:
        if self._fitness is None:
            self._fitness = population_fitness(ActorLayout(self.base, self.config.parameters), self.config)
        return self._fitness.evaluate(candidates, generation=generation).fitness


_LOG_FIELDS = ["generation", "wall_time_s", "best", "mean", "centre_fitness", "centre_performance",
               "centre_success_fraction", "sigma_mean"]  # fmt: skip


def _plot_curve(rows: list[dict[str, float]], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = [r["generation"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 3.5), constrained_layout=True)
    ax.plot(g, [r["mean"] for r in rows], label="population mean (noisy)", color="0.6")
    ax.plot(g, [r["best"] for r in rows], label="population best (noisy)", color="tab:blue")
    ax.plot(g, [r["centre_fitness"] for r in rows], label="centre, noiseless", color="tab:red", lw=2)
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    save_figure(fig, path)


class SNESSearch:
    """EvoTorch's SNES over flat float32 vectors, with a batched fitness and an exact checkpoint.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(candidates (P, D), centre (D,), generation) -> fitness (P,)``, larger is better; it sees the
        centre the candidates were drawn around (to score it in the same batch).
    centre : ndarray (D,)
        Initial mean of the search distribution.
    stdev : float or ndarray (D,)
        Initial standard deviation.
    popsize, seed : int
    center_learning_rate, stdev_learning_rate : float, optional
        SNES step sizes (default: EvoTorch's).
    remote : callable, optional
        Instead of ``evaluate``: ``remote(candidates (p, D), generation) -> fitness (p,)``, a picklable callable
        copied into ``actors`` Ray actors, each of which evaluates one piece of every population (EvoTorch's own
        parallel evaluation; needs a Ray session, see `workbench.distributed.ray_session`). It does not see the
        centre: score it in this process. A candidate's fitness must not depend on the rest of its population.
    actors : int
        Ray actors for ``remote`` (0: evaluate here).

    Notes
    -----
    Each `step` samples and evaluates a population, then at once moves the distribution along that
    population's natural gradient (the update EvoTorch's SNES would make at the start of the next step: the same
    operations in the same order, so a run gives the same numbers as EvoTorch's own loop). The state between
    two steps is therefore only the next distribution and the sampling generator: `state` / `load_state`
    capture those (for the hidden layers of a [256, 256] actor, 2 x 67,072 float32 and 5 kB of generator,
    0.54 MB, where a population of 40 would add 10.7 MB), and a resumed search continues bit for bit as if it
    had not stopped.
    """

    #: Version of the arrays of `state`; 1 (no ``format`` key) held the last population instead of its update.
    STATE_FORMAT = 2

    def __init__(
        self,
        evaluate: Callable[[np.ndarray, np.ndarray, int], np.ndarray] | None,
        centre: np.ndarray,
        stdev: float | np.ndarray,
        *,
        popsize: int,
        seed: int,
        center_learning_rate: float | None = None,
        stdev_learning_rate: float | None = None,
        remote: Callable[[np.ndarray, int], np.ndarray] | None = None,
        actors: int = 0,
    ) -> None:
        import logging

        import torch
        from evotorch import SolutionBatch
        from evotorch.algorithms import SNES

        logging.getLogger("evotorch").setLevel(logging.WARNING)
        if actors < 0 or (actors > 0) != (remote is not None) or (evaluate is None) == (remote is None):
            raise ConfigError("SNESSearch takes `evaluate` (in this process) or `remote` with actors >= 1 (on Ray)")
        centre = np.asarray(centre, dtype=np.float32)
        self.generation = 0
        from workbench.training.snes_problems import LocalProblem, RemoteProblem

        self._torch, self._batch_type = torch, SolutionBatch
        problem_kwargs: dict[str, Any] = {"solution_length": centre.size, "dtype": torch.float32, "device": "cpu"}
        if remote is None:
            assert evaluate is not None
            self.problem = LocalProblem("max", evaluate=evaluate, search=self, seed=seed, **problem_kwargs)
        else:
            self.problem = RemoteProblem("max", fitness=remote, seed=seed, num_actors=int(actors), **problem_kwargs)
        kwargs = {k: v for k, v in (("center_learning_rate", center_learning_rate),
                                    ("stdev_learning_rate", stdev_learning_rate)) if v is not None}  # fmt: skip
        stdev_arr = np.broadcast_to(np.asarray(stdev, dtype=np.float32), centre.shape).copy()
        self._searcher = SNES(self.problem, popsize=popsize, center_init=torch.as_tensor(centre),
                              stdev_init=torch.as_tensor(stdev_arr), **kwargs)  # fmt: skip
        self.popsize, self.remote = popsize, remote is not None
        self._drawn_from = self._searcher._distribution

    def step(self) -> np.ndarray:
        """One generation (sample, evaluate, update the distribution); returns its fitness (P,)."""
        self._drawn_from = self._searcher._distribution
        if self.remote:
            self.problem.generation = self.generation  # sent to the actors before they evaluate
        self._searcher.step()  # with _first_iter set: sample and evaluate only
        evals = self._searcher.population.evals.detach().cpu().numpy()[:, 0].astype(np.float64)
        self._update_from_population()
        self.generation += 1
        return evals

    def _update_from_population(self) -> None:
        """Follow the last population's gradient now (as EvoTorch's next step would); that step then only samples."""
        searcher = self._searcher
        population = searcher.population
        index = searcher._obj_index
        gradients = searcher._distribution.compute_gradients(
            population.access_values(keep_evals=True), population.access_evals()[:, index],
            objective_sense=self.problem.senses[index], ranking_method=searcher._ranking_method,
        )  # fmt: skip
        searcher._update_distribution(gradients)
        searcher._first_iter = True

    def population_values(self) -> np.ndarray:
        """The last population (P, D), in the order of the fitness `step` returned."""
        return self._searcher.population.access_values(keep_evals=True).detach().cpu().numpy().copy()

    @property
    def centre(self) -> np.ndarray:
        """Mean (D,) of the distribution the last population was drawn from (before any step: the next one)."""
        return self._drawn_from.mu.detach().cpu().numpy().copy()

    @property
    def stdev(self) -> np.ndarray:
        """Standard deviation (D,) of the distribution the last population was drawn from."""
        return self._drawn_from.sigma.detach().cpu().numpy().copy()

    def state(self) -> dict[str, np.ndarray]:
        """Arrays that `load_state` restores: the next distribution, the generation and the generator."""
        dist = self._searcher._distribution
        return {
            "format": np.array(self.STATE_FORMAT), "next_mu": dist.mu.detach().cpu().numpy().copy(),
            "next_sigma": dist.sigma.detach().cpu().numpy().copy(), "generation": np.array(self.generation),
            "generator": self.problem.generator.get_state().numpy().copy(),
        }  # fmt: skip

    def load_state(self, state: Mapping[str, np.ndarray]) -> None:
        """Continue from `state` (made by a search with the same settings).

        A format-1 state (written before the checkpoint dropped the population: ``mu``, ``sigma``, ``values``,
        ``evals``) is taken too: its population's update is made here, as the next step would have made it.

        Raises
        ------
        KeyError
            ``state`` lacks an array of its format.
        ValueError
            ``state`` is of an unknown format or of another problem size.
        """
        torch = self._torch
        version = int(state["format"]) if "format" in state else 1
        if version not in (1, self.STATE_FORMAT):
            raise ValueError(f"checkpoint format {version}; this version reads 1 and {self.STATE_FORMAT}")
        mu, sigma = (state["next_mu"], state["next_sigma"]) if version == 2 else (state["mu"], state["sigma"])
        size = self.problem.solution_length
        if np.shape(mu) != (size,) or np.shape(sigma) != (size,):
            raise ValueError(f"the checkpoint's distribution has shape {np.shape(mu)}, this search's ({size},)")
        dist = self._searcher._distribution
        self._searcher._distribution = dist.modified_copy(
            mu=torch.as_tensor(mu, dtype=torch.float32), sigma=torch.as_tensor(sigma, dtype=torch.float32)
        )
        self._drawn_from = self._searcher._distribution
        self.generation = int(state["generation"])
        self.problem.generator.set_state(torch.as_tensor(state["generator"], dtype=torch.uint8))
        if version == 1:
            population = self._batch_type(self.problem, popsize=len(state["values"]), empty=True)
            population.access_values()[:] = torch.as_tensor(state["values"])
            population.set_evals(torch.as_tensor(state["evals"]))
            self._searcher._population = population
            self._update_from_population()
        else:
            self._searcher._first_iter = True


def finetune_evolsac(
    config: EvolSACConfig,
    start: MLPActor | str | os.PathLike[str] | None,
    out_dir: str | os.PathLike[str],
    *,
    resume: bool = False,
    progress_bar: bool = True,
    log: Callable[[str], None] | None = print,
    command: str | None = None,
    threads: int = 1,
    keep_every: int = 25,
    backend: RayBackend | None = None,
) -> Path:
    """Fine-tune an actor with SNES (or continue a run); returns the path of the best actor.

    Parameters
    ----------
    config : EvolSACConfig
    start : MLPActor or path, optional
        The SAC actor to start from (``.npz`` or SB3 ``.zip``); a resumed run takes its stored start actor.
    out_dir : path
    resume : bool
        Continue the run in ``out_dir`` from its checkpoint (same config, more generations allowed).
    threads : int
        Threads simulating the population (results do not depend on it).
    keep_every : int
        Keep the centre of every ``keep_every``-th generation as ``centres/gNNNNN.npz`` (0: none). The best
        noiseless fitness is one rollout's; `select_centres` scores the kept centres on the full protocols.
    backend : RayBackend, optional
        Evaluate every population on Ray, one piece per worker of the cluster (EvoTorch's ``num_actors``, each
        actor a `CandidateFitness`); the centre is scored here meanwhile. The same populations are drawn as
        locally, and the fitness of a candidate is the same (bit for bit on OpenBLAS); a run may switch backend
        on resume. None (default): the batched population in this process.

    Raises
    ------
    ConfigError
        ``out_dir`` holds another run (without ``resume``), the resumed config differs, or no start actor.
    DataFormatError
        An unreadable policy or checkpoint (the message names the file).
    workbench.distributed.ClusterError
        The Ray cluster cannot be reached.
    """
    if keep_every < 0:
        raise ConfigError(f"keep_every must be >= 0, got {keep_every}")
    out = Path(out_dir)
    if backend is None:
        base = _open_run(config, start, out, resume=resume, command=command)
        return _run_generations(config, base, out, resume, progress_bar, log, threads, keep_every, workers=0)
    from workbench.distributed import ray_session

    with ray_session(backend):  # connected before the run directory is made: a failure leaves nothing behind
        import ray

        workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        base = _open_run(config, start, out, resume=resume, command=command)
        return _run_generations(config, base, out, resume, progress_bar, log, threads, keep_every, workers=workers)


def _open_run(config: EvolSACConfig, start: MLPActor | str | os.PathLike[str] | None, out: Path, *, resume: bool,
              command: str | None) -> MLPActor:  # fmt: skip
    """The start actor of the run in ``out``: a new run's (stored there with its config) or a resumed run's."""
    cfg_path, start_path = out / "config.json", out / "start_actor.npz"
    if cfg_path.exists():
        if not resume:
            raise ConfigError(
                f"{out} already holds a fine-tuning run; pass --resume to continue it or choose another --out"
            )
        stored = EvolSACConfig.from_json(json.loads(cfg_path.read_text()))
        if {**stored.to_json(), "generations": 0} != {**config.to_json(), "generations": 0}:
            raise ConfigError(f"{cfg_path} differs from the requested configuration; resume with the same settings")
        return load_actor(start_path)
    if resume and out.exists() and any(out.iterdir()):
        raise ConfigError(f"{out} has no config.json: nothing to resume")
    if start is None:
        raise ConfigError("fine-tuning needs a starting policy (--from)")
    if isinstance(start, MLPActor):
        base = start
    else:
        from workbench.controllers.sac import load_policy

        base = load_policy(start, config.system)
    if base.metadata.get("system", config.system) != config.system:
        raise ConfigError(f"the policy was trained for the {base.metadata['system']}, not the {config.system}")
    out.mkdir(parents=True, exist_ok=True)
    base.save(start_path)
    cfg_path.write_text(json.dumps(config.to_json(), indent=1))
    if command:  # the command that started the run, for its README
        (out / "command.txt").write_text(command + "\n")
    return base


def _make_search(config: EvolSACConfig, layout: ActorLayout, fitness: Any, workers: int
                 ) -> tuple[SNESSearch, Callable[[], tuple[FitnessResult, np.ndarray]]]:  # fmt: skip
    """The search, and a call that gives the last generation's result with its noiseless centre last, and that
    centre. Locally the centre is simulated in the population's batch; on Ray (``workers`` > 0) here, alone."""
    last: dict[str, Any] = {}

    def evaluate(candidates: np.ndarray, centre: np.ndarray, generation: int) -> np.ndarray:
        sigmas = [config.action_noise] * len(candidates) + [0.0]
        res = fitness.evaluate(np.vstack([candidates, centre[None, :]]), generation=generation, action_noise=sigmas)
        last.update(result=res, centre=centre)
        return res.fitness[:-1]

    settings: dict[str, Any] = {
        "popsize": config.popsize, "seed": config.seed, "center_learning_rate": config.center_learning_rate,
        "stdev_learning_rate": config.stdev_learning_rate,
    }  # fmt: skip
    if not workers:
        search = SNESSearch(evaluate, layout.flatten(), config.sigma, **settings)
        return search, lambda: (last["result"], last["centre"])
    remote = CandidateFitness(layout.base, config)
    search = SNESSearch(None, layout.flatten(), config.sigma, remote=remote, actors=workers, **settings)

    def centre_result() -> tuple[FitnessResult, np.ndarray]:
        centre = search.centre
        return fitness.evaluate(centre[None, :], generation=search.generation - 1, action_noise=[0.0]), centre

    return search, centre_result


def _run_generations(config: EvolSACConfig, base: MLPActor, out: Path, resume: bool, progress_bar: bool,
                     log: Callable[[str], None] | None, threads: int, keep_every: int, *, workers: int
                     ) -> Path:  # fmt: skip
    ckpt_path, log_path, best_path = out / "checkpoint.npz", out / "generations.csv", out / "best" / "actor.npz"
    layout = ActorLayout(base, config.parameters)
    fitness = population_fitness(layout, config, threads=threads)
    search, centre_result = _make_search(config, layout, fitness, workers)
    rows = read_rows(log_path)
    if resume and ckpt_path.is_file():
        try:
            with np.load(ckpt_path, allow_pickle=False) as data:
                search.load_state({k: data[k] for k in data.files})
        except (OSError, ValueError, KeyError) as exc:
            raise DataFormatError(f"{ckpt_path}: cannot read the checkpoint ({type(exc).__name__}: {exc})") from exc
        rows = [r for r in rows if r["generation"] < search.generation]
    # a deterministic fitness (the cart-pole's) scores a candidate by its own noiseless run: the best candidate is
    # kept as well as the best centre (with noisy candidates, as the double pendulum's, only centres are)
    deterministic = bool(getattr(fitness, "deterministic", False))
    best = max((max(r["centre_fitness"], r["best"]) if deterministic else r["centre_fitness"] for r in rows),
               default=-np.inf)  # fmt: skip
    wall0 = rows[-1]["wall_time_s"] if rows else 0.0
    started = time.monotonic()

    bar = None
    if progress_bar:
        from tqdm.auto import tqdm

        bar = tqdm(total=config.generations, initial=search.generation, desc=f"SNES {config.system}", unit="gen")
    while search.generation < config.generations:
        evals = search.step()
        res, centre_values = centre_result()
        g = search.generation - 1
        row = {
            "generation": g, "wall_time_s": wall0 + time.monotonic() - started, "best": float(evals.max()),
            "mean": float(evals.mean()), "centre_fitness": float(res.fitness[-1]),
            "centre_performance": float(res.performance[-1]),
            "centre_success_fraction": float(res.success_fraction[-1]),
            "sigma_mean": float(search.stdev.mean()),
        }  # fmt: skip
        improved, kept = row["centre_fitness"] > best, bool(keep_every) and g % keep_every == 0
        if improved or kept:
            centre = layout.actor(centre_values, finetuned="evolsac", objective=config.objective, generation=g)
            if improved:
                best = row["centre_fitness"]
                centre.save(best_path)
            if kept:
                centre.save(centre_path(out, g))  # save() creates centres/
        if deterministic and row["best"] > best:
            best = row["best"]
            values = search.population_values()[int(np.argmax(evals))]
            layout.actor(values, finetuned="evolsac", objective=config.objective, generation=g, candidate=True
                         ).save(best_path)  # fmt: skip
        append_row(log_path, _LOG_FIELDS, row)
        rows.append(row)
        tmp = out / ".checkpoint.tmp.npz"
        np.savez(tmp, **search.state())  # type: ignore[arg-type]
        os.replace(tmp, ckpt_path)
        if g % 10 == 9:  # a curve to look at while the run goes on
            _plot_curve(rows, out / "finetuning_curve.png", f"EvolSAC {config.system} ({config.objective})")
        if bar is not None:
            bar.update(1)
            bar.set_postfix(centre=f"{row['centre_fitness']:.4f}", best=f"{best:.4f}")
        elif log is not None and (g % 10 == 0 or search.generation == config.generations):
            log(f"generation {g}: centre {row['centre_fitness']:.4f} (score {row['centre_performance']:.4f}), "
                f"population best {row['best']:.4f} mean {row['mean']:.4f}, best centre {best:.4f}")  # fmt: skip
    if bar is not None:
        bar.close()
    if rows:
        _plot_curve(rows, out / "finetuning_curve.png", f"EvolSAC {config.system} ({config.objective})")
    if not best_path.is_file():
        layout.actor(layout.flatten(), finetuned="evolsac", generation=-1).save(best_path)
    return best_path


def centre_path(run: str | os.PathLike[str], generation: int) -> Path:
    """Where a fine-tuning run keeps the centre of ``generation``."""
    return Path(run) / "centres" / f"g{generation:05d}.npz"


def sac_action_std(path: str | os.PathLike[str], system: str) -> float:
    """Average standard deviation (pre-tanh) of an SB3 SAC policy along its own v2 performance trajectory.

    The paper's choice of the fine-tuning noise σ. Raises `DataFormatError` naming an unreadable file.
    """
    import torch

    from workbench.controllers.sac import SACController, normalize_observation
    from workbench.suites.v2.performance import run_performance
    from workbench.training.sb3_zips import actor_from_sb3, load_sac

    model = load_sac(path)
    actor = actor_from_sb3(model, {"system": system})
    traj = run_performance(SACController(actor, system), get_system(system)).trajectory
    obs = torch.from_numpy(normalize_observation(traj.x, 50.0))
    with torch.no_grad():
        _, log_std, _ = model.policy.actor.get_action_dist_params(obs)
    return float(torch.exp(log_std).mean())
