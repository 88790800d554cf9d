"""The ``workbench`` command line."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from models.parameters import v2_parameters
from models.systems import CARTPOLE_SWINGUP, SYSTEMS, check_system, get_system
from workbench.errors import WorkbenchError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Optimal-control comparison workbench for the AI Olympics acrobot and pendubot (protocol v2).",
)
out = Console()
err = Console(stderr=True)

#: Robustness seeds of `workbench compare` (and so of `make compare`): 5 seeds, see the README for the cost.
DEFAULT_SEEDS = "0-4"
BackendOpt = Annotated[
    str, typer.Option("--backend", help="local (this process, batched) or ray (chunks of runs on Ray workers)")
]
AddressOpt = Annotated[
    str | None, typer.Option("--address", help="a running Ray cluster HOST:PORT or 'auto' (default: start one here)")
]
ChunkOpt = Annotated[int | None, typer.Option("--chunk-size", help="grid runs per Ray task (default: 2 per worker)")]
KeepOpt = Annotated[
    bool,
    typer.Option(help="Ray: run on a pool of workers kept on the cluster for the next call (needs --address)"),
]


def _ray_backend(backend: str, address: str | None, chunk_size: int | None, keep_workers: bool = False) -> Any:
    """The `workbench.distributed.RayBackend` of the options, or None for the local backend."""
    if backend not in ("local", "ray"):
        raise WorkbenchError(f"--backend must be 'local' or 'ray', got {backend!r}")
    if backend == "local":
        if address is not None or chunk_size is not None or keep_workers:
            raise WorkbenchError("--address, --chunk-size and --keep-workers need --backend ray")
        return None
    from workbench.distributed import RayBackend

    if keep_workers and address is None:
        raise WorkbenchError("--keep-workers needs --address (a Ray instance started here ends with the call)")
    return RayBackend(address=address, chunk_size=chunk_size, keep_workers=keep_workers)


SystemOpt = Annotated[str, typer.Option("--system", "-s", help=f"one of: {', '.join(SYSTEMS)}")]
ControllerOpt = Annotated[
    str,
    typer.Option(
        "--controller", "-c", help="registered name, package.module:attr, path/file.py:attr or a policy .npz/.zip"
    ),
]


@contextmanager
def _user_errors() -> Iterator[None]:
    """Print a workbench error (the typed errors of `workbench.errors`) as one line and exit 2, without a
    traceback. Any other exception is a bug and keeps its traceback."""
    try:
        yield
    except WorkbenchError as exc:
        err.print(f"[red]error:[/red] {exc}", highlight=False, soft_wrap=True)
        raise typer.Exit(2) from None


def _write_results(path: Path, results: dict[int, Any]) -> None:
    """``--json``: one seed's result as it is, several as ``{seed: result}``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = (
        next(iter(results.values())).to_json()
        if len(results) == 1
        else {str(s): r.to_json() for s, r in results.items()}
    )
    path.write_text(json.dumps(data, indent=1))


def _criteria_table(title: str, values: dict[str, Any]) -> Table:
    table = Table(title=title, show_header=True)
    table.add_column("criterion")
    table.add_column("value", justify="right")
    for k, v in values.items():
        table.add_row(k, f"{v:.6g}" if isinstance(v, float) else str(v))
    return table


def _invocation() -> str:
    """The command line as typed (``workbench ...``), shell-quoted."""
    import shlex
    import sys

    return shlex.join(["workbench", *sys.argv[1:]])


def _progress(*, lines: bool = False) -> Progress | LineProgress:
    """Rich bars on a terminal; elsewhere (a log file, CI) nothing, or with ``lines`` (the commands that run for
    minutes) a line per stage and every half minute."""
    if lines and not err.is_terminal:
        return LineProgress(err.file)
    return Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        TimeRemainingColumn(), console=err, disable=not err.is_terminal,
    )  # fmt: skip


