"""The AI Olympics v2 suite (acrobot, pendubot): the performance protocol, the 722-run robustness grid, our
combined-disturbance test and the official leaderboard's published rows.

Layout of an entry under ``out/<system>/`` (written by `workbench.comparison.compare`)::

    <controller>/trajectory.csv.gz         the performance run in the official format (gzip)
    <controller>/timeseries.png, robustness.png, swingup.gif
    <controller>/robustness/seed-K.json.gz the per-run results of each robustness seed
    cache/<controller>.json                the performance part and the key it was computed for
    cache/<controller>/unseeded-tests.json the runs of the grid's tests that draw nothing from the seed (model,
                                           responsiveness, delay): run once, merged into every seed's grid
    cache/<controller>/seed-K.json         each seed's robustness part (its seeded tests) and its key
    cache/<controller>/combined-seed-0.json the success fraction of our combined-disturbance test and its key

With robustness, each entry also goes through our own combined-disturbance test (`workbench.suites.v2.combined`,
not official: 200 runs, seed `COMBINED_SEED`, one batch); its success fraction is the board's ``Combined [%]``
column, beside the v2 figures and not part of the final score.
"""

from __future__ import annotations

import gzip
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench import registry
from workbench.errors import ConfigError, WorkbenchError
from workbench.models.systems import System
from workbench.models.tables import atomic_write
from workbench.record_cache import Built, load_cached, seed_cache
from workbench.registry import slug
from workbench.suites.base import (
    CompareJob,
    Part,
    Record,
    Remote,
    Suite,
    load_robustness_runs,
    robustness_runs_path,
    seed_text,
)
from workbench.suites.v2.performance import PROTOCOL_VERSION

if TYPE_CHECKING:
    import pandas as pd

    from workbench.distributed import RayBackend
    from workbench.registry import ControllerSource
    from workbench.simulator import Scenario
    from workbench.suites.v2.performance import PerformanceResult
    from workbench.trajectory import Trajectory

__all__ = ["COMBINED_SEED", "SUITE", "V2Suite"]

#: Seed of the combined-disturbance test on the leaderboard (one seed: a cheap figure beside the v2 ones).
COMBINED_SEED = 0

#: The modules that run each part: the roots of its import closure beside the controller's (`record_cache`).
_PERFORMANCE_CODE = ("workbench.suites.v2.performance", "workbench.trajectory", "workbench.plotting")
_GRID_CODE = ("workbench.suites.v2.grid",)
_COMBINED_CODE = ("workbench.suites.v2.combined",)
#: Protocol names in the keys of the unseeded tests' part and of one seed's part (its seeded tests).
_UNSEEDED_PART = f"{PROTOCOL_VERSION}/unseeded-tests"
_SEED_PART = f"{PROTOCOL_VERSION}/seeded-tests"
Report = Callable[[str, int, int], None] | None


# -- the parts of a record -------------------------------------------------------------------------------------


def _performance_part(built: Built, spec: str, system: System, torque: float, folder: Path, report: Report,
                      animations: bool) -> dict[str, Any]:  # fmt: skip
    from workbench.plotting import animate_trajectory, plot_trajectory
    from workbench.suites.v2.performance import run_performance
    from workbench.trajectory import write_trajectory_csv

    perf = run_performance(built.get(), system, bound=torque,
                           progress=(lambda d, t: report("performance", d, t)) if report else None)  # fmt: skip
    traj = perf.trajectory
    write_trajectory_csv(traj, folder / "trajectory.csv.gz")  # the official CSV, gzip-compressed
    plot_trajectory(traj, folder / "timeseries.png", title=f"{spec} on the {system.name} ({PROTOCOL_VERSION})")
    if animations:
        animate_trajectory(traj, folder / "swingup.gif", title=f"{spec} ({system.name})")
    part: dict[str, Any] = {"performance": perf.criteria.as_dict()}
    if traj.failure is not None:
        part["performance_failure"] = traj.failure
    return part


def _grid(built: Built, system: System, seed: int, torque: float, tests: Sequence[str], stage: str, report: Report,
          remote: Callable[[], Any] | None) -> tuple[Any, list[str]]:  # fmt: skip
    """The ``tests`` of one seed's grid, run here or collected from Ray (``remote``, from
    `workbench.distributed.submit_grid`), and the platforms that ran them."""
    from workbench.suites.v2.grid import run_robustness

    if remote is not None:
        built.get()  # the controller's modules and files are this part's dependencies, as for a local grid
        return remote(), list(getattr(remote, "platforms", ()))
    shown = (lambda test, d, t: report(f"{stage}: {test}", d, t)) if report else None
    return run_robustness(built.get(), system, seed=seed, bound=torque, tests=tests, progress=shown), []


