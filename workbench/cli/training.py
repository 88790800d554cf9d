"""The command line's training, fine-tuning and shipping commands (``workbench train``, ``workbench finetune``,
``workbench ship``): the learning pipelines of `workbench.training`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from workbench.cli.common import (
    AddressOpt,
    SystemOpt,
    app,
    err,
    invocation,
    out,
    progress_display,
    ray_backend,
    user_errors,
)
from workbench.errors import WorkbenchError
from workbench.models.systems import DOUBLE_PENDULUM, get_system

train_app = typer.Typer(
    no_args_is_help=True, help="Training pipelines (long runs: use --resume after an interruption)."
)
app.add_typer(train_app, name="train")


@train_app.command("sac")
def train_sac_command(
    system: SystemOpt,
    timesteps: Annotated[int, typer.Option(help="total environment transitions")] = 5_000_000,
    n_envs: Annotated[int, typer.Option(help="environments stepped as one batch")] = 32,
    seed: Annotated[int, typer.Option(help="seed of SAC and of the environments")] = 0,
    out: Annotated[Path, typer.Option(help="output directory (checkpoints, evaluations, best policy)")] = Path(
        "runs/sac"
    ),
    resume: Annotated[bool, typer.Option(help="continue the run in --out from its last checkpoint")] = False,
    learning_rate: Annotated[float, typer.Option(help="Adam learning rate")] = 1e-3,
    gamma: Annotated[float, typer.Option(help="discount factor per 0.01 s control step")] = 0.99,
    gradient_steps: Annotated[int, typer.Option(help="gradient steps per vector step of n-envs transitions")] = 1,
    net_arch: Annotated[str, typer.Option(help="hidden layers, e.g. 256,256")] = "256,256",
    features: Annotated[
        str,
        typer.Option(
            help="network input: raw (the spec observation) | trig (its cos/sin, no seam at q2=0) | trig10 (trig with "
            "velocities in units of 10 rad/s)"
        ),
    ] = "raw",
    target_entropy: Annotated[
        float | None, typer.Option(help="SAC entropy target (default: SB3's -1 for one action)")
    ] = None,
    reset_near_top: Annotated[float, typer.Option(help="fraction of episodes starting near the upright")] = 0.0,
    reset_random: Annotated[
        float, typer.Option(help="fraction of episodes starting at a random state (angles uniform, velocities 2 rad/s)")
    ] = 0.0,
    init_from: Annotated[
        Path | None, typer.Option(help="start a new run from this SAC zip's networks (e.g. a balancing run's)")
    ] = None,
    terminate_on_fall: Annotated[
        bool, typer.Option(help="end an episode (reward -1) when the end effector drops below the reward's line")
    ] = False,
    top_noise: Annotated[
        str, typer.Option(help="std of the near-upright starts: q1,q2 [rad], dq1,dq2 [rad/s]")
    ] = "0.2,0.2,0.5,0.5",
    randomize_model: Annotated[
        float, typer.Option(help="probability of an episode with one model parameter changed (robustness grid values)")
    ] = 0.0,
    randomize_velocity_noise: Annotated[
        float, typer.Option(help="largest std of the observed velocities' noise per episode [rad/s] (grid: 0.5)")
    ] = 0.0,
    randomize_delay: Annotated[
        float, typer.Option(help="largest observation delay per episode [s] (grid: 0.04)")
    ] = 0.0,
    randomize_perturbation: Annotated[
        float, typer.Option(help="probability of an episode with the v2 protocol's torque pulses")
    ] = 0.0,
    learning_starts: Annotated[int, typer.Option(help="transitions before the first gradient step")] = 10_000,
    eval_every: Annotated[int, typer.Option(help="transitions between v2 evaluations")] = 200_000,
    checkpoint_every: Annotated[int, typer.Option(help="transitions between checkpoints")] = 200_000,
    threads: Annotated[int, typer.Option(help="torch threads")] = 1,
) -> None:
    """Train SAC (stable-baselines3) on the paper's surrogate reward; keeps the best v2-scoring policy."""
    with user_errors():
        from workbench.training.env import EnvConfig, Randomization
        from workbench.training.sac import SACConfig, train_sac

        try:
            arch = tuple(int(v) for v in net_arch.split(","))
        except ValueError:
            raise WorkbenchError(f"--net-arch must be comma-separated integers, got {net_arch!r}") from None
        try:
            noise = tuple(float(v) for v in top_noise.split(","))
        except ValueError:
            raise WorkbenchError(f"--top-noise must be 4 comma-separated numbers, got {top_noise!r}") from None
        if len(noise) != 4 or min(noise) < 0:
            raise WorkbenchError(f"--top-noise must be 4 non-negative numbers, got {top_noise!r}")
        pendulum = get_system(system).require_model(DOUBLE_PENDULUM).name
        config = SACConfig(
            env=EnvConfig(system=pendulum, reset_near_top=reset_near_top, top_noise=noise,
                          reset_random=reset_random, terminate_on_fall=terminate_on_fall,
                          randomize=Randomization(model=randomize_model, velocity_noise=randomize_velocity_noise,
                                                  delay=randomize_delay, perturbation=randomize_perturbation)),
            timesteps=timesteps, n_envs=n_envs, seed=seed, learning_rate=learning_rate, gradient_steps=gradient_steps,
            net_arch=arch, features=features, target_entropy=target_entropy, gamma=gamma,
            learning_starts=learning_starts, eval_every=eval_every, checkpoint_every=checkpoint_every, threads=threads,
        )  # fmt: skip
        best = train_sac(config, out, resume=resume, progress_bar=err.is_terminal, command=invocation(),
                         init_from=init_from)  # fmt: skip
    print(f"best policy: {best}")