class LineProgress:
    """The part of `rich.progress.Progress` the commands use, as plain lines for a stream that is no terminal.

    A task's line is written when it starts, when its description (its stage) changes, when it completes, and
    otherwise at most every ``every`` seconds: ``description  done/total (percent)  elapsed``.
    """

    def __init__(self, stream: Any, every: float = 30.0, clock: Any = None) -> None:
        import time

        self.stream, self.every = stream, every
        self._clock = clock if clock is not None else time.monotonic
        self._tasks: dict[TaskID, dict[str, Any]] = {}

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def add_task(self, description: str, total: float | None = None) -> TaskID:
        task = TaskID(len(self._tasks))
        now = self._clock()
        self._tasks[task] = {
            "description": description,
            "total": total,
            "completed": 0,
            "start": now,
            "shown": now,
            "finished": False,
        }
        self._write(task)
        return task

    def update(self, task: TaskID, *, completed: float | None = None, total: float | None = None,
               description: str | None = None) -> None:  # fmt: skip
        state = self._tasks[task]
        changed = description is not None and description != state["description"]
        state.update({k: v for k, v in (("completed", completed), ("total", total), ("description", description))
                      if v is not None})  # fmt: skip
        now = self._clock()
        done = state["total"] is not None and state["completed"] >= state["total"]
        newly_done, state["finished"] = done and not state["finished"], done
        if changed or newly_done or now - state["shown"] >= self.every:
            state["shown"] = now
            self._write(task)

    def _write(self, task: TaskID) -> None:
        state = self._tasks[task]
        total, completed = state["total"], state["completed"]
        share = f"{completed:.0f}/{total:.0f} ({100 * completed / total:.0f} %)" if total else f"{completed:.0f}"
        elapsed = self._clock() - state["start"]
        print(f"{state['description']}  {share}  {elapsed:.0f} s", file=self.stream, flush=True)


@app.command()
def score(
    csv: Annotated[Path, typer.Argument(help="trajectory CSV in the official format (5000 rows)")],
    system: SystemOpt,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON instead of a table")] = False,
) -> None:
    """Criteria and RealAI score (v2) of a trajectory in the official CSV format; the cart-pole's swing-up time
    of a CSV with its columns (time, s, theta, ds, dtheta, force)."""
    from workbench.scores import performance_criteria
    from workbench.trajectory import read_trajectory_csv

    if _is_cartpole(system):
        _show_swingup(str(csv), system, as_json, csv=None, plot=None, trajectory_csv=csv)
        return
    with _user_errors():
        params = v2_parameters(check_system(system))
        criteria = performance_criteria(read_trajectory_csv(csv), l1=params.l1, l2=params.l2)
    if as_json:
        print(json.dumps(criteria.as_dict()))
    else:
        out.print(_criteria_table(f"{csv} ({system}, ai-olympics-v2)", criteria.as_dict()))


