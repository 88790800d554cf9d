"""`workbench compare`: run controllers through both v2 protocols, cache the results, write the reports.

Layout under ``out/<system>/``::

    leaderboard.csv, leaderboard.md        one row per entry (ours and the published ones), by mean final score
    records.json                           the records behind them (what the site reads)
    <controller>/trajectory.csv.gz         the performance run in the official format (gzip)
    <controller>/timeseries.png, robustness.png, swingup.gif, index.html
    <controller>/robustness/seed-K.json.gz the per-run results of each robustness seed
    cache/<controller>.json                the performance part and the key it was computed for
    cache/<controller>/unseeded-tests.json the runs of the grid's tests that draw nothing from the seed (model,
                                           responsiveness, delay): run once, merged into every seed's grid
    cache/<controller>/seed-K.json         each seed's robustness part (its seeded tests) and its key
    cache/<controller>/combined-seed-0.json the success fraction of our combined-disturbance test and its key

With robustness, each controller also goes through our own combined-disturbance test
(`workbench.combined_protocol`, not official: 200 runs, seed `COMBINED_SEED`, one batch); its success fraction
is the leaderboard's ``Combined [%]`` column, beside the v2 figures and not part of the final score.

The site is ``out/index.html`` (`workbench.site`). Each part is reused when its key (controller spec and registration,
protocol version, seed for a robustness or combined part, plant torque, the plug-in file's hash) is unchanged and
so is every file it depended on: the import closure of the entry's module and of the protocol's, and the files
opened while it was computed (its data: trajectories, policies, ...); see `workbench.record_cache`. An edit
elsewhere does not invalidate it. Records are written atomically after each controller, so an interrupted
compare resumes where it stopped; a controller that fails gets a row with the reason and the others are still
ranked.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import os
from collections.abc import Callable, Mapping, Sequence
from contextlib import nullcontext
from dataclasses import asdict
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench import registry
from workbench.compare_base import (
    CompareJob,
    CompareResult,
    Progress,
    load_robustness_runs,
    named_sources,
    robustness_runs_path,
    seed_text,
    write_index,
)
from workbench.distributed import RayBackend, ray_session
from workbench.leaderboard import leaderboard_frame, to_markdown
from workbench.models.errors import ConfigError, WorkbenchError
from workbench.models.systems import CARTPOLE_SWINGUP, V2_PERFORMANCE, get_system
from workbench.models.tables import atomic_write
from workbench.protocols import PROTOCOL_VERSION
from workbench.published import published_records
from workbench.record_cache import (
    Built,
    controller_key,
    load_cached,
    seed_cache,
)
from workbench.registry import slug
from workbench.site import write_site

if TYPE_CHECKING:
    from workbench.registry import ControllerSource

__all__ = ["COMBINED_SEED", "CompareResult", "compare", "controller_key", "load_robustness_runs", "slug"]

#: Seed of the combined-disturbance test on the leaderboard (one seed: a cheap figure beside the v2 ones).
COMBINED_SEED = 0


#: The modules that run each part: the roots of its import closure beside the controller's (`record_cache`).
_PERFORMANCE_CODE = ("workbench.protocols", "workbench.trajectory", "workbench.plotting")
_GRID_CODE = ("workbench.robustness_grid",)
_COMBINED_CODE = ("workbench.combined_protocol",)
#: Protocol names in the keys of the unseeded tests' part and of one seed's part (its seeded tests).
_UNSEEDED_PART = f"{PROTOCOL_VERSION}/unseeded-tests"
_SEED_PART = f"{PROTOCOL_VERSION}/seeded-tests"


def _performance_part(built: Built, spec: str, system: str, torque: float, folder: Path,
                      report: Callable[[str, int, int], None] | None, animations: bool) -> dict[str, Any]:  # fmt: skip
    from workbench.plotting import animate_trajectory, plot_trajectory
    from workbench.protocols import run_performance
    from workbench.trajectory import write_trajectory_csv

    perf = run_performance(built.get(), system, plant_torque=torque,
                           progress=(lambda d, t: report("performance", d, t)) if report else None)  # fmt: skip
    traj = perf.trajectory
    write_trajectory_csv(traj, folder / "trajectory.csv.gz")  # the official CSV, gzip-compressed
    plot_trajectory(traj, folder / "timeseries.png", title=f"{spec} on the {system} ({PROTOCOL_VERSION})")
    if animations:
        animate_trajectory(traj, folder / "swingup.gif", title=f"{spec} ({system})")
    part: dict[str, Any] = {"performance": perf.criteria.as_dict()}
    if traj.failure is not None:
        part["performance_failure"] = traj.failure
    return part


def _grid(built: Built, system: str, seed: int, torque: float, tests: Sequence[str], stage: str,
          report: Callable[[str, int, int], None] | None, remote: Callable[[], Any] | None
          ) -> tuple[Any, list[str]]:  # fmt: skip
    """The ``tests`` of one seed's grid, run here or collected from Ray (``remote``, from
    `workbench.distributed.submit_grid`), and the platforms that ran them."""
    from workbench.robustness_grid import run_robustness

    if remote is not None:
        built.get()  # the controller's modules and files are this part's dependencies, as for a local grid
        return remote(), list(getattr(remote, "platforms", ()))
    shown = (lambda test, d, t: report(f"{stage}: {test}", d, t)) if report else None
    return run_robustness(built.get(), system, seed=seed, plant_torque=torque, tests=tests, progress=shown), []


def _unseeded_part(built: Built, system: str, torque: float, report: Callable[[str, int, int], None] | None,
                   remote: Callable[[], Any] | None) -> dict[str, Any]:  # fmt: skip
    """The grid's tests that draw nothing from the seed (`workbench.robustness_grid.UNSEEDED_TESTS`), run once
    for every seed: their runs."""
    from workbench.robustness_grid import UNSEEDED_TESTS

    rob, platforms = _grid(built, system, 0, torque, UNSEEDED_TESTS, "robustness, unseeded tests", report, remote)
    return {"runs": _columns([asdict(r) for r in rob.runs]), "platforms": platforms}


def _columns(rows: Sequence[dict[str, Any]]) -> dict[str, list[Any]]:
    """Runs stored by column (a third of the bytes of one dict per run in the committed cache)."""
    return {k: [r[k] for r in rows] for k in rows[0]} if rows else {}


def _rows(columns: dict[str, list[Any]]) -> list[dict[str, Any]]:
    names = list(columns)
    return [dict(zip(names, values, strict=True)) for values in zip(*columns.values(), strict=True)]


def _robustness_part(built: Built, system: str, seed: int, torque: float, folder: Path, unseeded: Sequence[Any],
                     report: Callable[[str, int, int], None] | None, remote: Callable[[], Any] | None
                     ) -> dict[str, Any]:  # fmt: skip
    """One seed's grid: its seeded tests, merged with the ``unseeded`` runs (the same under every seed)."""
    from workbench.robustness_grid import SEEDED_TESTS, merge

    seeded, platforms = _grid(built, system, seed, torque, SEEDED_TESTS, f"robustness seed {seed}", report, remote)
    rob = merge(seeded, unseeded)
    atomic_write(robustness_runs_path(folder, seed), gzip.compress(json.dumps(rob.to_json()).encode(), mtime=0))
    return {"seed": seed, "scores": rob.scores.as_dict(), "platforms": platforms}