def _parse_layers(text: str) -> tuple[int, ...]:
    """``"64,64"`` -> (64, 64); `WorkbenchError` on anything else."""
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise WorkbenchError(f"--net-arch must be comma-separated integers, got {text!r}") from None


@train_app.command("rl")
def train_rl_command(
    algorithm: Annotated[str, typer.Option(help="sac | td3")] = "sac",
    episodes: Annotated[int, typer.Option(help="episodes in all (300 transitions of 0.01 s each)")] = 1000,
    seed: Annotated[int, typer.Option(help="seed of the algorithm and of the start noise")] = 0,
    out: Annotated[Path, typer.Option(help="output directory (checkpoints, evaluations, saved policies)")] = Path(
        "runs/cartpole-rl"
    ),
    resume: Annotated[bool, typer.Option(help="continue the run in --out (e.g. to more --episodes)")] = False,
    save_at: Annotated[str, typer.Option(help="episodes at which to save the policy")] = "1000,2000",
    n_envs: Annotated[int, typer.Option(help="environments stepped as one batch")] = 16,
    gradient_steps: Annotated[int, typer.Option(help="gradient steps per vector step of n-envs transitions")] = 2,
    learning_starts: Annotated[int, typer.Option(help="transitions before the first gradient step")] = 3000,
    eval_every: Annotated[int, typer.Option(help="transitions between swing-up evaluations")] = 7500,
    checkpoint_every: Annotated[int, typer.Option(help="transitions between checkpoints")] = 30_000,
    plant: Annotated[
        str | None, typer.Option(help="cart-pole parameter set to train and evaluate on (default: the nominal)")
    ] = None,
    reset_random: Annotated[float, typer.Option(help="fraction of episodes starting at a random state")] = 0.0,
    gamma: Annotated[float, typer.Option(help="discount per 0.01 s step")] = 0.99,
    net_arch: Annotated[str, typer.Option(help="hidden layers of actor and critics, e.g. 64,64")] = "64,64",
) -> None:
    """Train SAC or TD3 on the cart-pole swing-up (the paper's tip reward); saves the policy at --save-at."""
    with user_errors():
        from workbench.statistics import parse_seeds
        from workbench.training.cartpole_env import CartPoleEnvConfig
        from workbench.training.cartpole_rl import EPISODE_STEPS, RLConfig, train_rl

        config = RLConfig(
            algorithm=algorithm, timesteps=episodes * EPISODE_STEPS, seed=seed, n_envs=n_envs,  # type: ignore[arg-type]
            gradient_steps=gradient_steps, learning_starts=learning_starts, eval_every=eval_every,
            checkpoint_every=checkpoint_every, gamma=gamma, net_arch=_parse_layers(net_arch),
            env=CartPoleEnvConfig(plant=plant, reset_random=reset_random),
            save_at=tuple(e * EPISODE_STEPS for e in parse_seeds(save_at, "episodes")),
        )  # fmt: skip
        run = train_rl(config, out, resume=resume, progress_bar=err.is_terminal, command=invocation())
    print(f"run: {run}")


