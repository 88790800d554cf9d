"""SAC training (stable-baselines3) on the batched environment, with checkpoints, resume and model selection
by the true v2 performance score.

Layout of an output directory::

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

import json
import os
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from workbench.controllers.sac import FEATURES, MLPActor, SACController
from workbench.errors import ConfigError, DataFormatError
from workbench.models.double_pendulum.parameters import as_double_pendulum
from workbench.models.systems import get_system
from workbench.training.env import DoublePendulumVecEnv, EnvConfig, Randomization, RewardConfig
from workbench.training.runlog import append_row, read_rows, rewrite_log, save_figure, upgrade_log
from workbench.training.sb3_zips import actor_from_sb3, load_sac, read_sac_zip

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
        for name in ("timesteps", "n_envs", "batch_size", "buffer_size", "gradient_steps", "eval_every",
                     "checkpoint_every", "threads"):  # fmt: skip
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        if self.features not in FEATURES:
            raise ConfigError(f"features must be one of {', '.join(FEATURES)}, got {self.features!r}")
        if not 0.0 < self.gamma <= 1.0:
            raise ConfigError(f"gamma must be in (0, 1], got {self.gamma!r}")
        if self.target_entropy is not None and not np.isfinite(self.target_entropy):
            raise ConfigError(f"target_entropy must be a finite number or None, got {self.target_entropy!r}")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> SACConfig:
        env = dict(data["env"])
        env["reward"] = RewardConfig(**env["reward"])
        env["top_noise"] = tuple(env["top_noise"])
        env["randomize"] = Randomization(**env.get("randomize", {}))  # runs from before it: none
        return cls(**{**data, "env": EnvConfig(**env), "net_arch": tuple(data["net_arch"])})


def _policy_kwargs(config: SACConfig) -> dict[str, Any]:
    kwargs: dict[str, Any] = {"net_arch": list(config.net_arch)}
    if config.features != "raw":
        from workbench.training.features import TrigFeatures

        kwargs["features_extractor_class"] = TrigFeatures
        kwargs["features_extractor_kwargs"] = {"name": config.features}
    return kwargs


def new_model(config: SACConfig, env: Any, *, fused_adam: bool = True) -> Any:
    """A new SB3 SAC model of ``config`` on ``env``.

    Actor and critic use the fused CPU Adam (the same update in one kernel per parameter list): 1.14x the
    transitions per second of a [64, 64] run (`benchmarks/sac_training_speed.py`, which alone passes
    ``fused_adam=False``).
    """
    from stable_baselines3 import SAC

    policy_kwargs = {**_policy_kwargs(config), "optimizer_kwargs": {"fused": fused_adam}}
    return SAC(
        "MlpPolicy", env, learning_rate=config.learning_rate, buffer_size=config.buffer_size,
        learning_starts=config.learning_starts, batch_size=config.batch_size, tau=config.tau,
        gamma=config.gamma, train_freq=1, gradient_steps=config.gradient_steps, seed=config.seed,
        target_entropy="auto" if config.target_entropy is None else float(config.target_entropy),
        policy_kwargs=policy_kwargs, device="cpu", verbose=0,
    )  # fmt: skip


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


def _forget_after(out: Path, transitions: int, evaluations: list[dict[str, float]]) -> list[dict[str, float]]:
    """A run resumed from a checkpoint evaluates the transitions after it again (SAC does not replay bit for
    bit): drop the log and selection rows of the lost evaluations (their kept actors get overwritten)."""
    from workbench.training.selection import selection_fields

    selection = out / "selection.csv"
    if selection.is_file():
        rows = read_rows(selection)  # SAC selections are all of the current format
        rewrite_log(selection, selection_fields("transitions"), [r for r in rows if r["transitions"] <= transitions])
    return rewrite_log(
        out / "evaluations.csv", _EVAL_FIELDS, [r for r in evaluations if r["transitions"] <= transitions]
    )


def _plot_curve(rows: list[dict[str, float]], path: Path, title: str) -> None:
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


def train_sac(
    config: SACConfig,
    out_dir: str | os.PathLike[str],
    *,
    resume: bool = False,
    progress_bar: bool = True,
    command: str | None = None,
    init_from: str | os.PathLike[str] | None = None,
) -> Path:
    """Train (or continue training) SAC; returns the path of the best actor (``best/actor.npz``).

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
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    out = Path(out_dir)
    ckpt_dir, best_dir = out / "checkpoints", out / "best"
    latest, replay = ckpt_dir / "latest.zip", ckpt_dir / "replay.pkl"
    cfg_path, eval_path = out / "config.json", out / "evaluations.csv"
    if cfg_path.exists():
        stored = SACConfig.from_json(json.loads(cfg_path.read_text()))
        if not resume:
            raise ConfigError(
                f"{out} already holds a training run; pass --resume to continue it or choose another --out"
            )
        if {**stored.to_json(), "timesteps": 0} != {**config.to_json(), "timesteps": 0}:
            raise ConfigError(f"{cfg_path} differs from the requested configuration; resume with the same settings")
    elif resume and out.exists() and any(out.iterdir()):
        raise ConfigError(f"{out} has no config.json: nothing to resume")
    if init_from is not None and (resume or cfg_path.exists()):
        raise ConfigError("--init-from starts a new run; a resumed run continues from its own checkpoint")
    if init_from is not None and not Path(init_from).is_file():
        raise DataFormatError(f"{init_from}: no such SAC checkpoint")
    out.mkdir(parents=True, exist_ok=True)
    ckpt_dir.mkdir(exist_ok=True)
    best_dir.mkdir(exist_ok=True)
    torch.set_num_threads(config.threads)

    env = DoublePendulumVecEnv(config.env, config.n_envs, seed=config.seed)
    if resume and latest.is_file():
        model = load_sac(latest, env=env)
        if replay.is_file():
            model.load_replay_buffer(replay)
        else:  # a checkpoint without its buffer (e.g. from git): refill before the next gradient step
            model.learning_starts = model.num_timesteps + config.learning_starts
    else:
        model = new_model(config, env)
        if init_from is None and resume and (out / "init_from.txt").is_file():  # stopped before its 1st checkpoint
            init_from = (out / "init_from.txt").read_text().strip()
        if init_from is not None:
            _start_from(model, Path(init_from), config)
            (out / "init_from.txt").write_text(f"{init_from}\n")
    cfg_path.write_text(json.dumps(config.to_json(), indent=1))  # only once the model stands
    if command and not (out / "command.txt").exists():  # the command that started the run, for its README
        (out / "command.txt").write_text(command + "\n")
    evaluations = upgrade_log(eval_path, _EVAL_FIELDS, {})
    if any(r["transitions"] > model.num_timesteps for r in evaluations):  # evaluated after the checkpoint
        evaluations = _forget_after(out, model.num_timesteps, evaluations)
    best = max((r["score"] for r in evaluations), default=-1.0)
    best_hold = max((r["hold_time"] for r in evaluations if np.isfinite(r["hold_time"])), default=-1.0)
    started = time.monotonic()
    start_steps = model.num_timesteps
    wall_offset = evaluations[-1]["wall_time_s"] if evaluations else 0.0

    class Checkpoints(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next_eval = (model.num_timesteps // config.eval_every + 1) * config.eval_every
            self.next_ckpt = (model.num_timesteps // config.checkpoint_every + 1) * config.checkpoint_every

        def _on_step(self) -> bool:
            nonlocal best, best_hold
            n = self.num_timesteps
            if n >= self.next_ckpt:
                self.next_ckpt += config.checkpoint_every
                self.model.save(ckpt_dir / ".latest.zip")
                os.replace(ckpt_dir / ".latest.zip", latest)
                model.save_replay_buffer(ckpt_dir / ".replay.pkl")
                os.replace(ckpt_dir / ".replay.pkl", replay)
            if n >= self.next_eval:
                self.next_eval += config.eval_every
                actor = export_actor(self.model, config, transitions=int(n))
                kept = kept_path(out, int(n))
                kept.parent.mkdir(exist_ok=True)
                self.model.save(kept.with_suffix(".zip"))
                actor.save(kept)
                crit = evaluate_actor(actor, config.env.system)
                returns = [e["r"] for e in self.model.ep_info_buffer] if self.model.ep_info_buffer else [np.nan]
                row = {"transitions": n, "wall_time_s": wall_offset + time.monotonic() - started, **crit,
                       "mean_episode_return": float(np.mean(returns)),
                       **hold_diagnostic(actor, config.env.system)}  # fmt: skip
                append_row(eval_path, _EVAL_FIELDS, row)
                evaluations.append({k: float(row[k]) for k in _EVAL_FIELDS})
                rate = (n - start_steps) / max(time.monotonic() - started, 1e-9)
                print(f"[{time.strftime('%H:%M:%S')}] {n} transitions ({rate:.0f}/s): v2 score {crit['score']:.4f} "
                      f"(success {crit['success']}, swing-up {crit['swingup_time']:.3f} s), mean episode return "
                      f"{row['mean_episode_return']:.1f}, held from near the upright {row['hold_time']:.2f} s "
                      f"({row['hold_fraction']:.0%} the whole 4 s), best {max(best, crit['score']):.4f}",
                      flush=True)  # fmt: skip
                _plot_curve(evaluations, out / "learning_curve.png", f"SAC {config.env.system}")
                if crit["score"] > best:
                    best = crit["score"]
                    _copy_kept(kept, best_dir)
                # the best stabiliser so far (the latest of equals), e.g. to start a run from
                if row["hold_time"] >= best_hold:
                    best_hold = row["hold_time"]
                    (out / "best_hold").mkdir(exist_ok=True)
                    _copy_kept(kept, out / "best_hold")
            return True

    remaining = config.timesteps - model.num_timesteps
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=Checkpoints(), reset_num_timesteps=False,
                    progress_bar=progress_bar)  # fmt: skip
    model.save(latest)
    model.save_replay_buffer(replay)
    if not (best_dir / "actor.npz").exists():  # no evaluation reached yet: export the final policy
        actor = export_actor(model, config, transitions=int(model.num_timesteps))
        actor.save(best_dir / "actor.npz")
        model.save(best_dir / "model.zip")
    return best_dir / "actor.npz"