@app.command()
def simulate(
    system: SystemOpt,
    controller: ControllerOpt,
    csv: Annotated[Path | None, typer.Option(help="write the trajectory in the official CSV format")] = None,
    plot: Annotated[Path | None, typer.Option(help="write a time-series plot (PNG)")] = None,
    plant_torque: Annotated[
        float | None, typer.Option(help="plant torque limit on the actuated joint [Nm] (default: the entry's, 6 or 3)")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the criteria as JSON")] = False,
) -> None:
    """Simulate a controller under the v2 performance protocol and score it (the cart-pole: its swing-up
    protocol, the CSV with its columns, the plot of s, theta, force and the tip distance)."""
    from workbench.protocols import run_performance
    from workbench.registry import make
    from workbench.registry import plant_torque as entry_torque
    from workbench.trajectory import write_trajectory_csv

    if _is_cartpole(system):
        _show_swingup(controller, system, as_json, csv=csv, plot=plot, force_limit=plant_torque)
        return
    with _user_errors():
        ctrl = make(controller, system)
        with _progress() as bar:
            task = bar.add_task(f"simulating {controller}", total=5000)
            result = run_performance(ctrl, system, plant_torque=entry_torque(controller, plant_torque),
                                     progress=lambda done, total: bar.update(task, completed=done))  # fmt: skip
        traj = result.trajectory
        if csv is not None:
            write_trajectory_csv(traj, csv)
        if plot is not None:
            from workbench.plotting import plot_trajectory

            plot_trajectory(traj, plot, title=f"{controller} on the {system} (ai-olympics-v2)")
        if traj.failure is not None:
            raise WorkbenchError(f"controller {controller!r} failed: {traj.failure}")
    if as_json:
        print(json.dumps(result.criteria.as_dict()))
    else:
        out.print(_criteria_table(f"{controller} on the {system} (ai-olympics-v2)", result.criteria.as_dict()))


def _is_cartpole(system: str) -> bool:
    """Whether ``system`` runs the cart-pole's protocols (an unknown name: the v2 path says so)."""
    return system in SYSTEMS and CARTPOLE_SWINGUP in get_system(system).protocols


def _show_swingup(what: str, system: str, as_json: bool, *, csv: Path | None, plot: Path | None,
                  force_limit: float | None = None, trajectory_csv: Path | None = None) -> None:  # fmt: skip
    """The cart-pole's ``score`` (a CSV) and ``simulate`` (a controller): the swing-up protocol's figures."""
    from workbench.cartpole_protocol import SWINGUP_VERSION, run_swingup, score_swingup
    from workbench.registry import make
    from workbench.trajectory import read_trajectory_csv, write_trajectory_csv

    with _user_errors():
        target = get_system(system)
        if trajectory_csv is not None:
            traj = read_trajectory_csv(trajectory_csv, n_rows=None, model=target.model)
            result = score_swingup(traj, target.nominal_parameters(force_limit), target)
        else:
            result = run_swingup(make(what, system), target, force_limit=force_limit)
        if csv is not None:
            write_trajectory_csv(result.trajectory, csv, model=target.model)
        if plot is not None:
            from workbench.plotting import plot_cartpole_trajectory

            plot_cartpole_trajectory(result.trajectory, plot, pole_length=result.pole_length,
                                     swingup_time=result.swingup_time, title=f"{what} on the {system}")  # fmt: skip
        if result.trajectory.failure is not None:
            raise WorkbenchError(f"controller {what!r} failed: {result.trajectory.failure}")
    if as_json:
        print(json.dumps(result.as_dict()))
    else:
        out.print(_criteria_table(f"{what} on the {system} ({SWINGUP_VERSION})", result.as_dict()))


def _cartpole_robustness(system: str, controller: str, seed_list: tuple[int, ...], force_limit: float | None,
                         json_out: Path | None) -> None:  # fmt: skip
    """``workbench robustness --system cartpole``: our grid's success fraction per factor, per seed."""
    from workbench.cartpole_protocol import ROBUSTNESS_VERSION, run_cartpole_robustness
    from workbench.registry import make
    from workbench.statistics import mean_interval

    with _user_errors():
        ctrl = make(controller, system)
        results = {s: run_cartpole_robustness(ctrl, system, seed=s, force_limit=force_limit) for s in seed_list}
        if json_out is not None:
            _write_results(json_out, results)
    table = Table(title=f"{controller} on the {system}: {ROBUSTNESS_VERSION} (ours, not the paper's)")
    table.add_column("factor")
    for s in seed_list if len(seed_list) <= 10 else ():
        table.add_column(f"seed {s}", justify="right")
    if len(seed_list) > 1:
        table.add_column("mean ± 95 %", justify="right")
    for name in results[seed_list[0]].scores:
        values = [results[s].scores[name] for s in seed_list]
        cells = [f"{v:.4f}" for v in values] if len(seed_list) <= 10 else []
        if len(seed_list) > 1:
            interval = mean_interval(values)
            cells.append(f"{interval.mean:.4f} ± {interval.half_width:.4f}")
        table.add_row(name, *cells)
    out.print(table)


@app.command()
def robustness(
    system: SystemOpt,
    controller: ControllerOpt,
    seed: Annotated[int, typer.Option(help="seed of the noise and of the perturbation profiles")] = 0,
    seeds: Annotated[
        str | None, typer.Option(help="several seeds ('0-9', '0,3,5'): mean and 95 % interval of each score")
    ] = None,
    perturbations: Annotated[
        Path | None, typer.Option(help="JSON with mu, sigma, amplitude (50, 2, 3) to replay instead of drawing")
    ] = None,
    plant_torque: Annotated[
        float | None, typer.Option(help="plant torque limit on the actuated joint [Nm] (default: the entry's, 6 or 3)")
    ] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="write sub-scores and per-run results")] = None,
    backend: BackendOpt = "local",
    address: AddressOpt = None,
    chunk_size: ChunkOpt = None,
    keep_workers: KeepOpt = False,
    protocol: Annotated[
        str,
        typer.Option(
            help="v2: the official 722-run grid; combined: our combined-disturbance test (200 runs, not "
            "official, workbench.combined_protocol)"
        ),
    ] = "v2",
) -> None:
    """Run the v2 robustness grid (722 runs): sub-scores and overall robustness score; or, with ``--protocol
    combined``, our own combined-disturbance test: its success fraction."""
    from workbench.perturbations import load_profiles
    from workbench.registry import make
    from workbench.registry import plant_torque as entry_torque
    from workbench.statistics import mean_interval, parse_seeds

    if protocol == "combined":
        _combined(system, controller, seed, seeds, perturbations, plant_torque, json_out, backend)
        return
    if _is_cartpole(system):
        with _user_errors():
            if protocol != "v2" or perturbations is not None or backend != "local":
                raise WorkbenchError("the cart-pole has one robustness grid of its own: drop --protocol, "
                                     "--perturbations and --backend")  # fmt: skip
            seed_list = parse_seeds(seeds) if seeds is not None else (seed,)
        _cartpole_robustness(system, controller, seed_list, plant_torque, json_out)
        return
    with _user_errors():
        if protocol != "v2":
            raise WorkbenchError(f"--protocol must be 'v2' or 'combined', got {protocol!r}")
        seed_list = parse_seeds(seeds) if seeds is not None else (seed,)
        if perturbations is not None and len(seed_list) > 1:
            raise WorkbenchError("--perturbations replays one set of profiles: give one --seed, not --seeds")
        profiles = load_profiles(perturbations) if perturbations is not None else None
        ray = _ray_backend(backend, address, chunk_size, keep_workers)
        torque = entry_torque(controller, plant_torque)
        if ray is not None:  # the workers build it (a spec they cannot build raises its typed error here)
            results = _ray_grids(controller, system, seed_list, torque, profiles, ray)
        else:
            results = _local_grids(make(controller, system), system, seed_list, torque, profiles)
        if json_out is not None:
            _write_results(json_out, results)
    names = list(results[seed_list[0]].scores.as_dict())
    table = Table(title=f"{controller} on the {system}: robustness (ai-olympics-v2, seed(s) {seeds or seed})")
    table.add_column("test")
    for s in seed_list if len(seed_list) <= 10 else ():
        table.add_column(f"seed {s}", justify="right")
    if len(seed_list) > 1:
        table.add_column("mean ± 95 %", justify="right")
    for name in names:
        values = [results[s].scores.as_dict()[name] for s in seed_list]
        cells = [f"{v:.4f}" for v in values] if len(seed_list) <= 10 else []
        if len(seed_list) > 1:
            interval = mean_interval(values)
            cells.append(f"{interval.mean:.4f} ± {interval.half_width:.4f}")
        table.add_row(name, *cells)
    out.print(table)
    failures = [r for res in results.values() for r in res.runs if r.failure]
    if failures:
        err.print(f"{len(failures)} run(s) failed in the controller, e.g.: {failures[0].failure}", highlight=False)


