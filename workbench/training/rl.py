"""One off-policy RL training loop (stable-baselines3 SAC or TD3) for any system: a run directory, its
checkpoints, resume, and evaluations at a fixed cadence.

What is the same for every system lives here: the SB3 model a `LoopConfig` describes (`new_model`), the run
directory's checks (a new run, or a resumed one of the same settings), the checkpoint and its replay buffer,
the evaluation log (`evaluations.csv`: rows after the checkpoint a run resumes from are dropped) and the
callback that writes them. What a system adds (its evaluation's columns, the actors it keeps, its curve) is a
`SystemSide`: `workbench.training.sac` (the double pendulum: the v2 score, the best actors) and
`workbench.training.cartpole_rl` (the cart-pole: the swing-up time, the policies at given episodes).

Layout of an output directory (a system's side adds its own files)::

    config.json              the system's run settings (a resumed run must match them, apart from the timesteps)
    command.txt              the command that started the run
    checkpoints/latest.zip   SB3 model, written every ``checkpoint_every`` transitions, at every ``save_at`` and
                             at the end
    checkpoints/replay.pkl   its replay buffer
    evaluations.csv          one row per evaluation: ``transitions``, ``wall_time_s``, ``mean_episode_return``
                             and the system's columns
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np

from workbench.controllers.sac import FEATURES
from workbench.errors import ConfigError
from workbench.models.systems import System
from workbench.training.runlog import append_row, read_rows, rewrite_log, upgrade_log
from workbench.training.sb3_zips import load_sb3

__all__ = ["ALGORITHMS", "LoopConfig", "RunSettings", "SystemSide", "check_settings", "new_model", "train"]

ALGORITHMS = ("sac", "td3")

Algorithm = Literal["sac", "td3"]


class RunSettings(Protocol):
    """A system's run settings, as its ``config.json`` stores them."""

    def to_json(self) -> dict[str, Any]: ...

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> RunSettings: ...


def check_settings(settings: Any) -> None:
    """Validate the SB3 settings and cadences any run's settings share (`LoopConfig`'s attributes).

    Raises
    ------
    ConfigError
        A count below 1, a discount outside (0, 1], an unknown algorithm or input layer, a non-finite entropy
        target, a negative exploration noise, or ``save_at`` marks that are no multiples of ``n_envs``.
    """
    algorithm = getattr(settings, "algorithm", "sac")
    if algorithm not in ALGORITHMS:
        raise ConfigError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    for name in ("timesteps", "n_envs", "batch_size", "buffer_size", "gradient_steps", "eval_every",
                 "checkpoint_every", "threads"):  # fmt: skip
        if int(getattr(settings, name)) < 1:
            raise ConfigError(f"{name} must be >= 1, got {getattr(settings, name)!r}")
    save_at = getattr(settings, "save_at", ())
    if any(n % settings.n_envs for n in save_at):
        raise ConfigError(f"save_at transitions must be multiples of n_envs={settings.n_envs}, got {save_at}")
    features = getattr(settings, "features", "raw")
    if features not in FEATURES:
        raise ConfigError(f"features must be one of {', '.join(FEATURES)}, got {features!r}")
    if not 0.0 < settings.gamma <= 1.0:
        raise ConfigError(f"gamma must be in (0, 1], got {settings.gamma!r}")
    target_entropy = getattr(settings, "target_entropy", None)
    if target_entropy is not None and not np.isfinite(target_entropy):
        raise ConfigError(f"target_entropy must be a finite number or None, got {target_entropy!r}")
    action_noise = getattr(settings, "action_noise", 0.0)
    if not (np.isfinite(action_noise) and action_noise >= 0):
        raise ConfigError(f"action_noise must be >= 0, got {action_noise!r}")


