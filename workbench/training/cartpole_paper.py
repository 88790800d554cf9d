"""The EvolSAC paper's cart-pole experiment (section 4.1): RL, SNES fine-tuning, continued RL, and its table.

Per agent (an algorithm, SAC or TD3, and a seed), three stages, each checkpointed and resumable:

1. ``rl``: `workbench.training.cartpole_rl.train_rl` to episode 1000 (300k transitions), saving that policy;
2. ``snes``: SNES (`workbench.training.evolsac.finetune_evolsac` with the cart-pole fitness, minus the
   swing-up time of the deterministic run from hanging) from the episode-1000 policy: population 40, σ 0.02;
3. ``continued``: the same RL run continued from its episode-1000 checkpoint and replay buffer to episode 2000.

Agents run ``workers`` at a time in processes of their own: first stages 1 and 2 of every agent (an agent's SNES
right after its RL), then stage 3 of every agent, so an experiment cut short has its agents' fine-tuning first.
A killed run resumes where it was (``resume``): finished stages are skipped, a stage in progress continues from
its checkpoint.

Layout of an output directory::

    experiment.json         the PaperConfig
    bound.json              the limit of the score on the model (`Bound`: the limit, and T* to the upright)
    <algorithm>-s<seed>/rl/     the RL run (layout of `workbench.training.cartpole_rl`)
    <algorithm>-s<seed>/snes/   the SNES run (layout of `workbench.training.evolsac`)

`collect_results` reads what exists, `build_table` / `table_markdown` / `plot_paper_figure` make the table and
the figure, `write_report` writes them (``reports/cartpole/paper/``), `ship_policies` copies the best fine-tuned
actors and their seeds' episode-1000 actors to ``controllers/data/cartpole/``.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from workbench.controllers.sac import load_actor
from workbench.errors import ConfigError, DataFormatError
from workbench.models.systems import CARTPOLE_SWINGUP
from workbench.training.cartpole_env import CartPoleEnvConfig
from workbench.training.cartpole_rl import ALGORITHMS, EPISODE_STEPS, RLConfig, best_evaluated, policy_path, train_rl
from workbench.training.runlog import read_rows, save_figure

__all__ = [
    "PAPER_FIGURES", "STAGES", "Bound", "PaperConfig", "agent_dir", "build_table", "collect_results",
    "plot_paper_figure", "run_experiment", "ship_policies", "table_markdown", "time_optimal_bound", "write_report",
]  # fmt: skip

#: The paper's mean swing-up times [s] (EvolSAC, cart-pole, section 4.1), by row of the table.
PAPER_FIGURES = {
    "SAC": 2.085, "TD3": 2.525, "SAC+SNES": 1.135, "TD3+SNES": 1.345, "SAC continued": 1.565,
    "TD3 continued": 2.115,
}  # fmt: skip
#: The paper's asymptote of its RL curves [s].
PAPER_ASYMPTOTE = 1.12

STAGES = ("rl", "snes", "continued")


@dataclass(frozen=True, kw_only=True)
class PaperConfig:
    """The experiment's settings.

    Attributes
    ----------
    seeds : tuple of int
    algorithms : tuple of {"sac", "td3"}
    rl : RLConfig
        The RL settings of every agent (its ``algorithm``, ``seed``, ``timesteps`` and ``save_at`` are set per
        agent and stage).
    snes_episode, final_episode : int
        Episode of the policy SNES starts from (1000) and the end of the continued RL (2000).
    generations, popsize : int
        SNES generations and population (the paper's 40).
    sigma : float
        SNES initial standard deviation (the paper's 0.02).
    parameters : {"hidden", "all"}
        Actor parameters SNES moves (`workbench.controllers.evolsac.ActorLayout`).
    objective : {"performance", "tiebreak"}
        SNES fitness: minus the swing-up time (the paper's), or that with ties broken by the mean tip distance
        (`workbench.training.cartpole_fitness.CartPoleFitness`).
    rl_policy : {"last", "best"}
        The RL policy at an episode mark, which SNES starts from and the RL rows report: the policy trained to
        the mark, or the best evaluated up to it (`workbench.training.cartpole_rl.best_evaluated`, SB3's
        ``EvalCallback`` rule; the table then shows the last policy's row too).
    """

    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    algorithms: tuple[str, ...] = ("sac", "td3")
    rl: RLConfig = field(default_factory=RLConfig)
    snes_episode: int = 1000
    final_episode: int = 2000
    generations: int = 100
    popsize: int = 40
    sigma: float = 0.02
    parameters: str = "hidden"
    objective: str = "performance"
    rl_policy: str = "last"

    def __post_init__(self) -> None:
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))
        object.__setattr__(self, "algorithms", tuple(str(a) for a in self.algorithms))
        if not self.seeds or not self.algorithms:
            raise ConfigError("the experiment needs at least one seed and one algorithm")
        for algorithm in self.algorithms:
            replace(self.rl, algorithm=algorithm)  # type: ignore[arg-type]  # validates the name
        if not 0 < self.snes_episode < self.final_episode:
            raise ConfigError(f"need 0 < snes_episode < final_episode, got {self.snes_episode}, {self.final_episode}")
        if self.rl_policy not in ("last", "best"):
            raise ConfigError(f"rl_policy must be 'last' or 'best', got {self.rl_policy!r}")
        if self.objective not in ("performance", "tiebreak"):
            raise ConfigError(f"objective must be 'performance' or 'tiebreak', got {self.objective!r}")
        if self.generations < 1 or self.popsize < 2 or not self.sigma > 0:
            raise ConfigError(f"SNES needs generations >= 1, popsize >= 2, sigma > 0; got {self.generations}, "
                              f"{self.popsize}, {self.sigma}")  # fmt: skip

    def rl_config(self, algorithm: str, seed: int, episodes: int) -> RLConfig:
        """The RL run of one agent up to ``episodes`` (the same run for both RL stages, apart from timesteps)."""
        marks = (self.snes_episode * EPISODE_STEPS, self.final_episode * EPISODE_STEPS)
        return replace(self.rl, algorithm=algorithm, seed=seed, timesteps=episodes * EPISODE_STEPS, save_at=marks)  # type: ignore[arg-type]

    def rl_policy_path(self, rl_dir: Path, episode: int) -> Path:
        """The RL run's policy at ``episode`` chosen by `rl_policy` (``last`` or ``best``).

        Raises
        ------
        DataFormatError
            ``best`` of a run whose evaluations did not keep their actors.
        """
        if self.rl_policy == "last":
            return policy_path(rl_dir, episode * EPISODE_STEPS)
        return best_evaluated(rl_dir, episode * EPISODE_STEPS)[0]

    def snes_config(self, seed: int) -> Any:
        from workbench.training.evolsac import EvolSACConfig

        settings: dict[str, Any] = {"parameters": self.parameters, "objective": self.objective}
        if self.rl.env.plant is not None:  # a run on the nominal plant keeps the config it was made with
            settings["plant"] = self.rl.env.plant
        return EvolSACConfig(system="cartpole", generations=self.generations, popsize=self.popsize,
                             sigma=self.sigma, action_noise=0.0, seed=seed, **settings)  # fmt: skip

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> PaperConfig:
        rl = RLConfig.from_json(data["rl"])  # an experiment stored before rl_policy existed used the last policy
        return cls(**{**data, "rl": rl, "seeds": tuple(data["seeds"]), "algorithms": tuple(data["algorithms"])})


@dataclass(frozen=True, kw_only=True)
class Bound:
    """The limit of the swing-up time on the model: ``score`` [s], the earliest time on the 0.05 s grid from which
    the tip can stay in the ball (`workbench.controllers.cartpole_score_limit`), and ``t_star`` [s], the time-optimal
    swing-up to the upright at rest (whose own score is 1.45 s)."""

    t_star: float
    score: float


def time_optimal_bound(plant: str | None = None) -> Bound:
    """The limit of the score on the nominal plant (`workbench.suites.cartpole.protocol.score_limit_reference`, about 20
    s) and the time-optimal swing-up's ``T*`` to the upright at rest; with ``plant``, on that parameter set
    (`workbench.controllers.cartpole_score_limit.cartpole_score_limit`, its forces replayed through the simulator)."""
    if plant is None:
        from workbench.suites.cartpole.protocol import score_limit_reference

        result, limit = score_limit_reference()
        return Bound(t_star=float(limit.t_star), score=float(result.swingup_time))
    from workbench.controllers.cartpole_score_limit import cartpole_score_limit
    from workbench.controllers.trajectory import OpenLoop
    from workbench.training.cartpole_env import cartpole_plant
    from workbench.training.cartpole_fitness import protocol_runs, swingup_times

    found = cartpole_score_limit(cartpole_plant(plant))
    replayed = swingup_times(protocol_runs(OpenLoop(found.u, 0.01), 1, plant), plant=plant)
    return Bound(t_star=float(found.t_star), score=float(replayed[0]))


def agent_dir(out: str | os.PathLike[str], algorithm: str, seed: int) -> Path:
    """The directory of one agent's runs, ``<out>/<algorithm>-s<seed>``."""
    return Path(out) / f"{algorithm}-s{seed}"


def _run_stage(stage: str, algorithm: str, seed: int, config: PaperConfig, out: str) -> str:
    """One stage of one agent (in a worker process); returns a line for the log."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    started = time.monotonic()
    agent = agent_dir(out, algorithm, seed)
    rl_dir, snes_dir = agent / "rl", agent / "snes"
    if stage in ("rl", "continued"):
        episodes = config.snes_episode if stage == "rl" else config.final_episode
        rl = config.rl_config(algorithm, seed, episodes)
        train_rl(rl, rl_dir, resume=(rl_dir / "config.json").is_file(), progress_bar=False, log=_log)
    else:
        from workbench.training.evolsac import finetune_evolsac

        start = config.rl_policy_path(rl_dir, config.snes_episode)
        if not start.is_file():
            raise DataFormatError(f"{start}: the episode-{config.snes_episode} policy SNES starts from is missing")
        finetune_evolsac(config.snes_config(seed), start, snes_dir, resume=(snes_dir / "config.json").is_file(),
                         progress_bar=False, log=None, keep_every=0)  # fmt: skip
    return f"{algorithm} seed {seed}: stage {stage} done in {time.monotonic() - started:.0f} s"


def _log(line: str) -> None:
    print(line, flush=True)


def _open_experiment(config: PaperConfig, out: Path, resume: bool) -> None:
    """Check ``out`` against ``config`` and store it; a resumed experiment keeps the union of the seeds and
    algorithms of every invocation (a partial invocation, e.g. one algorithm's stages, must not hide the other
    agents from the report) and the latest ``generations``."""
    path = out / "experiment.json"
    stored_config = config
    if path.is_file():
        if not resume:
            raise ConfigError(
                f"{out} already holds an experiment; pass --resume to continue it or choose another --out"
            )
        previous = PaperConfig.from_json(json.loads(path.read_text()))
        stored = previous.to_json()
        ignored = {"seeds": 0, "algorithms": 0, "generations": 0}
        if {**stored, **ignored} != {**config.to_json(), **ignored}:
            raise ConfigError(f"{path} differs from the requested settings (beyond seeds, algorithms, generations)")
        algorithms = tuple(a for a in ALGORITHMS if a in previous.algorithms + config.algorithms)
        stored_config = replace(config, seeds=tuple(sorted({*previous.seeds, *config.seeds})), algorithms=algorithms)
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(stored_config.to_json(), indent=1))


def run_experiment(
    config: PaperConfig,
    out: str | os.PathLike[str],
    *,
    workers: int = 1,
    resume: bool = False,
    stages: Sequence[str] = STAGES,
    log: Callable[[str], None] | None = _log,
) -> None:
    """Run (or resume) the experiment's ``stages`` for every agent, ``workers`` agents at a time.

    Raises
    ------
    ConfigError
        ``out`` holds another experiment (without ``resume``), or an unknown stage.
    """
    unknown = [s for s in stages if s not in STAGES]
    if unknown or workers < 1:
        raise ConfigError(f"stages must be among {', '.join(STAGES)} and workers >= 1, got {stages}, {workers}")
    out = Path(out)
    _open_experiment(config, out, resume)
    agents = [(a, s) for s in config.seeds for a in config.algorithms]
    # an agent's SNES follows its RL at once (it needs that policy, and it is cheap); the continued RL comes last
    phases = [tuple(s for s in ("rl", "snes") if s in stages), tuple(s for s in ("continued",) if s in stages)]
    for phase in (p for p in phases if p):
        jobs = [(phase, a, s, config, str(out)) for a, s in agents]
        if workers == 1:
            for job in jobs:
                _report(lambda job=job: _run_stages(*job), job, log)  # type: ignore[misc]
            continue
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(_run_stages, *job): job for job in jobs}
            for future in as_completed(futures):
                _report(future.result, futures[future], log)


def _run_stages(stages: tuple[str, ...], algorithm: str, seed: int, config: PaperConfig, out: str) -> str:
    """Stages of one agent in order (in a worker process); returns a line for the log."""
    return "; ".join(_run_stage(stage, algorithm, seed, config, out) for stage in stages)


def _report(result: Callable[[], str], job: tuple[Any, ...], log: Callable[[str], None] | None) -> None:
    """Log a finished stage, or its failure: one agent's failure (a broken run, a worker killed) must not stop
    the other agents of an unattended experiment; its later stages then fail in turn, each logged."""
    try:
        line = result()
    except Exception as exc:  # noqa: BLE001 -- logged with the agent; the experiment goes on
        line = f"{job[1]} seed {job[2]}: stages {', '.join(job[0])} FAILED ({type(exc).__name__}: {exc})"
    if log is not None:
        log(f"[{time.strftime('%H:%M:%S')}] {line}")


# -- results ---------------------------------------------------------------------------------------------------
def _policy_time(path: Path, plant: str | None = None) -> float:
    from workbench.training.cartpole_fitness import evaluate_cartpole_actor

    return evaluate_cartpole_actor(load_actor(path), plant) if path.is_file() else float("nan")


def _rl_times(config: PaperConfig, rl_dir: Path, episode: int) -> tuple[float, float]:
    """Swing-up times [s] of the RL run's policy at ``episode``: the one ``config.rl_policy`` picks, and the one
    trained to it (one rollout when they are the same file; NaN before the run reaches the episode)."""
    last = _policy_time(policy_path(rl_dir, episode * EPISODE_STEPS), config.rl.env.plant)
    if config.rl_policy == "last" or not np.isfinite(last):
        return last, last
    return _policy_time(config.rl_policy_path(rl_dir, episode), config.rl.env.plant), last


def collect_results(out: str | os.PathLike[str], config: PaperConfig) -> dict[str, dict[str, Any]]:
    """What the experiment's runs hold, by agent ``<algorithm>-s<seed>``.

    Each entry: ``algorithm``, ``seed``; ``rl`` (swing-up time [s] of the episode-``snes_episode`` policy chosen
    by ``config.rl_policy``), ``snes`` (of the best SNES centre), ``continued`` (of the episode-``final_episode``
    policy, likewise), ``rl_last`` and ``continued_last`` (of the policies trained to those episodes), NaN when
    not there yet; ``curve`` (episodes, swing-up times of the RL evaluations) and ``snes_curve`` (generations,
    swing-up time of the best actor so far, centre or candidate: the one `finetune_evolsac` keeps).
    """
    results: dict[str, dict[str, Any]] = {}
    plant = config.rl.env.plant
    for seed in config.seeds:
        for algorithm in config.algorithms:
            agent = agent_dir(out, algorithm, seed)
            rows = read_rows(agent / "rl" / "evaluations.csv")
            gens = read_rows(agent / "snes" / "generations.csv")
            rl, rl_last = _rl_times(config, agent / "rl", config.snes_episode)
            continued, continued_last = _rl_times(config, agent / "rl", config.final_episode)
            results[agent.name] = {
                "algorithm": algorithm, "seed": seed, "episodes": (config.snes_episode, config.final_episode),
                "rl": rl, "snes": _policy_time(agent / "snes" / "best" / "actor.npz", plant) if gens else float("nan"),
                "continued": continued, "rl_last": rl_last, "continued_last": continued_last,
                "curve": ([r["episodes"] for r in rows], [r["swingup_time"] for r in rows]),
                "snes_curve": ([r["generation"] for r in gens],
                               list(np.minimum.accumulate([-max(r["centre_fitness"], r["best"]) for r in gens]))),
            }  # fmt: skip
    return results


def _stats(values: Sequence[float], horizon: float) -> dict[str, Any]:
    """Mean, population std and the count of swing-ups (times below ``horizon`` [s]) of the finite ``values``."""
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, "mean": None, "std": None, "values": [], "swung_up": 0}
    return {"n": int(v.size), "mean": float(v.mean()), "std": float(v.std()), "values": [float(x) for x in v],
            "swung_up": int(np.sum(v < horizon - 1e-9))}  # fmt: skip


def build_table(results: dict[str, dict[str, Any]], bound: Bound, *, rl_policy: str = "last",
                horizon: float = CartPoleEnvConfig.episode_time) -> dict[str, Any]:  # fmt: skip
    """The paper's table from `collect_results`: mean ± std (population std over the seeds) per row.

    Rows ``SAC``, ``TD3`` (episode-1000 policies, chosen by ``rl_policy``), ``SAC+SNES``, ``TD3+SNES``, ``SAC
    continued``, ``TD3 continued`` with the paper's figure, the count of seeds that swing up, the ratio of the
    mean to the bound's score, and per algorithm the SNES reduction in % (of the mean swing-up time, over the
    seeds that have both) and its paper figure. With ``rl_policy="best"``, rows ``SAC, last policy`` and ``SAC
    continued, last policy`` (likewise TD3) show the policies trained to the marks (no paper figure). A swing-up
    time of ``horizon`` [s] (the episode's length) is no swing-up.
    """
    rows = []
    reductions = {}
    keys = [("", "rl"), ("+SNES", "snes"), (" continued", "continued")]
    if rl_policy == "best":
        keys += [(", last policy", "rl_last"), (" continued, last policy", "continued_last")]
    for algorithm in ALGORITHMS:
        agents = [r for r in results.values() if r["algorithm"] == algorithm]
        if not agents:
            continue
        name = algorithm.upper()
        for suffix, key in keys:
            label = name + suffix
            stats = _stats([a[key] for a in agents], horizon)
            ratio = None if stats["mean"] is None else stats["mean"] / bound.score
            rows.append({"method": label, **stats, "paper": PAPER_FIGURES.get(label), "over_bound": ratio})
        pairs = [(a["rl"], a["snes"]) for a in agents if np.isfinite(a["rl"]) and np.isfinite(a["snes"])]
        if pairs:
            before, after = np.mean([p[0] for p in pairs]), np.mean([p[1] for p in pairs])
            paper = 100 * (1 - PAPER_FIGURES[f"{name}+SNES"] / PAPER_FIGURES[name])
            reductions[name] = {"percent": float(100 * (1 - after / before)), "seeds": len(pairs), "paper": paper}
    return {"rows": rows, "snes_reduction": reductions, "bound": asdict(bound), "paper_asymptote": PAPER_ASYMPTOTE,
            "rl_policy": rl_policy}  # fmt: skip


def _fmt(value: float | None, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def table_markdown(table: dict[str, Any]) -> str:
    """The table of `build_table` as markdown (a missing figure shows ``-``)."""
    bound = table["bound"]
    lines = ["| method | seeds | swung up | swing-up time [s], mean ± std | paper [s] | mean / bound score |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for row in table["rows"]:
        cell = "-" if row["mean"] is None else f"{row['mean']:.3f} ± {row['std']:.3f}"
        lines.append(f"| {row['method']} | {row['n']} | {row.get('swung_up', '-')} | {cell} | {_fmt(row['paper'])} | "
                     f"{_fmt(row['over_bound'], 2)} |")  # fmt: skip
    lines.append(f"| limit of the score (time-optimal; T* = {bound['t_star']:.3f} s to the upright) | - | - | "
                 f"{bound['score']:.3f} | asymptote {table['paper_asymptote']:.2f} | 1.00 |")  # fmt: skip
    lines.append("")
    if table.get("rl_policy") == "best":
        lines.append("RL rows: the best evaluated policy up to the episode (the shortest swing-up time of the "
                     "evaluations every 25 episodes, each the protocol's deterministic run; SNES starts from it); "
                     "the rows marked `last policy` show the policies trained to the episodes.")  # fmt: skip
        lines.append("")
    for name, red in table["snes_reduction"].items():
        lines.append(f"SNES reduction of the mean swing-up time, {name}: {red['percent']:.1f} % over {red['seeds']} "
                     f"seeds (paper {red['paper']:.1f} %)")  # fmt: skip
        lines.append("")
    return "\n".join(lines)


def _band(ax: Any, curves: list[tuple[list[float], list[float]]], label: str, color: str, *, best: bool = False
          ) -> None:  # fmt: skip
    """Mean ± std over the seeds' curves; ``best``: of the best value so far (dashed, no band)."""
    curves = [c for c in curves if c[0]]
    if not curves:
        return
    n = min(len(c[0]) for c in curves)
    x = np.asarray(curves[0][0][:n])
    y = np.asarray([c[1][:n] for c in curves])
    if best:
        ax.plot(x, np.minimum.accumulate(y, axis=1).mean(axis=0), "--", color=color,
                label=f"{label}, best evaluated so far")  # fmt: skip
        return
    mean, std = y.mean(axis=0), y.std(axis=0)
    ax.plot(x, mean, color=color, label=f"{label} ({len(curves)} seeds)")
    ax.fill_between(x, mean - std, mean + std, color=color, alpha=0.2)


def plot_paper_figure(results: dict[str, dict[str, Any]], bound: Bound, path: Path, *, rl_policy: str = "last"
                      ) -> None:  # fmt: skip
    """Swing-up time against RL episodes and against SNES generations (mean ± std over seeds), with the bound;
    with ``rl_policy="best"`` also the mean of the best evaluated policy so far."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_rl, ax_es) = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True, constrained_layout=True)
    for algorithm, color in (("sac", "tab:blue"), ("td3", "tab:orange")):
        agents = [r for r in results.values() if r["algorithm"] == algorithm]
        _band(ax_rl, [a["curve"] for a in agents], algorithm.upper(), color)
        if rl_policy == "best":
            _band(ax_rl, [a["curve"] for a in agents], algorithm.upper(), color, best=True)
        _band(ax_es, [a["snes_curve"] for a in agents], f"{algorithm.upper()}+SNES", color)
        name = algorithm.upper()
        if agents:
            ends = agents[0].get("episodes", (1000, 2000))
            ax_rl.plot(ends, [PAPER_FIGURES[name], PAPER_FIGURES[f"{name} continued"]], "x", color=color, ms=8,
                       label=f"paper, {name}")  # fmt: skip
            last = max((a["snes_curve"][0][-1] for a in agents if a["snes_curve"][0]), default=0.0)
            ax_es.plot([last], [PAPER_FIGURES[f"{name}+SNES"]], "x", color=color, ms=8, label=f"paper, {name}+SNES")
    for ax in (ax_rl, ax_es):
        ax.axhline(bound.score, color="k", ls="--", lw=1, label=f"limit of the score ({bound.score:.2f} s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    ax_rl.set_xlabel("RL episodes")
    ax_rl.set_ylabel("swing-up time [s] (3 s: never up)")
    ax_es.set_xlabel("SNES generations from the episode-1000 policy")
    ax_es.set_ylabel("best actor so far [s]")
    ax_rl.set_title("RL")
    ax_es.set_title("SNES fine-tuning")
    save_figure(fig, path, dpi=90)


def write_report(out: str | os.PathLike[str], report_dir: str | os.PathLike[str], *, bound: Bound | None = None
                 ) -> dict[str, Any]:  # fmt: skip
    """Collect the results of the experiment in ``out`` and write ``table.md``, ``table.json``, ``figure.png``.

    The bound comes from ``out/bound.json`` (solved and stored there on first use) unless given.
    """
    out, report = Path(out), Path(report_dir)
    config = PaperConfig.from_json(json.loads((out / "experiment.json").read_text()))
    if bound is None:
        bound_path = out / "bound.json"
        if not bound_path.is_file():
            bound_path.write_text(json.dumps(asdict(time_optimal_bound(config.rl.env.plant))))
        bound = Bound(**json.loads(bound_path.read_text()))
    results = collect_results(out, config)
    table = build_table(results, bound, rl_policy=config.rl_policy, horizon=config.rl.env.episode_time)
    fields = ("algorithm", "seed", "rl", "snes", "continued", "rl_last", "continued_last")
    table["agents"] = {k: {key: _finite_or_none(v[key]) for key in fields} for k, v in results.items()}
    table["experiment"] = config.to_json()
    table["protocol"] = CARTPOLE_SWINGUP
    table["provenance"] = _provenance()
    report.mkdir(parents=True, exist_ok=True)
    (report / "table.json").write_text(json.dumps(table, indent=1, allow_nan=False))
    (report / "table.md").write_text(table_markdown(table) + "\n")
    plot_paper_figure(results, bound, report / "figure.png", rl_policy=config.rl_policy)
    return table


def _provenance() -> dict[str, Any]:
    from workbench.provenance import provenance

    return provenance()


def _finite_or_none(value: Any) -> Any:
    """NaN (a stage not run yet) as None, for strict JSON."""
    return None if isinstance(value, float) and not np.isfinite(value) else value


def ship_policies(out: str | os.PathLike[str], dest: str | os.PathLike[str]) -> dict[str, str]:
    """Copy the best SAC+SNES and TD3+SNES actors (shortest swing-up time, then lowest seed) and the
    episode-1000 actors of the same seeds to ``dest`` (``sac.npz``, ``td3.npz``, ``sac-snes.npz``,
    ``td3-snes.npz``), with their provenance in the metadata; returns the chosen agent by file."""
    out, dest = Path(out), Path(dest)
    config = PaperConfig.from_json(json.loads((out / "experiment.json").read_text()))
    results = collect_results(out, config)
    chosen: dict[str, str] = {}
    for algorithm in config.algorithms:
        agents = [(r["snes"], r["seed"], k) for k, r in results.items()
                  if r["algorithm"] == algorithm and np.isfinite(r["snes"])]  # fmt: skip
        if not agents:
            continue
        time_snes, seed, name = min(agents)
        agent = agent_dir(out, algorithm, seed)
        sources = {f"{algorithm}.npz": (config.rl_policy_path(agent / "rl", config.snes_episode), results[name]["rl"]),
                   f"{algorithm}-snes.npz": (agent / "snes" / "best" / "actor.npz", time_snes)}  # fmt: skip
        for file, (source, swingup) in sources.items():
            actor = load_actor(source)
            meta = {**actor.metadata, "experiment": str(out), "agent": name, "source": str(source),
                    "swingup_time": swingup, "command": "workbench train cartpole-paper",
                    "git_commit": _provenance()["git_commit"]}  # fmt: skip
            replace_meta = type(actor)(actor.weights, actor.biases, meta)
            replace_meta.save(dest / file)
            chosen[file] = name
    return chosen
