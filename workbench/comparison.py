"""`workbench compare`: run controllers through both v2 protocols, cache the results, write the reports.

Layout under ``out/<system>/``::

    leaderboard.csv, leaderboard.md        one row per entry (ours and the published ones), by mean final score
    records.json                           the records behind them (what the site reads)
    <controller>/trajectory.csv.gz         the performance run in the official format (gzip)
    <controller>/timeseries.png, robustness.png, swingup.gif, index.html
    <controller>/robustness/seed-K.json.gz the per-run results of each robustness seed
    cache/<controller>.json                the performance part and the key it was computed for
    cache/<controller>/seed-K.json         each seed's robustness part and its key
    cache/<controller>/combined-seed-0.json the success fraction of our combined-disturbance test and its key

With robustness, each controller also goes through our own combined-disturbance test
(`workbench.combined_protocol`, not official: 200 runs, seed `COMBINED_SEED`, one batch); its success fraction
is the leaderboard's ``Combined [%]`` column, beside the v2 figures and not part of the final score.

and ``out/index.html`` (`workbench.site`). Each part is reused when its key (controller spec, protocol version,
seed for a robustness or combined part, plant torque, the plug-in file's hash) is unchanged and so is every file it
depended on: the record
lists, with their hashes, the project's modules loaded when it was computed and the files opened while it was
computed (its data: trajectories, policies, ...). An edit elsewhere does not invalidate it. Records are written
atomically after each controller, so an interrupted compare resumes where it stopped; a controller that fails
gets a row with the reason and the others are still ranked.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from models.errors import ConfigError, WorkbenchError
from models.systems import CARTPOLE_SWINGUP, V2_PERFORMANCE, get_system
from models.tables import atomic_write
from workbench import registry
from workbench.distributed import RayBackend, ray_session
from workbench.leaderboard import leaderboard_frame, to_markdown
from workbench.protocols import PROTOCOL_VERSION
from workbench.provenance import provenance
from workbench.published import published_records
from workbench.registry import slug
from workbench.site import write_site

if TYPE_CHECKING:
    import pandas as pd

    from workbench.registry import ControllerSource

__all__ = ["COMBINED_SEED", "CompareResult", "compare", "controller_key", "slug"]

_ROOT = Path(__file__).resolve().parents[1]
#: Seed of the combined-disturbance test on the leaderboard (one seed: a cheap figure beside the v2 ones).
COMBINED_SEED = 0


def _hash_paths(paths: Sequence[Path]) -> str:
    h = hashlib.sha256()
    for path in sorted(paths):
        if path.is_file():
            h.update(str(path.relative_to(_ROOT) if path.is_relative_to(_ROOT) else path).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


class _Opened:
    """Paths opened while `paths` is a set (a ``sys`` audit hook, installed once and then only gated)."""

    paths: set[str] | None = None
    installed = False

    @classmethod
    def start(cls) -> None:
        if not cls.installed:

            def hook(event: str, args: tuple[Any, ...]) -> None:
                if event == "open" and cls.paths is not None and args and isinstance(args[0], (str, os.PathLike)):
                    cls.paths.add(os.path.abspath(os.fspath(args[0])))

            sys.addaudithook(hook)
            cls.installed = True
        cls.paths = set()

    @classmethod
    def stop(cls) -> set[str]:
        paths, cls.paths = cls.paths or set(), None
        return paths


#: Directories under the project whose files are outputs or environments, never dependencies.
_NOT_DEPENDENCIES = (".venv", ".cache", ".git", "reports", "out")
#: Modules loaded on the way to a compare that cannot change a result: the command line, the public API's
#: entrance, this module (and the cart-pole's, `workbench.cartpole_comparison`) and the Ray backend (they hand
#: the arguments on; what a result depends on is in its key, and Ray's results are the local ones, tested), and
#: the leaderboard, its statistics, the published rows
#: and the site (built from the stored records every time). A record that lists one of them is not stale for it.
_NOT_RESULT_MODULES = ("workbench/__init__.py", "workbench/api.py", "workbench/cli.py", "workbench/comparison.py",
                       "workbench/cartpole_comparison.py",
                       "workbench/distributed.py", "workbench/leaderboard.py", "workbench/provenance.py",
                       "workbench/published.py",
                       "workbench/site.py", "workbench/statistics.py")  # fmt: skip


def _dependencies(opened: set[str], outputs: Path) -> dict[str, str]:
    """Hashes of the project files a computed record depended on: loaded modules and opened files."""
    files = {Path(f) for f in opened}
    files |= {Path(f) for m in list(sys.modules.values()) if (f := getattr(m, "__file__", None))}
    out = outputs.resolve()
    deps = {}
    for path in files:
        path = path.resolve()
        if not path.is_file() or not path.is_relative_to(_ROOT) or path.is_relative_to(out) or path.suffix == ".pyc":
            continue
        rel = path.relative_to(_ROOT)
        if rel.parts[0] in _NOT_DEPENDENCIES or rel.as_posix() in _NOT_RESULT_MODULES:
            continue
        deps[rel.as_posix()] = hashlib.sha256(path.read_bytes()).hexdigest()
    return dict(sorted(deps.items()))


def _unchanged(deps: Any) -> bool:
    """True when every recorded dependency still has its hash (a record without the list is stale)."""
    if not isinstance(deps, dict) or not deps:
        return False
    for rel, digest in deps.items():
        if rel in _NOT_RESULT_MODULES:
            continue
        path = _ROOT / rel
        if not path.is_file() or hashlib.sha256(path.read_bytes()).hexdigest() != digest:
            return False
    return True


def controller_key(spec: str, *, system: str, seed: int | None, plant_torque: float, robustness: bool,
                   protocol: str = PROTOCOL_VERSION) -> str:  # fmt: skip
    """Cache key of a controller's result (see the module docstring; the dependencies are checked apart);
    ``protocol``: the v2 protocols' version, or `workbench.combined_protocol.PROTOCOL` for the combined part."""
    parts = {"spec": spec, "system": system, "seed": seed, "plant_torque": plant_torque, "robustness": robustness,
             "protocol": protocol}  # fmt: skip
    plugin = registry.plugin_file(spec)
    if plugin is not None and plugin.is_file():
        parts["plugin"] = _hash_paths([plugin.resolve()])
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class CompareResult:
    """What a compare produced: the records (one per controller) and the report paths.

    ``board``: the leaderboard's function of the records (the v2 one by default, the cart-pole's
    `workbench.leaderboard.cartpole_leaderboard_frame`); ``notes``: one line per entry left out and why.
    """

    records: tuple[dict[str, Any], ...]
    leaderboard_csv: Path
    leaderboard_md: Path
    computed: tuple[str, ...]
    reused: tuple[str, ...]
    published: tuple[dict[str, Any], ...] = ()
    board: Callable[[list[dict[str, Any]]], pd.DataFrame] | None = None
    notes: tuple[str, ...] = ()

    def to_frame(self) -> pd.DataFrame:
        """The leaderboard (the rows of ``leaderboard.csv``), sorted by final score, published rows included."""
        if self.board is not None:
            return self.board(list(self.records))
        return leaderboard_frame(list(self.records), published=self.published)

    def _repr_html_(self) -> str:
        columns = ["Rank", "Controller", "RealAI Score", "Overall Robustness Score", "Final Score", "Combined [%]",
                   "Status"]  # fmt: skip
        frame = self.to_frame()
        return str(frame[[c for c in columns if c in frame.columns] if self.board is None else frame.columns[:8]]
                   .to_html(index=False))  # fmt: skip