def _unseeded_part(built: Built, system: System, torque: float, report: Report, remote: Callable[[], Any] | None
                   ) -> dict[str, Any]:  # fmt: skip
    """The grid's tests that draw nothing from the seed (`workbench.suites.v2.grid.UNSEEDED_TESTS`), run once
    for every seed: their runs."""
    from workbench.suites.v2.grid import UNSEEDED_TESTS

    rob, platforms = _grid(built, system, 0, torque, UNSEEDED_TESTS, "robustness, unseeded tests", report, remote)
    return {"runs": _columns([asdict(r) for r in rob.runs]), "platforms": platforms}


def _columns(rows: Sequence[dict[str, Any]]) -> dict[str, list[Any]]:
    """Runs stored by column (a third of the bytes of one dict per run in the committed cache)."""
    return {k: [r[k] for r in rows] for k in rows[0]} if rows else {}


def _rows(columns: dict[str, list[Any]]) -> list[dict[str, Any]]:
    names = list(columns)
    return [dict(zip(names, values, strict=True)) for values in zip(*columns.values(), strict=True)]


def _seed_part(built: Built, system: System, seed: int, torque: float, folder: Path, unseeded: Sequence[Any],
               report: Report, remote: Callable[[], Any] | None) -> dict[str, Any]:  # fmt: skip
    """One seed's grid: its seeded tests, merged with the ``unseeded`` runs (the same under every seed)."""
    from workbench.suites.v2.grid import SEEDED_TESTS, merge

    seeded, platforms = _grid(built, system, seed, torque, SEEDED_TESTS, f"robustness seed {seed}", report, remote)
    rob = merge(seeded, unseeded)
    atomic_write(robustness_runs_path(folder, seed), gzip.compress(json.dumps(rob.to_json()).encode(), mtime=0))
    return {"seed": seed, "scores": rob.scores.as_dict(), "platforms": platforms}


def _combined_part(built: Built, system: System, torque: float, report: Report) -> dict[str, Any]:
    """Our combined-disturbance test (`workbench.suites.v2.combined`) at `COMBINED_SEED`: its success fraction."""
    from workbench.suites.v2.combined import run_combined

    result = run_combined(built.get(), system, seed=COMBINED_SEED, bound=torque,
                          progress=(lambda d, t: report("combined test", d, t)) if report else None)  # fmt: skip
    return {"seed": COMBINED_SEED, "runs": len(result.runs), "success_fraction": result.success_fraction}


def _unseeded_cache(base: Path, spec: str) -> Path:
    return base / "cache" / slug(spec) / "unseeded-tests.json"


def _unseeded_key(job: CompareJob, spec: str, torque: float) -> str:
    return job.key(spec, torque, seed=None, robustness=True, protocol=_UNSEEDED_PART)


def _seed_key(job: CompareJob, spec: str, torque: float, seed: int, unseeded: dict[str, Any]) -> str:
    """A seed's key names the unseeded runs it was merged with (their digest)."""
    digest = hashlib.sha256(json.dumps(_rows(unseeded["runs"]), sort_keys=True).encode()).hexdigest()
    return job.key(spec, torque, seed=seed, robustness=True, protocol=f"{_SEED_PART}/{digest}")


def _platforms(part: dict[str, Any]) -> list[str]:
    """The platforms that computed a part (Ray: the workers')."""
    return list(part.get("platforms") or [part["provenance"]["platform"]])


# -- the suite ---------------------------------------------------------------------------------------------------