@dataclass(frozen=True, kw_only=True)
class LoopConfig:
    """An RL training run, whatever the system.

    Attributes
    ----------
    algorithm : {"sac", "td3"}
    system : System
        The system trained on (the title of its curves).
    make_env : callable
        ``make_env(n_envs, seed) -> VecEnv``: the batched training environment.
    settings : RunSettings
        The system's run settings, written to ``config.json`` (a resumed run's must equal them, apart from the
        timesteps).
    timesteps : int
        Total environment transitions (all environments together).
    n_envs : int
        Environments stepped as one batch.
    seed : int
        Seed of the algorithm (networks, sampling, exploration) and of the environment.
    learning_rate, batch_size, buffer_size, learning_starts, gamma, tau : SB3 settings.
    net_arch : tuple of int
        Hidden layers of actor and critics.
    features : {"raw", "trig", "trig10"}
        Input layer of actor and critics (`workbench.training.features.TrigFeatures` for the trigonometric ones).
    target_entropy : float or None
        SAC's entropy target (None: SB3's ``-dim(action)``); unused by TD3.
    gradient_steps : int
        Gradient steps per vector step (of ``n_envs`` transitions).
    action_noise : float
        TD3's Gaussian exploration noise (std, on the action in [-1, 1]); unused by SAC.
    eval_every, checkpoint_every : int
        Transitions between evaluations and between checkpoints.
    save_at : tuple of int
        Transitions at which the system's side saves the policy (`SystemSide.save`) and a checkpoint is written.
    threads : int
        torch threads (1 when runs share the machine's cores).
    """

    algorithm: Algorithm = "sac"
    system: System
    make_env: Callable[[int, int], Any]
    settings: RunSettings
    timesteps: int
    n_envs: int
    seed: int
    learning_rate: float
    batch_size: int
    buffer_size: int
    learning_starts: int
    gamma: float
    tau: float
    net_arch: tuple[int, ...]
    features: str = "raw"
    target_entropy: float | None = None
    gradient_steps: int
    action_noise: float = 0.0
    eval_every: int
    checkpoint_every: int
    save_at: tuple[int, ...] = ()
    threads: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        object.__setattr__(self, "save_at", tuple(sorted(int(n) for n in self.save_at)))
        check_settings(self)

    @classmethod
    def of(cls, settings: RunSettings, *, system: System, make_env: Callable[[int, int], Any]) -> LoopConfig:
        """The loop's view of a system's run ``settings``: its attributes of this class's names (the SB3 settings
        and cadences; the defaults for those it lacks, e.g. ``algorithm`` "sac")."""
        own = {"system", "make_env", "settings"}
        shared = {
            f.name: getattr(settings, f.name) for f in fields(cls) if f.name not in own and hasattr(settings, f.name)
        }
        return cls(system=system, make_env=make_env, settings=settings, **shared)


def _algorithm_class(name: str) -> Any:
    from stable_baselines3 import SAC, TD3

    return {"sac": SAC, "td3": TD3}[name]


def _policy_kwargs(config: LoopConfig, fused_adam: bool) -> dict[str, Any]:
    kwargs: dict[str, Any] = {"net_arch": list(config.net_arch)}
    if config.features != "raw":
        from workbench.training.features import TrigFeatures

        kwargs["features_extractor_class"] = TrigFeatures
        kwargs["features_extractor_kwargs"] = {"name": config.features}
    kwargs["optimizer_kwargs"] = {"fused": fused_adam}
    return kwargs