@train_app.command("cartpole-paper")
def train_cartpole_paper_command(
    out: Annotated[Path, typer.Option(help="experiment directory")] = Path("runs/cartpole-paper"),
    seeds: Annotated[str, typer.Option(help="seeds, e.g. 0-4 or 0,2,5")] = "0-4",
    algorithms: Annotated[str, typer.Option(help="comma-separated: sac, td3")] = "sac,td3",
    workers: Annotated[int, typer.Option(help="agents trained at once, one process each")] = 1,
    resume: Annotated[bool, typer.Option(help="continue the experiment in --out where it stopped")] = False,
    stages: Annotated[str, typer.Option(help="stages to run: rl, snes, continued (none: only the report)")] = (
        "rl,snes,continued"
    ),
    generations: Annotated[int, typer.Option(help="SNES generations")] = 100,
    popsize: Annotated[int, typer.Option(help="SNES population")] = 40,
    sigma: Annotated[float, typer.Option(help="SNES initial standard deviation")] = 0.02,
    objective: Annotated[
        str, typer.Option(help="SNES fitness: performance (minus the swing-up time) | tiebreak (ties by distance)")
    ] = "performance",
    snes_episode: Annotated[int, typer.Option(help="episode of the policy SNES starts from")] = 1000,
    final_episode: Annotated[int, typer.Option(help="episode the continued RL ends at")] = 2000,
    n_envs: Annotated[int, typer.Option(help="RL environments stepped as one batch")] = 16,
    gradient_steps: Annotated[int, typer.Option(help="RL gradient steps per vector step")] = 2,
    learning_starts: Annotated[int, typer.Option(help="RL transitions before the first gradient step")] = 3000,
    eval_every: Annotated[int, typer.Option(help="RL transitions between swing-up evaluations")] = 7500,
    plant: Annotated[
        str | None, typer.Option(help="cart-pole parameter set of every stage (default: the nominal plant)")
    ] = None,
    reset_random: Annotated[float, typer.Option(help="fraction of RL episodes starting at a random state")] = 0.0,
    gamma: Annotated[float, typer.Option(help="RL discount per 0.01 s step")] = 0.99,
    rl_policy: Annotated[
        str, typer.Option(help="RL policy at an episode: last (trained to it) | best (best evaluated up to it)")
    ] = "last",
    report: Annotated[Path | None, typer.Option(help="write table.md, table.json, figure.png here afterwards")] = None,
    ship: Annotated[
        Path | None, typer.Option(help="afterwards copy the best SNES actors and their episode-1000 actors here")
    ] = None,
) -> None:
    """The EvolSAC paper's cart-pole experiment: RL to episode 1000, SNES from it, RL continued to 2000; the table."""
    with user_errors():
        from workbench.statistics import parse_seeds
        from workbench.training.cartpole_env import CartPoleEnvConfig
        from workbench.training.cartpole_paper import PaperConfig, run_experiment, ship_policies
        from workbench.training.cartpole_paper import write_report as write_paper_report
        from workbench.training.cartpole_rl import RLConfig

        rl = RLConfig(n_envs=n_envs, gradient_steps=gradient_steps, learning_starts=learning_starts,
                      eval_every=eval_every, gamma=gamma,
                      env=CartPoleEnvConfig(plant=plant, reset_random=reset_random))  # fmt: skip
        config = PaperConfig(seeds=parse_seeds(seeds), algorithms=tuple(a for a in algorithms.split(",") if a),
                             rl=rl, snes_episode=snes_episode, final_episode=final_episode, generations=generations,
                             popsize=popsize, sigma=sigma, objective=objective, rl_policy=rl_policy)  # fmt: skip
        run_experiment(config, out, workers=workers, resume=resume, stages=[s for s in stages.split(",") if s])
        if report is not None:
            print(write_paper_report(out, report)["snes_reduction"])
        if ship is not None:
            print(ship_policies(out, ship))


