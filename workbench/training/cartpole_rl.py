"""SAC or TD3 (stable-baselines3) on the cart-pole swing-up, with saved policies at given episode counts and
evaluations by the protocol's swing-up time: the cart-pole's side of the RL loop `workbench.training.rl`.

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
    evaluated/tNNNNNNNNNN.npz  the actor of every evaluation, by transitions (for `best_evaluated`)
    learning_curve.png

`best_evaluated` picks, among the evaluations up to a mark, the actor with the shortest swing-up time (the
latest of equals, so the mark's own policy when none swung up): SB3's ``EvalCallback`` keeps its best model the
same way. The evaluation is the protocol's own deterministic run from hanging, so the pick's figure is a best of
the evaluations, not a new measurement; a report says which policy it shows.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from workbench.controllers.cartpole_policy import N_OBSERVATIONS
from workbench.controllers.sac import MLPActor
from workbench.errors import DataFormatError
from workbench.models.systems import get_system
from workbench.training import rl
from workbench.training.cartpole_env import CartPoleEnvConfig, CartPoleVecEnv
from workbench.training.cartpole_fitness import evaluate_cartpole_actor
from workbench.training.rl import ALGORITHMS
from workbench.training.runlog import read_rows, save_figure
from workbench.training.sb3_zips import actor_from_sb3, load_sb3

__all__ = ["ALGORITHMS", "EPISODE_STEPS", "RLConfig", "best_evaluated", "evaluated_path", "export_rl_actor", "load_rl",
           "policy_path", "train_rl"]  # fmt: skip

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
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        object.__setattr__(self, "save_at", tuple(sorted(int(n) for n in self.save_at)))
        rl.check_settings(self)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> RLConfig:
        env = CartPoleEnvConfig(**{**data["env"], "start_noise": tuple(data["env"]["start_noise"])})
        return cls(**{**data, "env": env, "net_arch": tuple(data["net_arch"]), "save_at": tuple(data["save_at"])})


def _loop_config(config: RLConfig) -> rl.LoopConfig:
    """The RL loop's view of a cart-pole run."""

    def make_env(n_envs: int, seed: int) -> CartPoleVecEnv:
        return CartPoleVecEnv(config.env, n_envs, seed=seed)

    return rl.LoopConfig.of(config, system=get_system("cartpole"), make_env=make_env)


def new_rl_model(config: RLConfig, env: Any) -> Any:
    """A new SB3 SAC or TD3 model of ``config`` on ``env`` (`workbench.training.rl.new_model`)."""
    return rl.new_model(_loop_config(config), env)


def load_rl(path: str | os.PathLike[str], algorithm: str, *, env: Any = None) -> Any:
    """An SB3 SAC or TD3 zip as a model (to continue training); `DataFormatError` naming a bad file."""
    return load_sb3(path, algorithm, env=env)


def export_rl_actor(model: Any, config: RLConfig, **provenance: Any) -> MLPActor:
    """The deterministic actor of an SB3 SAC or TD3 model as a cart-pole `MLPActor` (5 raw inputs)."""
    meta = {"system": "cartpole", "force": config.env.force, "inputs": N_OBSERVATIONS,
            "algorithm": config.algorithm, "seed": config.seed, **provenance}  # fmt: skip
    return actor_from_sb3(model, meta)


def policy_path(out: str | os.PathLike[str], transitions: int) -> Path:
    """Where a run saves its actor at ``transitions`` (``policies/eNNNNN.npz``, by episode; SB3 zip beside)."""
    return Path(out) / "policies" / f"e{transitions // EPISODE_STEPS:05d}.npz"


def evaluated_path(out: str | os.PathLike[str], transitions: int) -> Path:
    """Where a run keeps the actor of its evaluation after ``transitions`` (``evaluated/tNNNNNNNNNN.npz``)."""
    return Path(out) / "evaluated" / f"t{transitions:010d}.npz"


def best_evaluated(out: str | os.PathLike[str], up_to: int) -> tuple[Path, dict[str, float]]:
    """The kept actor of the run in ``out`` with the shortest swing-up time among its evaluations after at most
    ``up_to`` transitions (the latest of equal times), and its ``evaluations.csv`` row.

    Raises
    ------
    DataFormatError
        No evaluation up to ``up_to``, or the chosen evaluation's actor was not kept (a run made before the
        actors were kept).
    """
    rows = [r for r in read_rows(Path(out) / "evaluations.csv") if r["transitions"] <= up_to]
    if not rows:
        raise DataFormatError(f"{out}: no evaluation up to {up_to} transitions")
    row = min(reversed(rows), key=lambda r: r["swingup_time"])  # min keeps the first of equals: the latest
    path = evaluated_path(out, int(row["transitions"]))
    if not path.is_file():
        raise DataFormatError(f"{path}: the actor of the best evaluation was not kept (a run made before "
                              "evaluations kept their actors)")  # fmt: skip
    return path, row


_EVAL_FIELDS = ["transitions", "episodes", "wall_time_s", "swingup_time", "mean_episode_return"]


def _plot_curve(rows: Sequence[Mapping[str, float]], path: Path, title: str) -> None:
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


class _CartPoleSide:
    """The cart-pole's side of the RL loop (`workbench.training.rl.SystemSide`): the swing-up time of every
    evaluation, the policies at the ``save_at`` marks, the curve."""

    fields = _EVAL_FIELDS

    def __init__(self, config: RLConfig, out: Path, log: Any) -> None:
        self.config, self.out, self.log = config, out, log
        self.title = f"{config.algorithm.upper()} cart-pole, seed {config.seed}"

    def start(self, model: Any, *, new: bool) -> None:
        pass

    def evaluate(self, model: Any, transitions: int) -> dict[str, float]:
        actor = export_rl_actor(model, self.config, transitions=transitions, episodes=transitions // EPISODE_STEPS)
        actor.save(evaluated_path(self.out, transitions))
        return {"episodes": transitions / EPISODE_STEPS,
                "swingup_time": evaluate_cartpole_actor(actor, self.config.env.plant)}  # fmt: skip

    def evaluated(self, row: Mapping[str, float], evaluations: Sequence[Mapping[str, float]]) -> None:
        if self.log is not None:
            self.log(f"[{time.strftime('%H:%M:%S')}] {self.title}: episode {int(row['transitions']) // EPISODE_STEPS}, "
                     f"swing-up {row['swingup_time']:.2f} s, mean return {row['mean_episode_return']:.1f}")  # fmt: skip
        if len(evaluations) % 10 == 0:
            _plot_curve(evaluations, self.out / "learning_curve.png", self.title)

    def save(self, model: Any, transitions: int) -> None:
        path = policy_path(self.out, transitions)
        export_rl_actor(model, self.config, transitions=transitions, episodes=transitions // EPISODE_STEPS).save(path)
        model.save(path.with_suffix(".zip"))

    def finish(self, model: Any, evaluations: Sequence[Mapping[str, float]], *, trained: bool) -> None:
        if trained:
            _plot_curve(evaluations, self.out / "learning_curve.png", self.title)


def train_rl(
    config: RLConfig,
    out_dir: str | os.PathLike[str],
    *,
    resume: bool = False,
    progress_bar: bool = True,
    command: str | None = None,
    log: Any = print,
) -> Path:
    """Train (or continue training) SAC or TD3 on the cart-pole (`workbench.training.rl.train`); returns the run
    directory.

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
    out = Path(out_dir)
    side = _CartPoleSide(config, out, log)
    return rl.train(_loop_config(config), side, out, resume=resume, progress_bar=progress_bar, command=command)