def _combined(system: str, controller: str, seed: int, seeds: str | None, perturbations: Path | None,
              plant_torque: float | None, json_out: Path | None, backend: str) -> None:  # fmt: skip
    """``workbench robustness --protocol combined``: the success fraction per seed (and its interval)."""
    from workbench.combined_protocol import PROTOCOL, run_combined
    from workbench.registry import make
    from workbench.registry import plant_torque as entry_torque
    from workbench.statistics import mean_interval, parse_seeds

    with _user_errors():
        if perturbations is not None:
            raise WorkbenchError("--perturbations replays v2 grid profiles; the combined test draws its own")
        if backend != "local":
            raise WorkbenchError("the combined test runs locally (one batch of 200 runs); drop --backend")
        seed_list = parse_seeds(seeds) if seeds is not None else (seed,)
        torque = entry_torque(controller, plant_torque)
        ctrl = make(controller, system)
        results = {}
        with _progress(lines=True) as bar:
            for s in seed_list:
                task = bar.add_task(f"seed {s}: combined", total=5000)

                def report(done: int, total: int, task: Any = task) -> None:
                    bar.update(task, completed=done, total=total)

                results[s] = run_combined(ctrl, system, seed=s, plant_torque=torque, progress=report)
        if json_out is not None:
            _write_results(json_out, results)
    table = Table(title=f"{controller} on the {system}: {PROTOCOL} (ours, not official; seed(s) {seeds or seed})")
    table.add_column("seed")
    table.add_column("success fraction", justify="right")
    for s, r in results.items():
        table.add_row(str(s), f"{r.success_fraction:.3f}")
    if len(seed_list) > 1:
        interval = mean_interval([r.success_fraction for r in results.values()])
        table.add_row("mean ± 95 %", f"{interval.mean:.3f} ± {interval.half_width:.3f}")
    out.print(table)