Progress = Callable[[str, str, int, int], None]


class _Built:
    """A controller built on first use, with the files its construction opened (policies, trajectories):
    every cached part that ran it depends on them."""

    def __init__(self, source: ControllerSource, system: str) -> None:
        self.source, self.system = source, system
        self.controller: Any = None
        self.opened: set[str] = set()

    def get(self) -> Any:
        if self.controller is None:
            outer = _Opened.paths
            _Opened.start()
            try:
                self.controller, _ = registry.build(self.source, self.system)
            finally:
                self.opened = _Opened.stop()
                if outer is not None:
                    _Opened.paths = outer | self.opened
        return self.controller


def _load_cached(path: Path, key: str) -> dict[str, Any] | None:
    """The stored record at ``path`` if it was made for ``key`` and none of its dependencies changed."""
    if not path.is_file():
        return None
    try:
        stored = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    return stored if stored.get("key") == key and _unchanged(stored.get("dependencies")) else None


def _computed(work: Callable[[], dict[str, Any]], built: _Built, out: Path) -> dict[str, Any]:
    """Run ``work`` and add the dependencies it had: modules loaded, files it and the controller opened."""
    _Opened.start()
    try:
        part = work()
    except BaseException:
        _Opened.stop()
        raise
    part["dependencies"] = _dependencies(_Opened.stop() | built.opened, out)
    return part