def _combined_part(built: Built, system: str, torque: float, report: Callable[[str, int, int], None] | None
                   ) -> dict[str, Any]:  # fmt: skip
    """Our combined-disturbance test (`workbench.combined_protocol`) at `COMBINED_SEED`: its success fraction."""
    from workbench.combined_protocol import run_combined

    result = run_combined(built.get(), system, seed=COMBINED_SEED, plant_torque=torque,
                          progress=(lambda d, t: report("combined test", d, t)) if report else None)  # fmt: skip
    return {"seed": COMBINED_SEED, "runs": len(result.runs), "success_fraction": result.success_fraction}


def _combined_cache(base: Path, spec: str) -> Path:
    return base / "cache" / slug(spec) / f"combined-seed-{COMBINED_SEED}.json"


def _unseeded_cache(base: Path, spec: str) -> Path:
    return base / "cache" / slug(spec) / "unseeded-tests.json"


def _unseeded_key(job: CompareJob, spec: str, torque: float) -> str:
    return job.key(spec, torque, seed=None, robustness=True, protocol=_UNSEEDED_PART)


def _seed_key(job: CompareJob, spec: str, torque: float, seed: int, unseeded: dict[str, Any]) -> str:
    """A seed's key names the unseeded runs it was merged with (their digest)."""
    digest = hashlib.sha256(json.dumps(_rows(unseeded["runs"]), sort_keys=True).encode()).hexdigest()
    return job.key(spec, torque, seed=seed, robustness=True, protocol=f"{_SEED_PART}/{digest}")


