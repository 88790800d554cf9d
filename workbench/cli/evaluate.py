"""The command line's evaluation commands: a thin layer over the public API (`workbench.api`).

Each command parses its options, calls the API (or the system's suite, `workbench.suites.base.Suite`, for what
the API hands on) and prints; a typed error of the workbench becomes one line and exit code 2.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from workbench import api
from workbench.cli.common import (
    DEFAULT_SEEDS,
    AddressOpt,
    BackendOpt,
    BoundOpt,
    ChunkOpt,
    ControllerOpt,
    KeepOpt,
    PendulumSystemOpt,
    SystemOpt,
    app,
    criteria_table,
    out,
    progress_display,
    ray_backend,
    say,
    user_errors,
    write_results,
)
from workbench.cli.common import out as stdout
from workbench.errors import ConfigError, WorkbenchError
from workbench.models.systems import SYSTEMS, System, get_system
from workbench.progress import entry_of
from workbench.suites.base import suite_of


@app.command()
def score(
    csv: Annotated[Path, typer.Argument(help="trajectory CSV in the official format (5000 rows)", metavar="CSV")],
    system: SystemOpt,
    as_json: Annotated[bool, typer.Option("--json", help="print JSON instead of a table")] = False,
) -> None:
    """Criteria and RealAI score (v2) of a trajectory in the official CSV format; the cart-pole's swing-up time
    of a CSV with its columns (time, s, theta, ds, dtheta, force)."""
    with user_errors():
        target = get_system(system)
        suite = suite_of(target)
        result = api.score(suite.read_trajectory(csv, target), target)
    _show(result.as_dict(), f"{csv} ({target.name}, {suite.name})", as_json)


def _show(values: dict[str, Any], title: str, as_json: bool) -> None:
    if as_json:
        print(json.dumps(values))
    else:
        out.print(criteria_table(title, values))


@app.command()
def simulate(
    system: SystemOpt,
    controller: ControllerOpt,
    csv: Annotated[Path | None, typer.Option(help="write the trajectory in the official CSV format")] = None,
    plot: Annotated[Path | None, typer.Option(help="write a time-series plot (PNG)")] = None,
    bound: BoundOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the criteria as JSON")] = False,
) -> None:
    """Simulate a controller under the v2 performance protocol and score it (the cart-pole: its swing-up
    protocol, the CSV with its columns, the plot of s, theta, force and the tip distance)."""
    from workbench.trajectory import write_trajectory_csv

    with user_errors():
        target = get_system(system)
        suite = suite_of(target)
        for option, path in (("--csv", csv), ("--plot", plot)):
            _check_folder(option, path)
        with progress_display() as bar:
            task = bar.add_task(f"simulating {controller}", total=round(target.horizon / target.dt))

            def step(_: str, done: int, total: int) -> None:
                bar.update(task, completed=done, total=total)

            result = api.score(controller, target, bound=bound, progress=step)
        traj = result.trajectory
        if csv is not None:
            write_trajectory_csv(traj, csv, model=target.model)
        if plot is not None:
            suite.plot_trajectory(result, plot, f"{controller} on the {target.name} ({suite.name})")
    _show(result.as_dict(), f"{controller} on the {target.name} ({suite.name})", as_json)


def _check_folder(option: str, path: Path | None) -> None:
    """A `ConfigError` when the folder an output file goes into does not exist (nothing is created)."""
    if path is not None and not path.parent.is_dir():
        raise ConfigError(f"{option} {path}: the folder {path.parent} does not exist (create it first)")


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
    bound: BoundOpt = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="write sub-scores and per-run results")] = None,
    backend: BackendOpt = "local",
    address: AddressOpt = None,
    chunk_size: ChunkOpt = None,
    keep_workers: KeepOpt = False,
    protocol: Annotated[
        str,
        typer.Option(
            help="v2: the system's robustness grid (the official 722 runs; the cart-pole's our own); combined: "
            "our combined-disturbance test (200 runs, not official, workbench.suites.v2.combined); v2-resampled: "
            "the v2 grid with every test's points drawn from the seed (ours, not official, "
            "workbench.suites.v2.resampled)"
        ),
    ] = "v2",
) -> None:
    """Run the v2 robustness grid (722 runs): sub-scores and overall robustness score; or, with ``--protocol
    combined``, our own combined-disturbance test: its success fraction; with ``--protocol v2-resampled``, our
    resampled grid (the v2 grid's points drawn from the seed)."""
    from workbench.perturbations import load_profiles
    from workbench.registry import make
    from workbench.statistics import parse_seeds

    with user_errors():
        target = get_system(system)
        suite = suite_of(target)
        suite.check_robustness(protocol, perturbations=perturbations is not None, ray=backend != "local")
        seed_list = parse_seeds(seeds) if seeds is not None else (api.check_seed(seed, "--seed"),)
        _check_folder("--json", json_out)
        if perturbations is not None and len(seed_list) > 1:
            raise WorkbenchError("--perturbations replays one set of profiles: give one --seed, not --seeds")
        profiles = load_profiles(perturbations) if perturbations is not None else None
        ray = ray_backend(backend, address, chunk_size, keep_workers)
        bound = suite.bound(controller, target, bound)
        if ray is not None:  # the workers build it (a spec they cannot build raises its typed error here)
            results = suite.robustness_on_ray(controller, target, seed_list, bound, profiles, ray, protocol)
        else:
            results = _local_robustness(make(controller, target), target, seed_list, bound, profiles,
                                        protocol)  # fmt: skip
        if json_out is not None:
            write_results(json_out, results)
    title = f"{controller} on the {target.name}: {suite.robustness_title(protocol)}, seed(s) {seeds or seed}"
    out.print(_seed_table(title, {s: r.summary() for s, r in results.items()}))
    failures = [r for res in results.values() for r in res.runs if getattr(r, "failure", None)]
    if failures:
        say(f"{len(failures)} run(s) failed in the controller, e.g.: {failures[0].failure}")


def _local_robustness(ctrl: Any, system: System, seeds: tuple[int, ...], bound: float, profiles: Any,
                      protocol: str) -> dict[int, Any]:  # fmt: skip
    """Every seed's robustness run in this process (the controller built once), with a progress bar per task."""
    results = {}
    with progress_display(lines=True) as bar:
        for s in seeds:
            tasks: dict[str, Any] = {}

            def step(task: str, done: int, total: int, tasks: dict[str, Any] = tasks, s: int = s) -> None:
                if task not in tasks:
                    tasks[task] = bar.add_task(f"seed {s}: {task}", total=total)
                bar.update(tasks[task], completed=done, total=total)

            results[s] = api.robustness(ctrl, system, seed=s, bound=bound, perturbations=profiles,
                                        progress=step, protocol=protocol)  # fmt: skip
    return results


def _seed_table(title: str, summaries: dict[int, dict[str, float]]) -> Table:
    """One row per score, one column per seed (up to ten) and the mean with its 95 % interval."""
    from workbench.statistics import mean_interval

    seed_list = list(summaries)
    table = Table(title=title)
    table.add_column("score")
    for s in seed_list if len(seed_list) <= 10 else ():
        table.add_column(f"seed {s}", justify="right")
    if len(seed_list) > 1:
        table.add_column("mean ± 95 %", justify="right")
    for name in summaries[seed_list[0]]:
        values = [summaries[s][name] for s in seed_list]
        cells = [f"{v:.4f}" for v in values] if len(seed_list) <= 10 else []
        if len(seed_list) > 1:
            interval = mean_interval(values)
            cells.append(f"{interval.mean:.4f} ± {interval.half_width:.4f}")
        table.add_row(name.replace("_", " "), *cells)
    return table


@app.command()
def trajopt(
    system: PendulumSystemOpt,
    out: Annotated[Path, typer.Option(help="trajectory CSV to write (official format with gains; .gz compresses)")],
    horizon: Annotated[
        float | None, typer.Option(help="swing-up duration [s] (default 2.0 acrobot, 2.5 pendubot)")
    ] = None,
    torque_limit: Annotated[float, typer.Option(help="torque bound of the collocation [Nm]")] = 5.0,
    intervals: Annotated[int, typer.Option(help="collocation intervals")] = 200,
) -> None:
    """Optimise a swing-up (IPOPT collocation, then iLQR on the 2 ms dynamics) and store it with its gains."""
    import time

    from workbench.controllers.swingup import SwingUpPipelineConfig, build_reference, default_trajopt
    from workbench.controllers.trajectory import write_reference_csv

    with user_errors():
        problem = default_trajopt(system)
        problem = replace(problem, torque_limit=torque_limit, intervals=intervals,
                          horizon=horizon if horizon is not None else problem.horizon)  # fmt: skip
        started = time.perf_counter()
        reference = build_reference(SwingUpPipelineConfig(system=system, trajopt=problem))
        write_reference_csv(reference, out)
    elapsed = time.perf_counter() - started
    peak = float(abs(reference.u).max())
    print(f"{out}: {reference.t.size} samples of {reference.dt} s, peak torque {peak:.3f} Nm, {elapsed:.1f} s")


@app.command("compare")
def compare_command(
    system: SystemOpt,
    controller: Annotated[
        list[str] | None, typer.Option("--controller", "-c", help="plug-in specs to rank beside the registered ones")
    ] = None,
    seeds: Annotated[
        str, typer.Option(help="robustness seeds: '0-4', '0,3,5' or '0-4,100-109' (each cached on its own)")
    ] = DEFAULT_SEEDS,
    resampled_seeds: Annotated[
        str,
        typer.Option(
            help="held-out seeds of our resampled grid (not official; acrobot and pendubot): '100-104' (make "
            "compare's) or more; each is a whole 722-run grid; 'none': no resampled columns"
        ),
    ] = "none",
    only_performance: Annotated[bool, typer.Option("--only-performance", help="skip the robustness protocol")] = False,
    published: Annotated[bool, typer.Option(help="show the official leaderboard's published rows")] = True,
    backend: BackendOpt = "local",
    address: AddressOpt = None,
    chunk_size: ChunkOpt = None,
    keep_workers: KeepOpt = False,
    out: Annotated[
        Path, typer.Option(help="report directory (make compare writes the committed boards with --out reports)")
    ] = Path(api.USER_RUNS),
    force: Annotated[bool, typer.Option("--force", help="recompute cached results")] = False,
    registered: Annotated[bool, typer.Option(help="rank the registered controllers (else only --controller)")] = True,
    suite: Annotated[
        str | None, typer.Option(help="another of the system's suites: v3 (the ICRA 2025 resets; board <system>-v3)")
    ] = None,
    name: Annotated[
        list[str] | None,
        typer.Option(
            "--name",
            help="row name of each --controller, in their order (default: the spec, a plug-in file as file.py:attr)",
        ),
    ] = None,
) -> None:
    """Rank every registered controller (and plug-ins) on the system's protocols (v2; the cart-pole's swing-up
    and our robustness grid); write the leaderboard and reports under --out (default ./workbench-runs) and
    print its key columns."""
    from workbench.registry import entry, names
    from workbench.statistics import parse_seeds

    with user_errors():
        seed_list = parse_seeds(seeds)
        none = resampled_seeds.strip().lower() in ("", "none")
        resampled = () if none else parse_seeds(resampled_seeds, "resampled seeds")
        ray = ray_backend(backend, address, chunk_size, keep_workers)
        plugins = list(controller or [])
        if name and len(name) != len(plugins):
            raise ConfigError(f"give one --name per --controller: {len(name)} --name for {len(plugins)} "
                              "--controller")  # fmt: skip
        target = get_system(system)
        chosen = suite_of(target, suite)
        own = chosen is suite_of(target)
        ranked = [n for n in names(target) if entry(n).ranked_on(chosen.key, own)]
        registered_specs = ranked if registered else []
        specs = registered_specs + plugins
        row_names: list[str | None] = [None] * len(registered_specs)
        row_names += list(name) if name else [None] * len(plugins)
        with progress_display(lines=True) as bar:
            tasks: dict[str, Any] = {}

            def report(task: str, done: int, total: int) -> None:
                spec = entry_of(task)
                if spec not in tasks:
                    tasks[spec] = bar.add_task(spec, total=total)
                bar.update(tasks[spec], description=task, completed=done, total=total)

            result = api.compare(specs, target, out=out, names=row_names, seeds=seed_list,
                                 robustness=not only_performance, force=force, progress=report, published=published,
                                 ray=ray, suite=suite, resampled_seeds=resampled)  # fmt: skip
    from workbench.leaderboard import terminal_board

    stdout.print(terminal_board(result.to_frame(), title=f"{result.leaderboard_md.parent.name} leaderboard"))
    for note in result.notes:
        say(f"note: {note}")
    print(f"computed {len(result.computed)}, reused {len(result.reused)} cached result(s)")
    print(f"full table: {result.leaderboard_md} (and .csv)")
    print(f"site: {Path(out) / 'index.html'}")


@app.command("check")
def check_command(
    system: SystemOpt,
    controller: ControllerOpt,
    bound: BoundOpt = None,
    max_ms: Annotated[
        float | None, typer.Option("--max-ms", help="fail when a call takes longer than this on average [ms]")
    ] = None,
    seed: Annotated[int, typer.Option(help="seed of the states the checks feed the controller")] = 0,
) -> None:
    """Check a controller against the contract every built-in passes; exit 1 when a check fails."""
    from workbench.check import check_controller

    with user_errors():
        report = check_controller(controller, get_system(system), bound=bound, seed=seed,
                                  max_seconds_per_call=None if max_ms is None else max_ms / 1e3)  # fmt: skip
    table = Table(title=f"{controller} on the {system}: {'PASS' if report.passed else 'FAIL'}")
    table.add_column("check")
    table.add_column("result")
    table.add_column("detail")
    for item in report.items:
        table.add_row(escape(item.name), "[green]ok[/green]" if item.passed else "[red]FAIL[/red]", escape(item.detail))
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


@app.command("site")
def site_command(
    reports: Annotated[
        Path, typer.Argument(help="the reports folder of a compare (its --out)", metavar="REPORTS")
    ] = Path(api.USER_RUNS),
    screenshot: Annotated[
        Path | None, typer.Option(help="also open it in headless Chromium, check it and save a screenshot (PNG)")
    ] = None,
) -> None:
    """Write the HTML site of a reports folder (index.html: every system's board and a page per controller)."""
    from workbench.site import browse, write_site

    with user_errors():
        if not (reports / "README.md").is_file() and not any(reports.glob("*/leaderboard.csv")):
            raise ConfigError(f"{reports} holds no compare's reports (run workbench compare --out {reports} first)")
        index = write_site(reports)
    print(f"wrote {index}")
    if screenshot is not None:
        report = browse(index, str(screenshot))
        print(json.dumps({k: v for k, v in report.items() if k != "pages"}, indent=1), f"{len(report['pages'])} pages")