def _local_grids(ctrl: Any, system: str, seeds: tuple[int, ...], torque: float, profiles: Any) -> dict:
    """Every seed's grid in this process, with a progress bar per test."""
    from workbench.robustness_grid import TESTS, run_robustness

    results = {}
    with _progress(lines=True) as bar:
        for s in seeds:
            tasks = {t: bar.add_task(f"seed {s}: {t}", total=5000) for t in TESTS}

            def step(test: str, done: int, total: int, tasks: dict[str, Any] = tasks) -> None:
                bar.update(tasks[test], completed=done, total=total)

            results[s] = run_robustness(ctrl, system, seed=s, perturbations=profiles, plant_torque=torque,
                                        progress=step)  # fmt: skip
    return results


def _ray_grids(
    spec: str, system: str, seeds: tuple[int, ...], torque: float, profiles: Any, ray: Any
) -> dict[int, Any]:
    """Every seed's grid sent to Ray at once, then collected."""
    from workbench.distributed import ray_session, submit_grid

    with ray_session(ray):
        pending = {s: submit_grid(spec, system, seed=s, plant_torque=torque, backend=ray, perturbations=profiles)
                   for s in seeds}  # fmt: skip
        return {s: result() for s, result in pending.items()}


@app.command()
def trajopt(
    system: SystemOpt,
    out: Annotated[Path, typer.Option(help="trajectory CSV to write (official format with gains; .gz compresses)")],
    horizon: Annotated[
        float | None, typer.Option(help="swing-up duration [s] (default 2.0 acrobot, 2.5 pendubot)")
    ] = None,
    torque_limit: Annotated[float, typer.Option(help="torque bound of the collocation [Nm]")] = 5.0,
    intervals: Annotated[int, typer.Option(help="collocation intervals")] = 200,
) -> None:
    """Optimise a swing-up (IPOPT collocation, then iLQR on the 2 ms dynamics) and store it with its gains."""
    import time

    from controllers.swingup import SwingUpPipelineConfig, build_reference, default_trajopt
    from controllers.trajectory import write_reference_csv

    with _user_errors():
        problem = default_trajopt(check_system(system))
        problem = replace(problem, torque_limit=torque_limit, intervals=intervals,
                          horizon=horizon if horizon is not None else problem.horizon)  # fmt: skip
        started = time.perf_counter()
        reference = build_reference(SwingUpPipelineConfig(system=system, trajopt=problem))
        write_reference_csv(reference, out)
    elapsed = time.perf_counter() - started
    peak = float(abs(reference.u).max())
    print(f"{out}: {reference.t.size} samples of {reference.dt} s, peak torque {peak:.3f} Nm, {elapsed:.1f} s")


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
    with _user_errors():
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
        config = SACConfig(
            env=EnvConfig(system=check_system(system), reset_near_top=reset_near_top, top_noise=noise,
                          reset_random=reset_random, terminate_on_fall=terminate_on_fall,
                          randomize=Randomization(model=randomize_model, velocity_noise=randomize_velocity_noise,
                                                  delay=randomize_delay, perturbation=randomize_perturbation)),
            timesteps=timesteps, n_envs=n_envs, seed=seed, learning_rate=learning_rate, gradient_steps=gradient_steps,
            net_arch=arch, features=features, target_entropy=target_entropy, gamma=gamma,
            learning_starts=learning_starts, eval_every=eval_every, checkpoint_every=checkpoint_every, threads=threads,
        )  # fmt: skip
        best = train_sac(config, out, resume=resume, progress_bar=err.is_terminal, command=_invocation(),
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
    with _user_errors():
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
        run = train_rl(config, out, resume=resume, progress_bar=err.is_terminal, command=_invocation())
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
    report: Annotated[Path | None, typer.Option(help="write table.md, table.json, figure.png here afterwards")] = None,
    ship: Annotated[
        Path | None, typer.Option(help="afterwards copy the best SNES actors and their episode-1000 actors here")
    ] = None,
) -> None:
    """The EvolSAC paper's cart-pole experiment: RL to episode 1000, SNES from it, RL continued to 2000; the table."""
    with _user_errors():
        from workbench.statistics import parse_seeds
        from workbench.training.cartpole_env import CartPoleEnvConfig
        from workbench.training.cartpole_paper import PaperConfig, run_experiment, ship_policies
        from workbench.training.cartpole_paper import write_report as write_paper_report
        from workbench.training.cartpole_rl import RLConfig

        rl = RLConfig(n_envs=n_envs, gradient_steps=gradient_steps, learning_starts=learning_starts,
                      eval_every=eval_every, env=CartPoleEnvConfig(plant=plant, reset_random=reset_random))  # fmt: skip
        config = PaperConfig(seeds=parse_seeds(seeds), algorithms=tuple(a for a in algorithms.split(",") if a),
                             rl=rl, snes_episode=snes_episode, final_episode=final_episode, generations=generations,
                             popsize=popsize, sigma=sigma, objective=objective)  # fmt: skip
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
    plant_torque: Annotated[
        float | None,
        typer.Option(help="plant torque limit in the fitness [Nm] (default: a resumed run's, else 3 as ranked)"),
    ] = None,
    backend: Annotated[
        str, typer.Option("--backend", help="local (the population batched here) or ray (a piece per Ray worker)")
    ] = "local",
    address: AddressOpt = None,
) -> None:
    """Fine-tune a SAC actor with SNES (EvoTorch) on the true v2 score; keeps the best centre."""
    with _user_errors():
        ray = _ray_backend(backend, address, None)
        import torch

        from workbench.training.evolsac import EvolSACConfig, finetune_evolsac, sac_action_std

        torch.set_num_threads(1)
        system = check_system(system)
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
        if plant_torque is None:
            if resume and stored.is_file():  # runs made before the option ran under 6 Nm
                plant_torque = float(json.loads(stored.read_text()).get("plant_torque", 6.0))
            else:
                from controllers.sac import DEFAULT_TORQUE

                plant_torque = DEFAULT_TORQUE
        config = EvolSACConfig(
            system=system, generations=generations, popsize=popsize, sigma=sigma, objective=objective,  # type: ignore[arg-type]
            parameters=parameters, action_noise=noise, robust_conditions=robust_conditions,  # type: ignore[arg-type]
            resample_conditions=resample_conditions, seed=seed, plant_torque=plant_torque,
        )  # fmt: skip
        best = finetune_evolsac(config, from_, out, resume=resume, progress_bar=err.is_terminal, command=_invocation(),
                                threads=threads, keep_every=keep_every, backend=ray)  # fmt: skip
    print(f"best policy: {best}")