def new_model(config: LoopConfig, env: Any, *, fused_adam: bool = True) -> Any:
    """A new SB3 SAC or TD3 model of ``config`` on ``env``.

    Actor and critic use the fused CPU Adam (the same update in one kernel per parameter list): 1.14x the
    transitions per second of a [64, 64] SAC run (`benchmarks/sac_training_speed.py`, which alone passes
    ``fused_adam=False``).
    """
    settings: dict[str, Any] = {
        "learning_rate": config.learning_rate, "buffer_size": config.buffer_size,
        "learning_starts": config.learning_starts, "batch_size": config.batch_size, "tau": config.tau,
        "gamma": config.gamma, "train_freq": 1, "gradient_steps": config.gradient_steps, "seed": config.seed,
        "policy_kwargs": _policy_kwargs(config, fused_adam), "device": "cpu", "verbose": 0,
    }  # fmt: skip
    if config.algorithm == "td3":
        from stable_baselines3.common.noise import NormalActionNoise

        n_actions = env.action_space.shape[0]
        settings["action_noise"] = NormalActionNoise(np.zeros(n_actions), np.full(n_actions, config.action_noise))
    elif config.target_entropy is not None:
        settings["target_entropy"] = float(config.target_entropy)
    return _algorithm_class(config.algorithm)("MlpPolicy", env, **settings)


class SystemSide(Protocol):
    """What a system adds to the loop (an object per call of `train`: it may hold the run's state, e.g. the
    best score so far)."""

    @property
    def fields(self) -> Sequence[str]:
        """The columns of ``evaluations.csv`` (``transitions``, ``wall_time_s`` and ``mean_episode_return`` among
        them)."""

    def start(self, model: Any, *, new: bool) -> None:
        """Called once the model stands (``new``: built afresh, not loaded from the run's checkpoint)."""

    def evaluate(self, model: Any, transitions: int) -> dict[str, float]:
        """The system's columns of the evaluation after ``transitions`` (keeping what it keeps of the actor)."""

    def evaluated(self, row: Mapping[str, float], evaluations: Sequence[Mapping[str, float]]) -> None:
        """Called after ``row`` was logged (``evaluations``: every row of the run so far, ``row`` the last)."""

    def save(self, model: Any, transitions: int) -> None:
        """Save the policy at the mark ``transitions`` (one of `LoopConfig.save_at`)."""

    def finish(self, model: Any, evaluations: Sequence[Mapping[str, float]], *, trained: bool) -> None:
        """Called at the end of `train` (``trained``: this call trained at least one transition)."""


def _open_run(config: LoopConfig, out: Path, resume: bool) -> None:
    """Check ``out`` against ``config``: a new run, or a resumed one of the same settings (timesteps aside)."""
    cfg_path = out / "config.json"
    if cfg_path.exists():
        if not resume:
            raise ConfigError(
                f"{out} already holds a training run; pass --resume to continue it or choose another --out"
            )
        stored = type(config.settings).from_json(json.loads(cfg_path.read_text()))
        if {**stored.to_json(), "timesteps": 0} != {**config.settings.to_json(), "timesteps": 0}:
            raise ConfigError(f"{cfg_path} differs from the requested configuration; resume with the same settings")
    elif resume and out.exists() and any(out.iterdir()):
        raise ConfigError(f"{out} has no config.json: nothing to resume")


def _save_checkpoint(model: Any, ckpt_dir: Path) -> None:
    """Write ``latest.zip`` and ``replay.pkl`` through temporary files (a reader never sees half a file)."""
    model.save(ckpt_dir / ".latest.zip")
    os.replace(ckpt_dir / ".latest.zip", ckpt_dir / "latest.zip")
    model.save_replay_buffer(ckpt_dir / ".replay.pkl")
    os.replace(ckpt_dir / ".replay.pkl", ckpt_dir / "replay.pkl")


def _forget_after(out: Path, transitions: int, fields: Sequence[str], evaluations: list[dict[str, float]]
                  ) -> list[dict[str, float]]:  # fmt: skip
    """A run resumed from a checkpoint trains the transitions after it again (SB3 does not replay bit for bit):
    drop the log rows (and the rows of a model selection, `workbench.training.selection`) of the lost
    evaluations."""
    selection = out / "selection.csv"
    if selection.is_file():
        from workbench.training.selection import selection_fields

        rows = read_rows(selection)
        rewrite_log(selection, selection_fields("transitions"), [r for r in rows if r["transitions"] <= transitions])
    return rewrite_log(out / "evaluations.csv", fields, [r for r in evaluations if r["transitions"] <= transitions])