finetune_app = typer.Typer(no_args_is_help=True, help="Fine-tuning pipelines (use --resume after an interruption).")
app.add_typer(finetune_app, name="finetune")


@finetune_app.command("evolsac")
def finetune_evolsac_command(
    system: SystemOpt,
    from_: Annotated[
        Path | None, typer.Option("--from", help="SAC policy to start from (.zip or exported .npz)")
    ] = None,
    generations: Annotated[int, typer.Option(help="SNES generations in all")] = 100,
    popsize: Annotated[int, typer.Option(help="candidates per generation")] = 40,
    sigma: Annotated[float, typer.Option(help="initial std of the search distribution")] = 0.0075,
    objective: Annotated[str, typer.Option(help="performance | robust")] = "performance",
    parameters: Annotated[str, typer.Option(help="hidden (latent_pi, as the paper) | all")] = "hidden",
    action_noise: Annotated[
        str,
        typer.Option(
            help="std of the pre-tanh action noise; auto = the SAC policy's average std (zip), else 0.1; "
            "0 = the noiseless rollout (per-step noise hides the torque-smoothness criterion)"
        ),
    ] = "auto",
    robust_conditions: Annotated[int, typer.Option(help="grid runs in the robust objective")] = 12,
    resample_conditions: Annotated[
        bool, typer.Option(help="draw the robust objective's grid runs afresh every generation (else one fixed sample)")
    ] = False,
    seed: Annotated[int, typer.Option(help="seed of SNES, the noise and the condition sample")] = 0,
    out: Annotated[Path, typer.Option(help="output directory")] = Path("runs/evolsac"),
    resume: Annotated[bool, typer.Option(help="continue the run in --out from its checkpoint")] = False,
    threads: Annotated[int, typer.Option(help="threads simulating the population (same results)")] = 1,
    keep_every: Annotated[
        int, typer.Option(help="keep every N-th generation's centre for 'finetune select' (0: none)")
    ] = 25,
    bound: Annotated[
        float | None,
        typer.Option(help="plant torque limit in the fitness [Nm] (default: a resumed run's, else 3 as ranked)"),
    ] = None,
    backend: Annotated[
        str, typer.Option("--backend", help="local (the population batched here) or ray (a piece per Ray worker)")
    ] = "local",
    address: AddressOpt = None,
) -> None:
    """Fine-tune a SAC actor with SNES (EvoTorch) on the true v2 score; keeps the best centre."""
    with user_errors():
        ray = ray_backend(backend, address, None)
        import torch

        from workbench.training.evolsac import EvolSACConfig, finetune_evolsac, sac_action_std

        torch.set_num_threads(1)
        system = get_system(system).require_model(DOUBLE_PENDULUM).name
        stored = out / "config.json"
        if action_noise == "auto":
            if resume and stored.is_file():
                noise = float(json.loads(stored.read_text())["action_noise"])
            elif from_ is not None and from_.suffix == ".zip":
                noise = sac_action_std(from_, system)
                err.print(f"action noise: the SAC policy's average std along its trajectory, {noise:.4f}")
            else:
                noise = 0.1
        else:
            try:
                noise = float(action_noise)
            except ValueError:
                raise WorkbenchError(f"--action-noise must be a number or 'auto', got {action_noise!r}") from None
        if bound is None:
            if resume and stored.is_file():  # runs made before the option ran under 6 Nm
                bound = float(json.loads(stored.read_text()).get("plant_torque", 6.0))
            else:
                from workbench.controllers.sac import DEFAULT_TORQUE

                bound = DEFAULT_TORQUE
        config = EvolSACConfig(
            system=system, generations=generations, popsize=popsize, sigma=sigma, objective=objective,  # type: ignore[arg-type]
            parameters=parameters, action_noise=noise, robust_conditions=robust_conditions,  # type: ignore[arg-type]
            resample_conditions=resample_conditions, seed=seed, plant_torque=bound,
        )  # fmt: skip
        best = finetune_evolsac(config, from_, out, resume=resume, progress_bar=err.is_terminal, command=invocation(),
                                threads=threads, keep_every=keep_every, backend=ray)  # fmt: skip
    print(f"best policy: {best}")