@finetune_app.command("select")
def finetune_select_command(
    run: Annotated[Path, typer.Argument(help="output directory of 'finetune evolsac' or 'train sac'")],
    seed: Annotated[int, typer.Option(help="seed of the robustness grid")] = 0,
    plant_torque: Annotated[
        float | None, typer.Option(help="plant torque limit [Nm] (default: the actor's action scale, 3)")
    ] = None,
    every: Annotated[int, typer.Option(help="score every N-th kept actor (and the last): a coarse first pass")] = 1,
    since: Annotated[
        int, typer.Option(help="only the kept actors from this generation (transitions) on, e.g. a resumption's")
    ] = 0,
) -> None:
    """Score a run's kept actors (fine-tuning centres, SAC evaluations) on the full v2 protocols (selection.csv,
    .png); names the best final score."""
    with _user_errors():
        from workbench.training.selection import best_selected, run_key, select_centres

        _, key = run_key(run)
        with _progress(lines=True) as bar:
            task = bar.add_task("kept actors", total=None)

            def step(at: int, done: int, total: int) -> None:
                label = f"{key} {at}" if at >= 0 else "done"
                bar.update(task, completed=done, total=total, description=label)

            rows = select_centres(run, seed=seed, plant_torque=plant_torque, every=every, since=since, progress=step)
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
    with _user_errors():
        from workbench.training.shipping import ship_run

        dest = ship_run(run, name, command=command, note=note, generation=generation, transitions=transitions)
    print(f"shipped: {dest}")