#: Ray's pending grids by (spec, seed); seed None: the spec's unseeded tests.
Remote = Mapping[tuple[str, int | None], Callable[[], Any]]
Record = dict[str, Any]
Names = list[str]


def _submit_grids(named: dict[str, ControllerSource], job: CompareJob, backend: RayBackend) -> Remote:
    """Send every grid part that is not cached (each spec's unseeded tests, and its seeded tests per seed, in
    chunks) to Ray at once; objects and factories cannot travel as specs and run here."""
    from workbench.distributed import submit_grid
    from workbench.robustness_grid import SEEDED_TESTS, UNSEEDED_TESTS

    pending: dict[tuple[str, int | None], Callable[[], Any]] = {}
    for spec, source in named.items():
        if not isinstance(source, str):
            continue
        try:
            torque = registry.plant_torque(source, job.plant_torque)
        except WorkbenchError:  # a spec that cannot be read: its row says why (`_entries`)
            continue
        unseeded = None if job.force else load_cached(_unseeded_cache(job.base, spec), _unseeded_key(job, spec, torque))
        if unseeded is None:  # new unseeded runs: every seed's key changes with them
            pending[(spec, None)] = submit_grid(spec, job.system, seed=0, plant_torque=torque, backend=backend,
                                                tests=UNSEEDED_TESTS)  # fmt: skip
        for seed in job.seeds:
            stale = unseeded is None or load_cached(seed_cache(job.base, spec, seed),
                                                    _seed_key(job, spec, torque, seed, unseeded)) is None  # fmt: skip
            if job.force or stale:
                pending[(spec, seed)] = submit_grid(spec, job.system, seed=seed, plant_torque=torque, backend=backend,
                                                    tests=SEEDED_TESTS)  # fmt: skip
    return pending


def _performance(spec: str, built: Built, torque: float, job: CompareJob, cached: bool,
                 report: Callable[[str, int, int], None] | None) -> tuple[dict[str, Any], bool]:  # fmt: skip
    """The performance part, reused or computed (a failed run is not stored: it is retried next time)."""
    key = job.key(spec, torque, seed=None, robustness=False, protocol=PROTOCOL_VERSION)
    work = partial(_performance_part, built, spec, job.system, torque, job.base / slug(spec), report, job.animations)
    return job.reuse(job.base / "cache" / f"{slug(spec)}.json", key, work, built, _PERFORMANCE_CODE, cached,
                     store_if=lambda part: "performance_failure" not in part)  # fmt: skip


def _robustness(spec: str, built: Built, torque: float, job: CompareJob, remote: Remote, cached: bool,
                report: Callable[[str, int, int], None] | None
                ) -> tuple[dict[str, dict[str, float]], set[str], bool]:  # fmt: skip
    """Each seed's robustness sub-scores (the unseeded tests run once for all), the platforms that ran them and
    whether any part was computed."""
    from workbench.robustness_grid import run_from_json

    work = partial(_unseeded_part, built, job.system, torque, report, remote.get((spec, None)))
    unseeded, fresh = job.reuse(_unseeded_cache(job.base, spec), _unseeded_key(job, spec, torque), work, built,
                                _GRID_CODE, cached)  # fmt: skip
    platforms = set(unseeded.get("platforms") or [unseeded["provenance"]["platform"]])
    runs = [run_from_json(r) for r in _rows(unseeded["runs"])]
    per_seed: dict[str, dict[str, float]] = {}
    for seed in job.seeds:
        work = partial(_robustness_part, built, job.system, seed, torque, job.base / slug(spec), runs, report,
                       remote.get((spec, seed)))  # fmt: skip
        rob, computed = job.reuse(seed_cache(job.base, spec, seed), _seed_key(job, spec, torque, seed, unseeded),
                                  work, built, _GRID_CODE, cached)  # fmt: skip
        fresh |= computed
        per_seed[str(seed)] = rob["scores"]
        platforms.update(rob.get("platforms") or [rob["provenance"]["platform"]])  # Ray: the workers' platforms
    return per_seed, platforms, fresh


