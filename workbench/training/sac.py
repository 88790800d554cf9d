"""SAC training (stable-baselines3) of the double pendulum on the batched environment, with model selection by
the true v2 performance score: the double pendulum's side of the RL loop `workbench.training.rl`.

Layout of an output directory (checkpoints and resume as `workbench.training.rl`)::

    config.json              the SACConfig (a resumed run must match it, apart from the timesteps)
    checkpoints/latest.zip   SB3 model, written every ``checkpoint_every`` transitions
    checkpoints/replay.pkl   its replay buffer
    evaluations.csv          transitions, wall time, v2 criteria and score, and `hold_diagnostic`, of each evaluation
    best/model.zip, best/actor.npz   the best-scoring checkpoint (SB3 zip and the exported actor)
    best_hold/model.zip, best_hold/actor.npz   the checkpoint that held the upright longest (`hold_diagnostic`)
    centres/tNNNNNNNNNN.npz, .zip   the actor and SB3 model of every evaluation, by transitions (one rollout's
                             score jumps between checkpoints: `workbench finetune select` scores them all on
                             the full protocols, `workbench ship --transitions` ships one)
    init_from.txt            the SB3 zip a run started from (``init_from``), if any
    learning_curve.png
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from workbench.controllers.sac import MLPActor, SACController
from workbench.errors import ConfigError, DataFormatError
from workbench.models.double_pendulum.parameters import as_double_pendulum
from workbench.models.systems import get_system
from workbench.training import rl
from workbench.training.env import DoublePendulumVecEnv, EnvConfig, Randomization, RewardConfig
from workbench.training.runlog import save_figure
from workbench.training.sb3_zips import actor_from_sb3, read_sac_zip

__all__ = ["SACConfig", "evaluate_actor", "export_actor", "kept_path", "new_model", "train_sac"]


@dataclass(frozen=True, kw_only=True)
class SACConfig:
    """A SAC training run.

    Attributes
    ----------
    env : EnvConfig
    timesteps : int
        Total environment transitions (all environments together).
    n_envs : int
        Environments stepped as one batch.
    seed : int
    learning_rate, batch_size, buffer_size, learning_starts, gamma, tau : SB3 SAC settings.
    net_arch : tuple of int
        Hidden layers of actor and critics.
    features : {"raw", "trig", "trig10"}
        Input layer of actor and critics: the spec 2.7 observation as it is, or its trigonometric features
        (`workbench.training.features.TrigFeatures`; no seam at the upright), ``trig10`` with the velocities in
        units of 10 rad/s instead of 50.
    target_entropy : float or None
        SAC's entropy target (None: SB3's ``-dim(action) = -1``). Lower means less exploration noise once the
        entropy coefficient has adapted: a lever for the fine control the stabilisation needs.
    gradient_steps : int
        Gradient steps per vector step (of ``n_envs`` transitions).
    eval_every, checkpoint_every : int
        Transitions between evaluations (true v2 performance score) and between checkpoints.
    threads : int
        torch threads (1 when runs share the machine's cores).
    """

    env: EnvConfig
    timesteps: int = 5_000_000
    n_envs: int = 32
    seed: int = 0
    learning_rate: float = 1e-3
    batch_size: int = 256
    buffer_size: int = 1_000_000
    learning_starts: int = 10_000
    gamma: float = 0.99
    tau: float = 0.005
    net_arch: tuple[int, ...] = (256, 256)
    features: str = "raw"
    target_entropy: float | None = None
    gradient_steps: int = 1
    eval_every: int = 200_000
    checkpoint_every: int = 200_000
    threads: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        rl.check_settings(self)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> SACConfig:
        env = dict(data["env"])
        env["reward"] = RewardConfig(**env["reward"])
        env["top_noise"] = tuple(env["top_noise"])
        env["randomize"] = Randomization(**env.get("randomize", {}))  # runs from before it: none
        return cls(**{**data, "env": EnvConfig(**env), "net_arch": tuple(data["net_arch"])})


def _loop_config(config: SACConfig) -> rl.LoopConfig:
    """The RL loop's view of a double-pendulum SAC run."""

    def make_env(n_envs: int, seed: int) -> DoublePendulumVecEnv:
        return DoublePendulumVecEnv(config.env, n_envs, seed=seed)

    return rl.LoopConfig.of(config, system=get_system(config.env.system), make_env=make_env)


def new_model(config: SACConfig, env: Any, *, fused_adam: bool = True) -> Any:
    """A new SB3 SAC model of ``config`` on ``env`` (`workbench.training.rl.new_model`; ``fused_adam=False`` only
    for `benchmarks/sac_training_speed.py`)."""
    return rl.new_model(_loop_config(config), env, fused_adam=fused_adam)


def kept_path(out: str | os.PathLike[str], transitions: int) -> Path:
    """Where a SAC run keeps the actor evaluated after ``transitions`` (its SB3 zip: the same name, ``.zip``)."""
    return Path(out) / "centres" / f"t{transitions:010d}.npz"


def export_actor(model: Any, config: SACConfig, **provenance: Any) -> MLPActor:
    """The deterministic actor of an SB3 SAC model as an `MLPActor`, with the run's settings as metadata."""
    meta = {"system": config.env.system, "torque": config.env.torque, "max_velocity": config.env.max_velocity,
            "seed": config.seed, **provenance}  # fmt: skip
    return actor_from_sb3(model, meta)


def evaluate_actor(actor: MLPActor, system: str) -> dict[str, float]:
    """v2 performance criteria and score of an actor (dt 0.002 s, 10 s, the leaderboard's model)."""
    from workbench.suites.v2.performance import run_performance

    return run_performance(SACController(actor, system), get_system(system)).criteria.as_dict()


#: Standard deviations of the near-upright starts of `hold_diagnostic` [rad, rad, rad/s, rad/s].
HOLD_NOISE = (0.05, 0.05, 0.125, 0.125)


def hold_diagnostic(actor: MLPActor, system: str, *, n: int = 16, seed: int = 0, t_final: float = 4.0) -> dict:
    """How long an actor keeps the end effector above the reward's line from ``n`` seeded near-upright starts.

    The stabilisation is what SAC learns last; the v2 score (from the hanging state) shows nothing of it until
    the policy also swings up. Each start is ``[pi, 0, 0, 0]`` plus Gaussian offsets of std `HOLD_NOISE` (drawn
    from ``seed``), simulated for ``t_final`` s at dt 0.002 (RK4) on the leaderboard's model with the actor's
    torque limit.

    Returns
    -------
    dict
        ``hold_time``: mean time [s] until the end effector is first below the line (``t_final`` if never);
        ``hold_fraction``: the fraction of starts that never drop below it.
    """
    from workbench.scores import end_effector_height
    from workbench.simulator import SimulationConfig, simulate
    from workbench.suites.v2.performance import performance_scenario

    controller = SACController(actor, system)
    scenario = performance_scenario(get_system(system), controller.torque)
    line = RewardConfig().threshold(system)
    starts = np.array([np.pi, 0.0, 0.0, 0.0]) + np.random.default_rng(seed).normal(0.0, HOLD_NOISE, size=(n, 4))
    params = as_double_pendulum(scenario.plant)
    run = simulate(controller, [scenario] * n, config=SimulationConfig(t_final=t_final), x0=starts)
    times = []
    for x in run.x:
        height = end_effector_height(x, params.l1, params.l2)
        below = np.flatnonzero(~(height >= line))  # a failed rollout (NaN from its failure on) has fallen
        times.append(run.t[below[0]] if below.size else t_final)
    held = np.asarray(times) >= t_final
    return {"hold_time": float(np.mean(times)), "hold_fraction": float(np.mean(held))}


_EVAL_FIELDS = ["transitions", "wall_time_s", "success", "swingup_time", "energy", "torque_cost",
                "torque_smoothness", "velocity_cost", "score", "mean_episode_return", "hold_time",
                "hold_fraction"]  # fmt: skip


def _copy_kept(kept: Path, dest: Path) -> None:
    """Copy an evaluation's kept actor and SB3 zip (see `kept_path`) to ``dest/actor.npz``, ``dest/model.zip``."""
    shutil.copyfile(kept.with_suffix(".zip"), dest / "model.zip")
    shutil.copyfile(kept, dest / "actor.npz")


def _plot_curve(rows: Sequence[Mapping[str, float]], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        return
    x = [r["transitions"] / 1e6 for r in rows]
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ax[0].plot(x, [r["score"] for r in rows], "o-")
    ax[0].set_ylabel("v2 performance score")
    ax[1].plot(x, [r.get("hold_time", np.nan) for r in rows], "o-", color="tab:green")
    ax[1].set_ylabel("held from near\nthe upright [s]")
    ax[1].set_ylim(0, 4.1)
    ax[2].plot(x, [r["mean_episode_return"] for r in rows], "o-", color="tab:orange")
    ax[2].set_ylabel("mean episode return")
    ax[2].set_xlabel("transitions [millions]")
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].set_title(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def _start_from(model: Any, path: Path, config: SACConfig) -> None:
    """Load another SB3 SAC zip's networks, optimiser states and entropy coefficient into ``model``.

    ``set_parameters`` alone loads the state dicts but not ``log_ent_coef`` (a saved variable), which would
    restart the entropy coefficient at 1; the input layer is compared too (``trig`` and ``trig10`` have the same
    shapes but not the same inputs).
    """
    try:
        data, params, variables = read_sac_zip(path)
        kwargs = dict(data.get("policy_kwargs", {}))
        extractor = kwargs.get("features_extractor_class")
        features = "raw" if extractor is None else kwargs.get("features_extractor_kwargs", {}).get("name", "trig")
        if features != config.features:
            raise ConfigError(f"its input layer is {features!r}, this run's {config.features!r}")
        model.set_parameters(params, exact_match=True, device="cpu")
        for optimizer in (model.actor.optimizer, model.critic.optimizer):  # loading took the saved run's flag
            for group in optimizer.param_groups:
                group["fused"] = True
        if model.log_ent_coef is not None and variables and "log_ent_coef" in variables:
            model.log_ent_coef.data.copy_(variables["log_ent_coef"].data)
    except Exception as exc:  # wrong network or not an SB3 zip: name the file
        raise DataFormatError(f"{path}: cannot start this run from it ({type(exc).__name__}: {exc})") from exc


class _DoublePendulumSide:
    """The double pendulum's side of the RL loop (`workbench.training.rl.SystemSide`): the v2 score and the hold
    diagnostic of every evaluation, the kept actors, the best ones, the curve, the start from another run."""

    fields = _EVAL_FIELDS

    def __init__(self, config: SACConfig, out: Path, *, resume: bool, init_from: Path | None) -> None:
        self.config, self.out, self.resume, self.init_from = config, out, resume, init_from
        self.best_dir = out / "best"
        self.best: float | None = None  # the best score and hold time so far (from the log at the 1st evaluation)
        self.best_hold = -1.0
        self.started, self.start_steps = time.monotonic(), 0

    def start(self, model: Any, *, new: bool) -> None:
        self.best_dir.mkdir(parents=True, exist_ok=True)
        self.started, self.start_steps = time.monotonic(), int(model.num_timesteps)
        if not new:
            return
        init_from, record = self.init_from, self.out / "init_from.txt"
        if init_from is None and self.resume and record.is_file():  # stopped before its 1st checkpoint
            init_from = Path(record.read_text().strip())
        if init_from is not None:
            _start_from(model, init_from, self.config)
            record.write_text(f"{init_from}\n")

    def evaluate(self, model: Any, transitions: int) -> dict[str, float]:
        actor = export_actor(model, self.config, transitions=transitions)
        kept = kept_path(self.out, transitions)
        kept.parent.mkdir(exist_ok=True)
        model.save(kept.with_suffix(".zip"))
        actor.save(kept)
        system = self.config.env.system
        return {**evaluate_actor(actor, system), **hold_diagnostic(actor, system)}

    def evaluated(self, row: Mapping[str, float], evaluations: Sequence[Mapping[str, float]]) -> None:
        if self.best is None:  # the run's log before this evaluation (a resumed run's, after its checkpoint)
            self.best = max((r["score"] for r in evaluations[:-1]), default=-1.0)
            self.best_hold = max((r["hold_time"] for r in evaluations[:-1] if np.isfinite(r["hold_time"])),
                                 default=-1.0)  # fmt: skip
        n = int(row["transitions"])
        rate = (n - self.start_steps) / max(time.monotonic() - self.started, 1e-9)
        print(f"[{time.strftime('%H:%M:%S')}] {n} transitions ({rate:.0f}/s): v2 score {row['score']:.4f} "
              f"(success {row['success']}, swing-up {row['swingup_time']:.3f} s), mean episode return "
              f"{row['mean_episode_return']:.1f}, held from near the upright {row['hold_time']:.2f} s "
              f"({row['hold_fraction']:.0%} the whole 4 s), best {max(self.best, row['score']):.4f}",
              flush=True)  # fmt: skip
        _plot_curve(evaluations, self.out / "learning_curve.png", f"SAC {self.config.env.system}")
        kept = kept_path(self.out, n)
        if row["score"] > self.best:
            self.best = row["score"]
            _copy_kept(kept, self.best_dir)
        # the best stabiliser so far (the latest of equals), e.g. to start a run from
        if row["hold_time"] >= self.best_hold:
            self.best_hold = row["hold_time"]
            (self.out / "best_hold").mkdir(exist_ok=True)
            _copy_kept(kept, self.out / "best_hold")

    def save(self, model: Any, transitions: int) -> None:
        """Never called: a double-pendulum run keeps the actor of every evaluation instead of ``save_at`` marks."""

    def finish(self, model: Any, evaluations: Sequence[Mapping[str, float]], *, trained: bool) -> None:
        if not (self.best_dir / "actor.npz").exists():  # no evaluation reached yet: export the final policy
            export_actor(model, self.config, transitions=int(model.num_timesteps)).save(self.best_dir / "actor.npz")
            model.save(self.best_dir / "model.zip")


def train_sac(
    config: SACConfig,
    out_dir: str | os.PathLike[str],
    *,
    resume: bool = False,
    progress_bar: bool = True,
    command: str | None = None,
    init_from: str | os.PathLike[str] | None = None,
) -> Path:
    """Train (or continue training) SAC (`workbench.training.rl.train`); returns the path of the best actor
    (``best/actor.npz``).

    Parameters
    ----------
    init_from : path, optional
        An SB3 SAC zip of the same network (e.g. another run's ``checkpoints/latest.zip``) whose actor, critics,
        optimiser states and entropy coefficient a new run starts from (a curriculum: first learn to balance
        from starts near the upright, then the whole task); its replay buffer is not taken. Only for a new run;
        recorded in ``init_from.txt`` (a run resumed before its first checkpoint starts from it again).

    Raises
    ------
    ConfigError
        ``out_dir`` holds another run (without ``resume``), a resumed run's config differs, or ``init_from``
        is given for a resumed run.
    DataFormatError
        ``init_from`` is missing, unreadable or of another network.
    """
    out = Path(out_dir)
    if init_from is not None and (resume or (out / "config.json").exists()):
        if not resume:
            raise ConfigError(
                f"{out} already holds a training run; pass --resume to continue it or choose another --out"
            )
        raise ConfigError("--init-from starts a new run; a resumed run continues from its own checkpoint")
    if init_from is not None and not Path(init_from).is_file():
        raise DataFormatError(f"{init_from}: no such SAC checkpoint")
    start = None if init_from is None else Path(init_from)
    side = _DoublePendulumSide(config, out, resume=resume, init_from=start)
    rl.train(_loop_config(config), side, out, resume=resume, progress_bar=progress_bar, command=command)
    return out / "best" / "actor.npz"
