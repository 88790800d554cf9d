"""SAC or TD3 (stable-baselines3) on the cart-pole swing-up, with checkpoints, resume, saved policies at given
episode counts and evaluations by the protocol's swing-up time.

One function, `train_rl`, for both algorithms (``RLConfig.algorithm``); the environment is
`workbench.training.cartpole_env.CartPoleVecEnv` (300 steps of 0.01 s per episode, so episode ``e`` ends at
``300 e`` transitions). A run continues to a larger ``timesteps`` with ``resume`` (the same settings otherwise),
from its last checkpoint and replay buffer: the paper's "continued RL" from episode 1000 to 2000.

Layout of an output directory::

    config.json              the RLConfig (a resumed run must match it, apart from the timesteps)
    command.txt              the command that started it
    checkpoints/latest.zip   SB3 model, written every ``checkpoint_every`` transitions and at every ``save_at``
    checkpoints/replay.pkl   its replay buffer
    evaluations.csv          transitions, episodes, wall time, swing-up time [s] and mean episode return
    policies/eNNNNN.npz      the exported actor at episode NNNNN (each of ``save_at``), with its SB3 zip
    learning_curve.png
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from workbench.controllers.cartpole_policy import N_OBSERVATIONS
from workbench.controllers.sac import MLPActor
from workbench.errors import ConfigError, DataFormatError
from workbench.training.cartpole_env import CartPoleEnvConfig, CartPoleVecEnv
from workbench.training.cartpole_fitness import evaluate_cartpole_actor
from workbench.training.runlog import append_row, rewrite_log, save_figure, upgrade_log
from workbench.training.sb3_zips import actor_from_sb3, custom_objects

__all__ = ["ALGORITHMS", "EPISODE_STEPS", "RLConfig", "export_rl_actor", "load_rl", "policy_path", "train_rl"]

ALGORITHMS = ("sac", "td3")

#: Transitions per episode (3 s at 0.01 s).
EPISODE_STEPS = 300


@dataclass(frozen=True, kw_only=True)
class RLConfig:
    """An RL training run on the cart-pole.

    Attributes
    ----------
    algorithm : {"sac", "td3"}
    env : CartPoleEnvConfig
    timesteps : int
        Total environment transitions (all environments together; 300 per episode).
    n_envs : int
        Environments stepped as one batch.
    seed : int
        Seed of the algorithm (networks, sampling, exploration) and of the start noise.
    learning_rate, batch_size, buffer_size, learning_starts, gamma, tau : SB3 settings.
    net_arch : tuple of int
        Hidden layers of actor and critics (ReLU).
    gradient_steps : int
        Gradient steps per vector step (of ``n_envs`` transitions).
    action_noise : float
        TD3's Gaussian exploration noise (std, on the action in [-1, 1]); unused by SAC.
    eval_every, checkpoint_every : int
        Transitions between evaluations (swing-up time of the deterministic policy) and between checkpoints.
    save_at : tuple of int
        Transitions at which the actor is saved to ``policies/eNNNNN.npz`` (and a checkpoint written).
    threads : int
        torch threads.
    """

    algorithm: Literal["sac", "td3"] = "sac"
    env: CartPoleEnvConfig = field(default_factory=CartPoleEnvConfig)
    timesteps: int = 300_000
    n_envs: int = 16
    seed: int = 0
    learning_rate: float = 1e-3
    batch_size: int = 256
    buffer_size: int = 600_000
    learning_starts: int = 3_000
    gamma: float = 0.99
    tau: float = 0.005
    net_arch: tuple[int, ...] = (64, 64)
    gradient_steps: int = 2
    action_noise: float = 0.1
    eval_every: int = 7_500
    checkpoint_every: int = 30_000
    save_at: tuple[int, ...] = (300_000, 600_000)
    threads: int = 1

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ConfigError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {self.algorithm!r}")
        for name in ("timesteps", "n_envs", "batch_size", "buffer_size", "gradient_steps", "eval_every",
                     "checkpoint_every", "threads"):  # fmt: skip
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        object.__setattr__(self, "save_at", tuple(sorted(int(n) for n in self.save_at)))
        if any(n % self.n_envs for n in self.save_at):
            raise ConfigError(f"save_at transitions must be multiples of n_envs={self.n_envs}, got {self.save_at}")
        if not 0.0 < self.gamma <= 1.0:
            raise ConfigError(f"gamma must be in (0, 1], got {self.gamma!r}")
        if not (np.isfinite(self.action_noise) and self.action_noise >= 0):
            raise ConfigError(f"action_noise must be >= 0, got {self.action_noise!r}")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> RLConfig:
        env = CartPoleEnvConfig(**{**data["env"], "start_noise": tuple(data["env"]["start_noise"])})
        return cls(**{**data, "env": env, "net_arch": tuple(data["net_arch"]), "save_at": tuple(data["save_at"])})


def _algorithm_class(name: str) -> Any:
    from stable_baselines3 import SAC, TD3

    return {"sac": SAC, "td3": TD3}[name]


def new_rl_model(config: RLConfig, env: Any) -> Any:
    """A new SB3 SAC or TD3 model of ``config`` on ``env`` (fused CPU Adam, as `workbench.training.sac`)."""
    common: dict[str, Any] = {
        "learning_rate": config.learning_rate, "buffer_size": config.buffer_size,
        "learning_starts": config.learning_starts, "batch_size": config.batch_size, "tau": config.tau,
        "gamma": config.gamma, "train_freq": 1, "gradient_steps": config.gradient_steps, "seed": config.seed,
        "policy_kwargs": {"net_arch": list(config.net_arch), "optimizer_kwargs": {"fused": True}},
        "device": "cpu", "verbose": 0,
    }  # fmt: skip
    if config.algorithm == "td3":
        from stable_baselines3.common.noise import NormalActionNoise

        common["action_noise"] = NormalActionNoise(np.zeros(1), np.full(1, config.action_noise))
    return _algorithm_class(config.algorithm)("MlpPolicy", env, **common)


def load_rl(path: str | os.PathLike[str], algorithm: str, *, env: Any = None) -> Any:
    """An SB3 SAC or TD3 zip as a model (to continue training); `DataFormatError` naming a bad file."""
    path = Path(path)
    if not path.is_file():
        raise DataFormatError(f"{path}: no such {algorithm.upper()} zip")
    try:
        return _algorithm_class(algorithm).load(path, env=env, device="cpu", custom_objects=custom_objects(path))
    except Exception as exc:  # SB3 raises many types on a bad zip; all mean "not loadable"
        raise DataFormatError(f"{path}: not a loadable stable-baselines3 {algorithm.upper()} model "
                              f"({type(exc).__name__}: {exc})") from exc  # fmt: skip


def export_rl_actor(model: Any, config: RLConfig, **provenance: Any) -> MLPActor:
    """The deterministic actor of an SB3 SAC or TD3 model as a cart-pole `MLPActor` (5 raw inputs)."""
    meta = {"system": "cartpole", "force": config.env.force, "inputs": N_OBSERVATIONS,
            "algorithm": config.algorithm, "seed": config.seed, **provenance}  # fmt: skip
    return actor_from_sb3(model, meta)


def policy_path(out: str | os.PathLike[str], transitions: int) -> Path:
    """Where a run saves its actor at ``transitions`` (``policies/eNNNNN.npz``, by episode; SB3 zip beside)."""
    return Path(out) / "policies" / f"e{transitions // EPISODE_STEPS:05d}.npz"


_EVAL_FIELDS = ["transitions", "episodes", "wall_time_s", "swingup_time", "mean_episode_return"]


def _plot_curve(rows: list[dict[str, float]], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        return
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True, constrained_layout=True)
    ep = [r["episodes"] for r in rows]
    ax[0].plot(ep, [r["swingup_time"] for r in rows], "o-", ms=3)
    ax[0].set_ylabel("swing-up time [s]")
    ax[1].plot(ep, [r["mean_episode_return"] for r in rows], "o-", ms=3, color="tab:orange")
    ax[1].set_ylabel("mean episode return")
    ax[1].set_xlabel("episodes")
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].set_title(title)
    save_figure(fig, path, dpi=90)


def _open_run(config: RLConfig, out: Path, resume: bool, command: str | None) -> None:
    """Check ``out`` against ``config`` (a new run, or a resumed one of the same settings) and write the config."""
    cfg_path = out / "config.json"
    if cfg_path.exists():
        if not resume:
            raise ConfigError(
                f"{out} already holds a training run; pass --resume to continue it or choose another --out"
            )
        stored = RLConfig.from_json(json.loads(cfg_path.read_text()))
        if {**stored.to_json(), "timesteps": 0} != {**config.to_json(), "timesteps": 0}:
            raise ConfigError(f"{cfg_path} differs from the requested configuration; resume with the same settings")
    elif resume and out.exists() and any(out.iterdir()):
        raise ConfigError(f"{out} has no config.json: nothing to resume")
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    cfg_path.write_text(json.dumps(config.to_json(), indent=1))
    if command and not (out / "command.txt").exists():
        (out / "command.txt").write_text(command + "\n")


def _save_checkpoint(model: Any, ckpt_dir: Path) -> None:
    model.save(ckpt_dir / ".latest.zip")
    os.replace(ckpt_dir / ".latest.zip", ckpt_dir / "latest.zip")
    model.save_replay_buffer(ckpt_dir / ".replay.pkl")
    os.replace(ckpt_dir / ".replay.pkl", ckpt_dir / "replay.pkl")


def train_rl(
    config: RLConfig,
    out_dir: str | os.PathLike[str],
    *,
    resume: bool = False,
    progress_bar: bool = True,
    command: str | None = None,
    log: Any = print,
) -> Path:
    """Train (or continue training) SAC or TD3 on the cart-pole; returns the run directory.

    Parameters
    ----------
    config : RLConfig
    out_dir : path
    resume : bool
        Continue the run in ``out_dir`` from its last checkpoint and replay buffer (the same config apart from
        ``timesteps``, which may grow). Transitions after that checkpoint are trained again (SB3 does not replay
        bit for bit); their evaluation rows are dropped first.
    progress_bar : bool
        SB3's progress bar (tqdm) over the transitions of this call.
    log : callable or None
        Receives a line per evaluation.

    Raises
    ------
    ConfigError
        ``out_dir`` holds another run (without ``resume``) or a resumed run's config differs.
    DataFormatError
        A checkpoint that does not load.
    """
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    out = Path(out_dir)
    _open_run(config, out, resume, command)
    ckpt_dir, eval_path = out / "checkpoints", out / "evaluations.csv"
    torch.set_num_threads(config.threads)
    env = CartPoleVecEnv(config.env, config.n_envs, seed=config.seed)
    latest = ckpt_dir / "latest.zip"
    if resume and latest.is_file():
        model = load_rl(latest, config.algorithm, env=env)
        model.load_replay_buffer(ckpt_dir / "replay.pkl")
    else:
        model = new_rl_model(config, env)
    evaluations = upgrade_log(eval_path, _EVAL_FIELDS, {})
    if any(r["transitions"] > model.num_timesteps for r in evaluations):
        evaluations = rewrite_log(eval_path, _EVAL_FIELDS, [r for r in evaluations
                                                             if r["transitions"] <= model.num_timesteps])  # fmt: skip
    started, wall0 = time.monotonic(), (evaluations[-1]["wall_time_s"] if evaluations else 0.0)
    title = f"{config.algorithm.upper()} cart-pole, seed {config.seed}"

    def evaluate(n: int) -> None:
        actor = export_rl_actor(model, config, transitions=n, episodes=n // EPISODE_STEPS)
        returns = [e["r"] for e in model.ep_info_buffer] if model.ep_info_buffer else [np.nan]
        row = {"transitions": n, "episodes": n / EPISODE_STEPS, "wall_time_s": wall0 + time.monotonic() - started,
               "swingup_time": evaluate_cartpole_actor(actor, config.env.plant),
               "mean_episode_return": float(np.mean(returns))}  # fmt: skip
        append_row(eval_path, _EVAL_FIELDS, row)
        evaluations.append(row)
        if log is not None:
            log(f"[{time.strftime('%H:%M:%S')}] {title}: episode {n // EPISODE_STEPS}, swing-up "
                f"{row['swingup_time']:.2f} s, mean return {row['mean_episode_return']:.1f}")  # fmt: skip

    def save_policy(n: int) -> None:
        path = policy_path(out, n)
        export_rl_actor(model, config, transitions=n, episodes=n // EPISODE_STEPS).save(path)
        model.save(path.with_suffix(".zip"))
        _save_checkpoint(model, ckpt_dir)

    class Callback(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            n = model.num_timesteps
            self.next_eval = (n // config.eval_every + 1) * config.eval_every
            self.next_ckpt = (n // config.checkpoint_every + 1) * config.checkpoint_every
            self.saves = [s for s in config.save_at if s > n]

        def _on_step(self) -> bool:
            n = int(self.num_timesteps)
            if self.saves and n >= self.saves[0]:
                save_policy(self.saves.pop(0))
            elif n >= self.next_ckpt:
                _save_checkpoint(model, ckpt_dir)
            if n >= self.next_ckpt:
                self.next_ckpt = (n // config.checkpoint_every + 1) * config.checkpoint_every
            if n >= self.next_eval:
                self.next_eval = (n // config.eval_every + 1) * config.eval_every
                evaluate(n)
                if len(evaluations) % 10 == 0:
                    _plot_curve(evaluations, out / "learning_curve.png", title)
            return True

    remaining = config.timesteps - model.num_timesteps
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=Callback(), reset_num_timesteps=False,
                    progress_bar=progress_bar)  # fmt: skip
        _save_checkpoint(model, ckpt_dir)
        _plot_curve(evaluations, out / "learning_curve.png", title)
    return out