def _entry(
    spec: str, source: ControllerSource, torque: float, job: CompareJob, remote: Remote
) -> tuple[dict[str, Any], bool]:
    """One controller's record (performance, then robustness, each part reused when cached), and whether
    anything was computed. Only successes of specs are cached: a failure is retried next time."""
    from workbench.plotting import plot_robustness

    cached = isinstance(source, str)
    folder = job.base / slug(spec)
    built = Built(source, job.system)
    progress = job.progress
    report = (lambda stage, done, total: progress(spec, stage, done, total)) if progress else None
    part, fresh = _performance(spec, built, torque, job, cached, report)
    record: dict[str, Any] = {"controller": spec, "system": job.system, "protocol": PROTOCOL_VERSION,
                              "plant_torque": torque, "key": part["key"]}  # fmt: skip
    record |= {k: part[k] for k in ("performance", "provenance", "dependencies") if k in part}
    if "performance_failure" in part:
        return record | {"status": "failed", "error": part["performance_failure"], "seeds": []}, True
    per_seed: dict[str, dict[str, float]] = {}
    platforms = {part["provenance"]["platform"]}
    if job.robustness:
        from workbench.combined_protocol import PROTOCOL as COMBINED_PROTOCOL

        per_seed, grid_platforms, computed = _robustness(spec, built, torque, job, remote, cached, report)
        platforms |= grid_platforms
        combined_key = job.key(spec, torque, seed=COMBINED_SEED, robustness=True, protocol=COMBINED_PROTOCOL)
        work = partial(_combined_part, built, job.system, torque, report)
        combined, computed_c = job.reuse(_combined_cache(job.base, spec), combined_key, work, built, _COMBINED_CODE,
                                         cached)  # fmt: skip
        fresh |= computed or computed_c
        platforms.add(combined["provenance"]["platform"])
        record["combined"] = {k: combined[k] for k in ("seed", "runs", "success_fraction")}
    if per_seed and (fresh or not (folder / "robustness.png").is_file()):
        plot_robustness(load_robustness_runs(folder, job.seeds), folder / "robustness.png",
                        title=f"{spec} on the {job.system}: robustness over {len(per_seed)} seed(s)")  # fmt: skip
    record |= {"status": "ok", "seeds": [int(s) for s in per_seed], "robustness_seeds": per_seed,
               "platforms": sorted(platforms)}  # fmt: skip
    return record, fresh


def _entries(named: dict[str, ControllerSource], job: CompareJob, remote: Remote) -> tuple[list[Record], Names, Names]:
    """Every controller's record, and which were computed and which reused; a failure becomes its row."""
    records: list[dict[str, Any]] = []
    computed: list[str] = []
    reused: list[str] = []
    for spec, source in named.items():
        torque = job.plant_torque
        try:
            torque = registry.plant_torque(source, job.plant_torque)
            record, fresh = _entry(spec, source, torque, job, remote)
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # noqa: BLE001 - one controller's failure becomes its row; the others go on
            record = {"controller": spec, "system": job.system, "protocol": PROTOCOL_VERSION, "plant_torque": torque,
                      "status": "failed", "error": f"{type(exc).__name__}: {exc}".splitlines()[0]}  # fmt: skip
            fresh = True
        records.append(record)
        (computed if fresh else reused).append(spec)
    return records, computed, reused