@finetune_app.command("select")
def finetune_select_command(
    run: Annotated[Path, typer.Argument(help="output directory of 'finetune evolsac' or 'train sac'")],
    seed: Annotated[int, typer.Option(help="seed of the robustness grid")] = 0,
    bound: Annotated[
        float | None, typer.Option(help="plant torque limit [Nm] (default: the actor's action scale, 3)")
    ] = None,
    every: Annotated[int, typer.Option(help="score every N-th kept actor (and the last): a coarse first pass")] = 1,
    since: Annotated[
        int, typer.Option(help="only the kept actors from this generation (transitions) on, e.g. a resumption's")
    ] = 0,
) -> None:
    """Score a run's kept actors (fine-tuning centres, SAC evaluations) on the full v2 protocols (selection.csv,
    .png); names the best final score."""
    with user_errors():
        from workbench.training.selection import best_selected, run_key, select_centres

        _, key = run_key(run)
        with progress_display(lines=True) as bar:
            task = bar.add_task("kept actors", total=None)

            def step(at: int, done: int, total: int) -> None:
                label = f"{key} {at}" if at >= 0 else "done"
                bar.update(task, completed=done, total=total, description=label)

            rows = select_centres(run, seed=seed, plant_torque=bound, every=every, since=since, progress=step)
        top = best_selected(rows, key)
    table = Table(title=f"{run}: kept actors, v2 protocols (seed {seed})")
    for col in (key, "performance", "robustness", "final"):
        table.add_column(col, justify="right")
    for r in rows:
        mark = " *" if r is top else ""
        table.add_row(f"{int(r[key])}{mark}", f"{r['performance']:.4f}", f"{r['robustness']:.4f}",
                      f"{r['final']:.4f}")  # fmt: skip
    out.print(table)
    print(f"best final score: {key} {int(top[key])} ({top['final']:.4f}); "
          f"ship it with: workbench ship {run} --name NAME --{key} {int(top[key])}")  # fmt: skip


@app.command("ship")
def ship_command(
    run: Annotated[Path, typer.Argument(help="run directory of 'train sac' or 'finetune evolsac'")],
    name: Annotated[str, typer.Option(help="policy name (the registered controller): sac, evolsac or evolsac-robust")],
    command: Annotated[
        str | None, typer.Option(help="the exact command that made the run (default: its command.txt)")
    ] = None,
    note: Annotated[str | None, typer.Option(help="a status line for the top of the README")] = None,
    generation: Annotated[
        int | None, typer.Option(help="ship this kept centre of a fine-tuning run (see 'finetune select')")
    ] = None,
    transitions: Annotated[
        int | None, typer.Option(help="ship the actor a SAC run kept at this evaluation (see 'finetune select')")
    ] = None,
) -> None:
    """Copy a run's best policy into controllers/data/policies/<system>/<name>/ with its README."""
    with user_errors():
        from workbench.training.shipping import ship_run

        dest = ship_run(run, name, command=command, note=note, generation=generation, transitions=transitions)
    print(f"shipped: {dest}")