def _performance_part(built: _Built, spec: str, system: str, torque: float, folder: Path,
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


def _robustness_part(built: _Built, system: str, seed: int, torque: float, folder: Path,
                     report: Callable[[str, int, int], None] | None, remote: Callable[[], Any] | None
                     ) -> dict[str, Any]:  # fmt: skip
    """One seed's grid: run here, or collected from Ray (``remote``, from `workbench.distributed.submit_grid`)."""
    from workbench.robustness_grid import run_robustness

    platforms: tuple[str, ...] = ()
    if remote is not None:
        built.get()  # the controller's modules and files are this record's dependencies, as for a local grid
        rob = remote()
        platforms = tuple(getattr(remote, "platforms", ()))
    else:
        rob = run_robustness(built.get(), system, seed=seed, plant_torque=torque,
                             progress=(lambda test, d, t: report(f"robustness seed {seed}: {test}", d, t)) if report
                             else None)  # fmt: skip
    atomic_write(robustness_runs_path(folder, seed), gzip.compress(json.dumps(rob.to_json()).encode(), mtime=0))
    return {"seed": seed, "scores": rob.scores.as_dict(), "platforms": list(platforms)}


def _combined_part(built: _Built, system: str, torque: float, report: Callable[[str, int, int], None] | None
                   ) -> dict[str, Any]:  # fmt: skip
    """Our combined-disturbance test (`workbench.combined_protocol`) at `COMBINED_SEED`: its success fraction."""
    from workbench.combined_protocol import run_combined

    result = run_combined(built.get(), system, seed=COMBINED_SEED, plant_torque=torque,
                          progress=(lambda d, t: report("combined test", d, t)) if report else None)  # fmt: skip
    return {"seed": COMBINED_SEED, "runs": len(result.runs), "success_fraction": result.success_fraction}


def robustness_runs_path(folder: Path, seed: int) -> Path:
    """Where a controller's per-run robustness results of ``seed`` are (gzip-compressed JSON)."""
    return folder / "robustness" / f"seed-{seed}.json.gz"


def load_robustness_runs(folder: Path, seeds: Sequence[int]) -> dict[int, list[dict[str, Any]]]:
    """Per-run results of each seed that has them (`workbench.robustness_grid.RobustnessResult.to_json`)."""
    runs = {}
    for seed in seeds:
        path = robustness_runs_path(folder, seed)
        if path.is_file():
            runs[seed] = json.loads(gzip.decompress(path.read_bytes()))["runs"]
    return runs


def _named(specs: Sequence[ControllerSource]) -> dict[str, ControllerSource]:
    """Each entry under its name: a spec is its own name (given twice, run once); an object or factory goes by
    its class's or function's name, numbered when two share one."""
    named: dict[str, ControllerSource] = {}
    for source in specs:
        name = registry.label(source)
        if not isinstance(source, str):
            base, n = name, 2
            while name in named:
                name, n = f"{base}-{n}", n + 1
        named[name] = source
    return named


def _seed_cache(base: Path, spec: str, seed: int) -> Path:
    return base / "cache" / slug(spec) / f"seed-{seed}.json"


def _combined_cache(base: Path, spec: str) -> Path:
    return base / "cache" / slug(spec) / f"combined-seed-{COMBINED_SEED}.json"


@dataclass(frozen=True)
class _Job:
    """What one `compare` call asks of every controller."""

    system: str
    seeds: tuple[int, ...]
    plant_torque: float | None
    robustness: bool
    base: Path
    out: Path
    force: bool
    progress: Progress | None
    animations: bool


Remote = Mapping[tuple[str, int], Callable[[], Any]]
Record = dict[str, Any]
Names = list[str]


def _submit_grids(named: dict[str, ControllerSource], job: _Job, backend: RayBackend) -> Remote:
    """Send every grid that is not cached (specs x seeds, each in chunks) to Ray at once; objects and factories
    cannot travel as specs and run here."""
    from workbench.distributed import submit_grid

    pending = {}
    for spec, source in named.items():
        if not isinstance(source, str):
            continue
        try:
            torque = registry.plant_torque(source, job.plant_torque)
        except WorkbenchError:  # a spec that cannot be read: its row says why (`_entries`)
            continue
        for seed in job.seeds:
            key = controller_key(spec, system=job.system, seed=seed, plant_torque=torque, robustness=True)
            if job.force or _load_cached(_seed_cache(job.base, spec, seed), key) is None:
                grid = submit_grid(spec, job.system, seed=seed, plant_torque=torque, backend=backend)
                pending[(spec, seed)] = grid
    return pending


def _reused_or_computed(path: Path, key: str, work: Callable[[], dict[str, Any]], built: _Built, job: _Job,
                        cached: bool) -> tuple[dict[str, Any], bool]:  # fmt: skip
    """A cached part at ``path`` made for ``key``, or ``work``'s (stored there when ``cached``); and whether it
    was computed."""
    part = None if job.force or not cached else _load_cached(path, key)
    if part is not None:
        return part, False
    part = _computed(work, built, job.out) | {"key": key, "provenance": provenance()}
    if cached:
        atomic_write(path, json.dumps(part, indent=1))
    return part, True


def _entry(
    spec: str, source: ControllerSource, torque: float, job: _Job, remote: Remote
) -> tuple[dict[str, Any], bool]:
    """One controller's record (performance, then each seed's robustness, each reused when cached), and
    whether anything was computed. Only successes of specs are cached: a failure is retried next time."""
    from workbench.plotting import plot_robustness

    system, base, out, force, progress = job.system, job.base, job.out, job.force, job.progress

    cached = isinstance(source, str)
    folder = base / slug(spec)
    built = _Built(source, system)
    report = (lambda stage, done, total: progress(spec, stage, done, total)) if progress else None
    key = controller_key(spec, system=system, seed=None, plant_torque=torque, robustness=False)
    record: dict[str, Any] = {"controller": spec, "system": system, "protocol": PROTOCOL_VERSION,
                              "plant_torque": torque, "key": key}  # fmt: skip
    perf_cache = base / "cache" / f"{slug(spec)}.json"
    part = None if force or not cached else _load_cached(perf_cache, key)
    fresh = part is None
    if part is None:
        part = _computed(partial(_performance_part, built, spec, system, torque, folder, report, job.animations),
                         built, out)  # fmt: skip
        part |= {"key": key, "provenance": provenance()}
        if cached and "performance_failure" not in part:
            atomic_write(perf_cache, json.dumps(part, indent=1))
    record |= {k: part[k] for k in ("performance", "provenance", "dependencies") if k in part}
    if "performance_failure" in part:
        return record | {"status": "failed", "error": part["performance_failure"], "seeds": []}, True
    per_seed: dict[str, dict[str, float]] = {}
    platforms = {part["provenance"]["platform"]}
    for seed in job.seeds if job.robustness else ():
        seed_key = controller_key(spec, system=system, seed=seed, plant_torque=torque, robustness=True)
        work = partial(_robustness_part, built, system, seed, torque, folder, report, remote.get((spec, seed)))
        rob, computed = _reused_or_computed(_seed_cache(base, spec, seed), seed_key, work, built, job, cached)
        fresh |= computed
        per_seed[str(seed)] = rob["scores"]
        platforms.update(rob.get("platforms") or [rob["provenance"]["platform"]])  # Ray: the workers' platforms
    if job.robustness:
        from workbench.combined_protocol import PROTOCOL as COMBINED_PROTOCOL

        combined_key = controller_key(spec, system=system, seed=COMBINED_SEED, plant_torque=torque, robustness=True,
                                      protocol=COMBINED_PROTOCOL)  # fmt: skip
        work = partial(_combined_part, built, system, torque, report)
        combined, computed = _reused_or_computed(_combined_cache(base, spec), combined_key, work, built, job, cached)
        fresh |= computed
        platforms.add(combined["provenance"]["platform"])
        record["combined"] = {k: combined[k] for k in ("seed", "runs", "success_fraction")}
    if per_seed and (fresh or not (folder / "robustness.png").is_file()):
        plot_robustness(load_robustness_runs(folder, job.seeds), folder / "robustness.png",
                        title=f"{spec} on the {system}: robustness over {len(per_seed)} seed(s)")  # fmt: skip
    record |= {"status": "ok", "seeds": [int(s) for s in per_seed], "robustness_seeds": per_seed,
               "platforms": sorted(platforms)}  # fmt: skip
    return record, fresh


def _entries(named: dict[str, ControllerSource], job: _Job, remote: Remote) -> tuple[list[Record], Names, Names]:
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
    named = _named(specs)
    job = _Job(system, seeds, plant_torque, robustness, base, Path(out), force, progress, animations)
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
    _write_index(Path(out))
    write_site(Path(out))
    return CompareResult(tuple(records), csv_path, md_path, tuple(computed), tuple(reused), official)


def _markdown_header(system: str, seeds: Sequence[int]) -> str:
    seed_text = f"robustness over {len(seeds)} seed(s) ({_seed_text(seeds)})" if seeds else "no robustness run"
    return (
        f"# {system} leaderboard ({PROTOCOL_VERSION}, {seed_text})\n\nFinal score = mean of the RealAI performance "
        "score and the overall robustness score; robustness figures are means over the seeds with their 95 % "
        "confidence interval (Student t), ranked by the mean. `≈` marks a row whose final score is not "
        "significantly different from the next computed row's (paired t test on the shared seeds, 5 %). Rows marked "
        "`published` are the official leaderboard's (not recomputed). `Combined [%]` is our own "
        f"combined-disturbance test (not official, not in the final score): the share of its 200 runs (seed "
        f"{COMBINED_SEED}) that end balanced, every model parameter in the central quarter of its grid range at "
        "once with small noises, delay, responsiveness and one perturbation profile (`workbench robustness "
        "--protocol combined`). Generated by `workbench compare`; do not edit.\n\n"
    )


def _seed_text(seeds: Sequence[int]) -> str:
    if len(seeds) > 2 and list(seeds) == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(str(s) for s in seeds)


def _write_index(out: Path) -> None:
    lines = ["# Reports", "", "Generated by `workbench compare` (`make compare`); do not edit by hand.", ""]
    for system_dir in sorted(p for p in out.iterdir() if (p / "leaderboard.md").is_file()):
        lines.append(f"## {system_dir.name}")
        lines.append("")
        lines.append(f"- [leaderboard]({system_dir.name}/leaderboard.md) ([csv]({system_dir.name}/leaderboard.csv))")
        for folder in sorted(p for p in system_dir.iterdir() if p.is_dir() and p.name != "cache"):
            files = [f for f in ("timeseries.png", "robustness.png", "swingup.gif", "trajectory.csv.gz")
                     if (folder / f).is_file()]  # fmt: skip
            links = ", ".join(f"[{f}]({system_dir.name}/{folder.name}/{f})" for f in files)
            lines.append(f"- {folder.name}: {links}")
        lines.append("")
    atomic_write(out / "README.md", "\n".join(lines))