@app.command("compare")
def compare_command(
    system: SystemOpt,
    controller: Annotated[
        list[str] | None, typer.Option("--controller", "-c", help="plug-in specs to rank beside the registered ones")
    ] = None,
    seeds: Annotated[
        str, typer.Option(help="robustness seeds: '0-4', '0,3,5' or '0-4,100-109' (each cached on its own)")
    ] = DEFAULT_SEEDS,
    only_performance: Annotated[bool, typer.Option(help="skip the robustness protocol")] = False,
    published: Annotated[bool, typer.Option(help="show the official leaderboard's published rows")] = True,
    backend: BackendOpt = "local",
    address: AddressOpt = None,
    chunk_size: ChunkOpt = None,
    keep_workers: KeepOpt = False,
    out: Annotated[Path, typer.Option(help="report directory")] = Path("reports"),
    force: Annotated[bool, typer.Option(help="recompute cached results")] = False,
    registered: Annotated[bool, typer.Option(help="rank the registered controllers (else only --controller)")] = True,
) -> None:
    """Rank every registered controller (and plug-ins) on the system's protocols (v2; the cart-pole's swing-up
    and our robustness grid); write leaderboard and reports."""
    from workbench.comparison import compare
    from workbench.registry import names
    from workbench.statistics import parse_seeds

    with _user_errors():
        seed_list = parse_seeds(seeds)
        ray = _ray_backend(backend, address, chunk_size, keep_workers)
        specs = (names(get_system(system).name) if registered else []) + list(controller or [])
        with _progress(lines=True) as bar:
            tasks: dict[str, Any] = {}

            def report(spec: str, stage: str, done: int, total: int) -> None:
                if spec not in tasks:
                    tasks[spec] = bar.add_task(spec, total=total)
                bar.update(tasks[spec], description=f"{spec}: {stage}", completed=done, total=total)

            result = compare(system, specs, out=out, seeds=seed_list, robustness=not only_performance, force=force,
                             progress=report, published=published, ray=ray)  # fmt: skip
    out_console = result.leaderboard_md.read_text()
    print(out_console)
    for note in result.notes:
        err.print(f"note: {note}", highlight=False, soft_wrap=True)
    print(f"computed {len(result.computed)}, reused {len(result.reused)} cached result(s); "
          f"reports in {result.leaderboard_md.parent}")  # fmt: skip


@app.command("check")
def check_command(
    system: SystemOpt,
    controller: ControllerOpt,
    plant_torque: Annotated[
        float | None, typer.Option(help="plant torque limit on the actuated joint [Nm] (default: the entry's, 6 or 3)")
    ] = None,
    max_ms: Annotated[
        float | None, typer.Option("--max-ms", help="fail when a call takes longer than this on average [ms]")
    ] = None,
    seed: Annotated[int, typer.Option(help="seed of the states the checks feed the controller")] = 0,
) -> None:
    """Check a controller against the contract every built-in passes; exit 1 when a check fails."""
    from workbench.check import check_controller

    with _user_errors():
        report = check_controller(controller, system, plant_torque=plant_torque, seed=seed,
                                  max_seconds_per_call=None if max_ms is None else max_ms / 1e3)  # fmt: skip
    table = Table(title=f"{controller} on the {system}: {'PASS' if report.passed else 'FAIL'}")
    table.add_column("check")
    table.add_column("result")
    table.add_column("detail")
    for item in report.items:
        table.add_row(item.name, "[green]ok[/green]" if item.passed else "[red]FAIL[/red]", item.detail)
    out.print(table)
    if not report.passed:
        raise typer.Exit(1)


@app.command("list")
def list_controllers() -> None:
    """Systems and registered controllers."""
    from workbench.registry import missing_files, registered

    out.print("systems: " + "; ".join(f"{s.name} ({', '.join(s.protocols)})" for s in SYSTEMS.values()))
    table = Table(title="registered controllers")
    table.add_column("name")
    table.add_column("systems")
    table.add_column("description")
    for e in registered():
        missing = missing_files(e.name)
        waiting = f" [yellow](waiting for {', '.join(missing)})[/yellow]" if missing else ""
        table.add_row(e.name, ", ".join(e.systems), e.description + waiting)
    out.print(table)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