def _load_or_build(config: LoopConfig, env: Any, ckpt_dir: Path, resume: bool) -> tuple[Any, bool]:
    """The run's model: its checkpoint when resuming from one, else a new one; and whether it is new."""
    latest, replay = ckpt_dir / "latest.zip", ckpt_dir / "replay.pkl"
    if not (resume and latest.is_file()):
        return new_model(config, env), True
    model = load_sb3(latest, config.algorithm, env=env)
    if replay.is_file():
        model.load_replay_buffer(replay)
    else:  # a checkpoint without its buffer (e.g. from git): refill before the next gradient step
        model.learning_starts = model.num_timesteps + config.learning_starts
    return model, False


def train(
    config: LoopConfig,
    side: SystemSide,
    out_dir: str | os.PathLike[str],
    *,
    resume: bool = False,
    progress_bar: bool = True,
    command: str | None = None,
) -> Path:
    """Train (or continue training) ``config``'s algorithm on its system; returns the run directory.

    Parameters
    ----------
    config : LoopConfig
    side : SystemSide
        The system's evaluation, kept actors and curves.
    out_dir : path
    resume : bool
        Continue the run in ``out_dir`` from its last checkpoint and replay buffer (the same settings apart from
        ``timesteps``, which may grow). Transitions after that checkpoint are trained again; their evaluation
        rows are dropped first.
    progress_bar : bool
        SB3's progress bar (tqdm) over the transitions of this call.
    command : str, optional
        The command that started the run (``command.txt``, written once).

    Raises
    ------
    ConfigError
        ``out_dir`` holds another run (without ``resume``) or a resumed run's settings differ.
    DataFormatError
        A checkpoint that does not load.
    """
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    out = Path(out_dir)
    _open_run(config, out, resume)
    ckpt_dir, eval_path = out / "checkpoints", out / "evaluations.csv"
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.threads)
    env = config.make_env(config.n_envs, config.seed)
    model, new = _load_or_build(config, env, ckpt_dir, resume)
    side.start(model, new=new)
    (out / "config.json").write_text(json.dumps(config.settings.to_json(), indent=1))  # only once the model stands
    if command and not (out / "command.txt").exists():
        (out / "command.txt").write_text(command + "\n")
    evaluations = upgrade_log(eval_path, side.fields, {})
    if any(r["transitions"] > model.num_timesteps for r in evaluations):  # evaluated after the checkpoint
        evaluations = _forget_after(out, model.num_timesteps, side.fields, evaluations)
    started, wall0 = time.monotonic(), (evaluations[-1]["wall_time_s"] if evaluations else 0.0)

    def evaluate(n: int) -> None:
        columns = side.evaluate(model, n)
        returns = [e["r"] for e in model.ep_info_buffer] if model.ep_info_buffer else [np.nan]
        row = {"transitions": n, "wall_time_s": wall0 + time.monotonic() - started,
               "mean_episode_return": float(np.mean(returns)), **columns}  # fmt: skip
        append_row(eval_path, side.fields, row)
        evaluations.append({k: float(row[k]) for k in side.fields})
        side.evaluated(row, evaluations)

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
                side.save(model, self.saves.pop(0))
                _save_checkpoint(model, ckpt_dir)
            elif n >= self.next_ckpt:
                _save_checkpoint(model, ckpt_dir)
            if n >= self.next_ckpt:
                self.next_ckpt = (n // config.checkpoint_every + 1) * config.checkpoint_every
            if n >= self.next_eval:
                self.next_eval = (n // config.eval_every + 1) * config.eval_every
                evaluate(n)
            return True

    remaining = config.timesteps - model.num_timesteps
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=Callback(), reset_num_timesteps=False,
                    progress_bar=progress_bar)  # fmt: skip
        _save_checkpoint(model, ckpt_dir)
    side.finish(model, evaluations, trained=remaining > 0)
    return out