class V2Suite(Suite):
    """The AI Olympics v2 suite: performance (10 s, RealAI score), the robustness grid (722 runs, 6 tests), our
    combined test (``combined``) and the published rows."""

    name = PROTOCOL_VERSION
    key = "v2"
    bound_label = "bound [Nm]"
    robustness_protocols = ("v2", "combined")

    # -- the API's verbs ---------------------------------------------------------------------------------------

    def bound(self, source: ControllerSource, target: System, given: float | None) -> float:
        return registry.bound_of(source, given)

    def default_scenario(self, target: System, controller: ControllerSource, bound: float | None) -> Scenario:
        from workbench.suites.v2.performance import performance_scenario

        return performance_scenario(target, registry.bound_of(controller, bound))

    def score(self, controller: Any, target: System, bound: float,
              progress: Callable[[int, int], None] | None = None) -> PerformanceResult:  # fmt: skip
        from workbench.suites.v2.performance import run_performance

        return run_performance(controller, target, bound=bound, progress=progress)

    def score_trajectory(self, trajectory: Trajectory, target: System, bound: float | None) -> PerformanceResult:
        from workbench.models.double_pendulum.parameters import v2_parameters
        from workbench.scores import performance_criteria
        from workbench.suites.v2.performance import PerformanceResult

        params = v2_parameters(target.name)
        criteria = performance_criteria(trajectory, l1=params.l1, l2=params.l2)
        return PerformanceResult(target.name, trajectory, criteria)

    def read_trajectory(self, path: Path, target: System) -> Trajectory:
        from workbench.trajectory import read_trajectory_csv

        return read_trajectory_csv(path)

    def robustness(self, controller: Any, target: System, *, protocol: str, seed: int, bound: float,
                   perturbations: Any = None, progress: Callable[[str, int, int], None] | None = None
                   ) -> Any:  # fmt: skip
        self.check_robustness(protocol, perturbations=perturbations is not None, ray=False)
        if protocol == "combined":
            from workbench.suites.v2.combined import run_combined

            shown = (lambda done, total: progress("combined", done, total)) if progress else None
            return run_combined(controller, target, seed=seed, bound=bound, progress=shown)
        from workbench.suites.v2.grid import run_robustness

        return run_robustness(controller, target, seed=seed, bound=bound, perturbations=perturbations,
                              progress=progress)  # fmt: skip

    def check_robustness(self, protocol: str, *, perturbations: bool, ray: bool) -> None:
        super().check_robustness(protocol, perturbations=perturbations, ray=ray)
        if protocol == "combined" and perturbations:
            raise ConfigError("--perturbations replays v2 grid profiles; the combined test draws its own")
        if protocol == "combined" and ray:
            raise ConfigError("the combined test runs locally (one batch of 200 runs); drop --backend")

    def robustness_title(self, protocol: str) -> str:
        if protocol == "combined":
            from workbench.suites.v2.combined import PROTOCOL

            return f"{PROTOCOL} (ours, not official)"
        return f"robustness ({PROTOCOL_VERSION})"

    def robustness_on_ray(self, spec: str, target: System, seeds: Sequence[int], bound: float, perturbations: Any,
                          backend: RayBackend) -> dict[int, Any]:  # fmt: skip
        from workbench.distributed import ray_session, submit_grid

        with ray_session(backend):
            pending = {s: submit_grid(spec, target, seed=s, bound=bound, backend=backend,
                                      perturbations=perturbations) for s in seeds}  # fmt: skip
            return {s: result() for s, result in pending.items()}

    # -- workbench compare ------------------------------------------------------------------------------------

    def submit(self, named: Mapping[str, ControllerSource], job: CompareJob, backend: RayBackend) -> Remote:
        """Send every grid part that is not cached (each spec's unseeded tests, and its seeded tests per seed, in
        chunks) to Ray at once; objects and factories cannot travel as specs and run here."""
        from workbench.distributed import submit_grid
        from workbench.suites.v2.grid import SEEDED_TESTS, UNSEEDED_TESTS

        if not job.robustness:
            return {}
        pending: dict[tuple[str, int | None], Callable[[], Any]] = {}
        for spec, source in named.items():
            if not isinstance(source, str):
                continue
            try:
                torque = self.bound(source, job.target, job.bound)
            except WorkbenchError:  # a spec that cannot be read: its row says why
                continue
            unseeded = None if job.force else load_cached(_unseeded_cache(job.base, spec),
                                                          _unseeded_key(job, spec, torque))  # fmt: skip
            if unseeded is None:  # new unseeded runs: every seed's key changes with them
                pending[(spec, None)] = submit_grid(spec, job.target, seed=0, bound=torque, backend=backend,
                                                    tests=UNSEEDED_TESTS)  # fmt: skip
            for seed in job.seeds:
                key = None if unseeded is None else _seed_key(job, spec, torque, seed, unseeded)
                stale = key is None or load_cached(seed_cache(job.base, spec, seed), key) is None
                if job.force or stale:
                    pending[(spec, seed)] = submit_grid(spec, job.target, seed=seed, bound=torque,
                                                        backend=backend, tests=SEEDED_TESTS)  # fmt: skip
        return pending

    def entry(self, spec: str, source: ControllerSource, bound: float, job: CompareJob, remote: Remote
              ) -> tuple[Record, bool]:  # fmt: skip
        """Performance, then (with robustness) each seed's grid and the combined test; each part reused when
        cached. Only successes of specs are cached: a failure is retried next time."""
        cached, folder, built, report = isinstance(source, str), job.base / slug(spec), Built(source, job.target), \
            job.reporter(spec)  # fmt: skip
        work = partial(_performance_part, built, spec, job.target, bound, folder, report, job.animations)
        part, fresh = job.reuse(Part(job.base / "cache" / f"{slug(spec)}.json",
                                     job.key(spec, bound, seed=None, robustness=False, protocol=PROTOCOL_VERSION),
                                     _PERFORMANCE_CODE, work, lambda p: "performance_failure" not in p),
                                built, cached)  # fmt: skip
        record: Record = {"controller": spec, "system": job.system, "protocol": PROTOCOL_VERSION,
                          "bound": bound, "key": part["key"]}  # fmt: skip
        record |= {k: part[k] for k in ("performance", "provenance", "dependencies") if k in part}
        if "performance_failure" in part:
            return record | {"status": "failed", "error": part["performance_failure"], "seeds": []}, True
        per_seed: dict[str, dict[str, float]] = {}
        platforms = {part["provenance"]["platform"]}
        if job.robustness:
            per_seed, grid_platforms, computed = self._robustness(spec, built, bound, job, remote, cached)
            combined, computed_c = self._combined(spec, built, bound, job, cached)
            fresh |= computed or computed_c
            platforms |= grid_platforms | {combined["provenance"]["platform"]}
            record["combined"] = {k: combined[k] for k in ("seed", "runs", "success_fraction")}
        if per_seed and (fresh or not (folder / "robustness.png").is_file()):
            from workbench.plotting import plot_robustness

            plot_robustness(load_robustness_runs(folder, job.seeds), folder / "robustness.png",
                            title=f"{spec} on the {job.system}: robustness over {len(per_seed)} seed(s)")  # fmt: skip
        record |= {"status": "ok", "seeds": [int(s) for s in per_seed], "robustness_seeds": per_seed,
                   "platforms": sorted(platforms)}  # fmt: skip
        return record, fresh

    def _robustness(self, spec: str, built: Built, torque: float, job: CompareJob, remote: Remote, cached: bool
                    ) -> tuple[dict[str, dict[str, float]], set[str], bool]:  # fmt: skip
        """Each seed's robustness sub-scores (the unseeded tests run once for all), the platforms that ran them
        and whether any part was computed."""
        from workbench.suites.v2.grid import run_from_json

        report = job.reporter(spec)
        work = partial(_unseeded_part, built, job.target, torque, report, remote.get((spec, None)))
        unseeded, fresh = job.reuse(Part(_unseeded_cache(job.base, spec), _unseeded_key(job, spec, torque),
                                         _GRID_CODE, work), built, cached)  # fmt: skip
        platforms = set(_platforms(unseeded))
        runs = [run_from_json(r) for r in _rows(unseeded["runs"])]
        per_seed: dict[str, dict[str, float]] = {}
        for seed in job.seeds:
            work = partial(_seed_part, built, job.target, seed, torque, job.base / slug(spec), runs, report,
                           remote.get((spec, seed)))  # fmt: skip
            rob, computed = job.reuse(Part(seed_cache(job.base, spec, seed),
                                           _seed_key(job, spec, torque, seed, unseeded), _GRID_CODE, work),
                                      built, cached)  # fmt: skip
            fresh |= computed
            per_seed[str(seed)] = rob["scores"]
            platforms.update(_platforms(rob))
        return per_seed, platforms, fresh

    def _combined(self, spec: str, built: Built, torque: float, job: CompareJob, cached: bool
                  ) -> tuple[dict[str, Any], bool]:  # fmt: skip
        from workbench.suites.v2.combined import PROTOCOL

        key = job.key(spec, torque, seed=COMBINED_SEED, robustness=True, protocol=PROTOCOL)
        path = job.base / "cache" / slug(spec) / f"combined-seed-{COMBINED_SEED}.json"
        work = partial(_combined_part, built, job.target, torque, job.reporter(spec))
        return job.reuse(Part(path, key, _COMBINED_CODE, work), built, cached)

    def failed(self, spec: str, bound: float | None, job: CompareJob, status: str, error: str) -> Record:
        return {"controller": spec, "system": job.system, "protocol": PROTOCOL_VERSION, "bound": bound,
                "status": status, "error": error}  # fmt: skip

    def published(self, job: CompareJob) -> tuple[Record, ...]:
        """The official leaderboard's rows; not beside a performance-only board (ranked by their final score,
        they would lead it)."""
        from workbench.suites.v2.published import published_records

        return published_records(job.target) if job.published and job.robustness else ()

    def board(self, records: Sequence[Record], published: Sequence[Record] = ()) -> pd.DataFrame:
        from workbench.leaderboard import leaderboard_frame

        return leaderboard_frame(list(records), published=published)

    def markdown(self, frame: pd.DataFrame, job: CompareJob, notes: Sequence[str]) -> str:
        from workbench.leaderboard import to_markdown

        return _markdown_header(job.system, job.seeds if job.robustness else ()) + to_markdown(frame)

    def summary_columns(self) -> tuple[str, ...]:
        return ("Rank", "Controller", "RealAI Score", "Overall Robustness Score", "Final Score", "Combined [%]",
                "Status")  # fmt: skip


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


#: The suite of the acrobot and the pendubot (`workbench.models.systems.System.suite`).
SUITE = V2Suite()