def compare(
    system: str,
    specs: Sequence[ControllerSource],
    *,
    out: str | os.PathLike[str] = "reports",
    seeds: Sequence[int] = (0,),
    plant_torque: float | None = None,
    robustness: bool = True,
    force: bool = False,
    progress: Progress | None = None,
    animations: bool = True,
    published: bool = True,
    ray: RayBackend | None = None,
) -> CompareResult:
    """Run (or reuse) every controller of ``specs`` and write the leaderboard of ``system``.

    Parameters
    ----------
    specs : sequence of str, controller objects or factories
        Specs are cached (see the module docstring); an object or a factory has no key to find it by next
        time, so it is computed on every call and its record is not cached.
    seeds : sequence of int
        Seeds of the robustness grid; each is cached on its own, so adding seeds computes only the new ones.
    robustness : bool
        Run the robustness grid under ``seeds`` and our combined-disturbance test (once, seed `COMBINED_SEED`;
        cached on its own: the ``Combined [%]`` column); False: the performance protocol only.
    plant_torque : float, optional
        Plant torque limit on the actuated joint [Nm] for every entry; None: each entry's own
        (`workbench.registry.plant_torque`: 3 Nm for the learned policies, else 6 Nm).
    progress : callable, optional
        ``progress(controller, stage, done, total)`` during the simulations.
    animations : bool
        Write the swing-up GIF of each computed controller.
    published : bool
        Add the official leaderboard's published rows (`workbench.published`), marked as such.
    ray : RayBackend, optional
        Run the robustness grids on Ray: every uncached grid of every spec and seed is sent at once, in chunks
        (`workbench.distributed`); the performance runs, and objects' grids, run here meanwhile. Same results.
    """
    if CARTPOLE_SWINGUP in get_system(system).protocols:
        from workbench.cartpole_comparison import compare_cartpole

        if ray is not None:
            raise ConfigError("the cart-pole's grid is one local batch of 84 runs: compare it without Ray")
        return compare_cartpole(system, specs, out=out, seeds=seeds, force_limit=plant_torque, robustness=robustness,
                                force=force, progress=progress, animations=animations)  # fmt: skip
    target = get_system(system)
    target.require_protocol(V2_PERFORMANCE)
    system = target.name
    if not specs:
        raise ConfigError("compare needs at least one controller")
    seeds = tuple(dict.fromkeys(int(s) for s in seeds))
    if robustness and not seeds:
        raise ConfigError("compare with robustness needs at least one seed")
    base = Path(out) / system
    named = named_sources(specs)
    job = CompareJob(system, seeds, plant_torque, robustness, base, Path(out), force, progress, animations)
    with ray_session(ray) if ray is not None else nullcontext():
        remote = _submit_grids(named, job, ray) if ray is not None and robustness else {}
        records, computed, reused = _entries(named, job, remote)
    # the published rows are ranked by their final score: beside a performance-only board they would lead it
    official = published_records(system) if published and robustness else ()
    frame = leaderboard_frame(records, published=official)
    csv_path, md_path = base / "leaderboard.csv", base / "leaderboard.md"
    atomic_write(csv_path, frame.to_csv(index=False))
    atomic_write(md_path, _markdown_header(system, seeds if robustness else ()) + to_markdown(frame))
    shown = [{k: v for k, v in r.items() if k != "dependencies"} for r in records]
    atomic_write(base / "records.json", json.dumps(shown, indent=1))
    write_index(Path(out))
    write_site(Path(out))
    return CompareResult(tuple(records), csv_path, md_path, tuple(computed), tuple(reused), official)


def _markdown_header(system: str, seeds: Sequence[int]) -> str:
    shown = f"robustness over {len(seeds)} seed(s) ({seed_text(seeds)})" if seeds else "no robustness run"
    return (
        f"# {system} leaderboard ({PROTOCOL_VERSION}, {shown})\n\nFinal score = mean of the RealAI performance "
        "score and the overall robustness score; robustness figures are means over the seeds with their 95 % "
        "confidence interval (Student t), ranked by the mean. `≈` marks a row whose final score is not "
        "significantly different from the next computed row's (paired t test on the shared seeds, 5 %). Rows marked "
        "`published` are the official leaderboard's (not recomputed). `Combined [%]` is our own "
        f"combined-disturbance test (not official, not in the final score): the share of its 200 runs (seed "
        f"{COMBINED_SEED}) that end balanced, every model parameter in the central quarter of its grid range at "
        "once with small noises, delay, responsiveness and one perturbation profile (`workbench robustness "
        "--protocol combined`). Generated by `workbench compare`; do not edit.\n\n"
    )
