"""The AI Olympics v2 suite (acrobot, pendubot): the performance protocol, the 722-run robustness grid, our
combined-disturbance test and the official leaderboard's published rows.

Layout of an entry under ``out/<system>/`` (written by `workbench.comparison.compare`)::

    <controller>/trajectory.csv.gz         the performance run in the official format (gzip)
    <controller>/timeseries.png, robustness.png, swingup.gif
    <controller>/robustness/seed-K.json.gz the per-run results of each robustness seed
    cache/<controller>.json                the performance part and the key it was computed for
    cache/<controller>/unseeded-tests.json the runs of the grid's tests that draw nothing from the seed (model,
                                           responsiveness, delay): run once, merged into every seed's grid
    cache/<controller>/seed-K.json         each seed's robustness part (its sub-scores and its seeded tests' runs'
                                           successes) and its key
    cache/<controller>/combined-seed-0.json the success fraction of our combined-disturbance test and its key
    cache/<controller>/resampled-seed-K.json each held-out seed's resampled grid (`--resampled-seeds`): its
                                           sub-scores and each run's success, and its key

With robustness, each entry also goes through our own combined-disturbance test (`workbench.suites.v2.combined`,
not official: 200 runs, seed `COMBINED_SEED`, one batch); its success fraction is the board's ``Combined [%]``
column, beside the v2 figures and not part of the final score.

With ``--resampled-seeds`` (`make compare`: `RESAMPLED_SEEDS`), each entry also goes through our resampled grid
(`workbench.suites.v2.resampled`, not official: the v2 grid with every test's points drawn from the seed) under
those held-out seeds; its robustness and final score, with stratified bootstrap intervals (`workbench.bootstrap`),
are the board's ``Resampled ...`` columns, after the official ones.
"""

from __future__ import annotations

import gzip
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, replace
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

__all__ = ["COMBINED_SEED", "REFERENCE", "RESAMPLED_SEEDS", "SUITE", "V2Suite"]

#: Name of the reference row: the limit of the RealAI performance score (an estimate from below, not an entry).
REFERENCE = "performance limit"

#: Seed of the combined-disturbance test on the leaderboard (one seed: a cheap figure beside the v2 ones).
COMBINED_SEED = 0
#: The held-out seeds of the resampled grid on the committed boards (`make compare`; never used for tuning).
RESAMPLED_SEEDS = (100, 101, 102, 103, 104)
#: ``--protocol`` name of the resampled grid (`workbench.suites.v2.resampled.CLI_NAME`).
RESAMPLED = "v2-resampled"

#: The modules that run each part: the roots of its import closure beside the controller's (`record_cache`).
_PERFORMANCE_CODE = ("workbench.suites.v2.performance", "workbench.trajectory", "workbench.plotting")
_GRID_CODE = ("workbench.suites.v2.grid",)
_COMBINED_CODE = ("workbench.suites.v2.combined",)
_RESAMPLED_CODE = ("workbench.suites.v2.resampled",)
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
    return {"seed": seed, "scores": rob.scores.as_dict(), "success": _success(seeded.runs), "platforms": platforms}


def _success(runs: Sequence[Any]) -> dict[str, str]:
    """Each test's runs' successes as ``"0110..."`` in the protocol's order (what the board's bootstrap resamples)."""
    success: dict[str, list[str]] = {}
    for run in runs:
        success.setdefault(run.test, []).append("1" if run.success else "0")
    return {test: "".join(flags) for test, flags in success.items()}


def _seed_success(part: Mapping[str, Any], folder: Path, unseeded: Sequence[Any]) -> dict[str, str] | None:
    """A seed part's seeded tests' successes: its own, or (a part stored before it kept them) those of the seed's
    per-run results that its computation wrote beside it (``robustness/seed-K.json.gz``) when they give the part's
    sub-scores and hold the same unseeded runs; None without either."""
    from workbench.suites.v2.grid import SEEDED_TESTS, run_from_json, sub_scores

    if "success" in part:
        return dict(part["success"])
    path = robustness_runs_path(folder, int(part["seed"]))
    if not path.is_file():
        return None
    runs = [run_from_json(r) for r in json.loads(gzip.decompress(path.read_bytes()))["runs"]]
    same = [_point(r) for r in runs if r.test not in SEEDED_TESTS] == [_point(r) for r in unseeded]
    scores = sub_scores(runs).as_dict()
    if not same or any(scores.get(k) != v for k, v in part["scores"].items()):
        return None
    return _success([r for r in runs if r.test in SEEDED_TESTS])


def _point(run: Any) -> tuple[Any, ...]:
    """What a run tested and whether it succeeded (not its free cost: NaN is not equal to itself)."""
    return run.test, run.parameter, run.value, run.repetition, run.success


def _combined_part(built: Built, system: System, torque: float, report: Report) -> dict[str, Any]:
    """Our combined-disturbance test (`workbench.suites.v2.combined`) at `COMBINED_SEED`: its success fraction."""
    from workbench.suites.v2.combined import run_combined

    result = run_combined(built.get(), system, seed=COMBINED_SEED, bound=torque,
                          progress=(lambda d, t: report("combined test", d, t)) if report else None)  # fmt: skip
    return {"seed": COMBINED_SEED, "runs": len(result.runs), "success_fraction": result.success_fraction}


def _resampled_part(built: Built, system: System, seed: int, torque: float, report: Report,
                    remote: Callable[[], Any] | None) -> dict[str, Any]:  # fmt: skip
    """One held-out seed's resampled grid (`workbench.suites.v2.resampled`), run here or collected from Ray: its
    sub-scores and each run's success by test (``"0110..."`` in the protocol's order: what the board's bootstrap
    resamples), and the platforms that ran it."""
    from workbench.suites.v2.resampled import PROTOCOL, run_resampled

    if remote is not None:
        built.get()  # the controller's modules and files are this part's dependencies, as for a local grid
        rob, platforms = remote(), list(getattr(remote, "platforms", ()))
    else:
        shown = (lambda test, d, t: report(f"resampled seed {seed}: {test}", d, t)) if report else None
        rob, platforms = run_resampled(built.get(), system, seed=seed, bound=torque, progress=shown), []
    return {"seed": seed, "protocol": PROTOCOL, "scores": rob.scores.as_dict(), "success": _success(rob.runs),
            "failures": sum(run.failure is not None for run in rob.runs), "platforms": platforms}  # fmt: skip


def _resampled_cache(base: Path, spec: str, seed: int) -> Path:
    return base / "cache" / slug(spec) / f"resampled-seed-{seed}.json"


def _resampled_key(job: CompareJob, spec: str, torque: float, seed: int) -> str:
    from workbench.suites.v2.resampled import PROTOCOL

    return job.key(spec, torque, seed=seed, robustness=True, protocol=PROTOCOL)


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
    robustness_protocols = ("v2", "combined", RESAMPLED)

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
        if protocol == RESAMPLED:
            from workbench.suites.v2.resampled import run_resampled

            return run_resampled(controller, target, seed=seed, bound=bound, progress=progress)
        from workbench.suites.v2.grid import run_robustness

        return run_robustness(controller, target, seed=seed, bound=bound, perturbations=perturbations,
                              progress=progress)  # fmt: skip

    def check_robustness(self, protocol: str, *, perturbations: bool, ray: bool) -> None:
        super().check_robustness(protocol, perturbations=perturbations, ray=ray)
        if protocol == "combined" and perturbations:
            raise ConfigError("--perturbations replays v2 grid profiles; the combined test draws its own")
        if protocol == "combined" and ray:
            raise ConfigError("the combined test runs locally (one batch of 200 runs); drop --backend")
        if protocol == RESAMPLED and perturbations:
            raise ConfigError("--perturbations replays v2 grid profiles; the resampled grid draws its points and "
                              "profiles from the seed")  # fmt: skip

    def robustness_title(self, protocol: str) -> str:
        if protocol == "combined":
            from workbench.suites.v2.combined import PROTOCOL

            return f"{PROTOCOL} (ours, not official)"
        if protocol == RESAMPLED:
            from workbench.suites.v2.resampled import PROTOCOL as RESAMPLED_PROTOCOL

            return f"{RESAMPLED_PROTOCOL} (ours, not official: the v2 grid's points drawn from the seed)"
        return f"robustness ({PROTOCOL_VERSION})"

    def robustness_on_ray(self, spec: str, target: System, seeds: Sequence[int], bound: float, perturbations: Any,
                          backend: RayBackend, protocol: str = "v2") -> dict[int, Any]:  # fmt: skip
        from workbench.distributed import ray_session, submit_grid

        grid = RESAMPLED if protocol == RESAMPLED else "v2"
        with ray_session(backend):
            pending = {s: submit_grid(spec, target, seed=s, bound=bound, backend=backend,
                                      perturbations=perturbations, protocol=grid) for s in seeds}  # fmt: skip
            return {s: result() for s, result in pending.items()}

    # -- workbench compare ------------------------------------------------------------------------------------

    def submit(self, named: Mapping[str, ControllerSource], job: CompareJob, backend: RayBackend) -> Remote:
        """Send every grid part that is not cached (each spec's unseeded tests, and its seeded tests per seed, in
        chunks) to Ray at once; objects and factories cannot travel as specs and run here."""
        from workbench.distributed import submit_grid
        from workbench.suites.v2.grid import SEEDED_TESTS, UNSEEDED_TESTS

        if not job.robustness:
            return {}
        pending: dict[tuple[Any, ...], Callable[[], Any]] = {}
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
            for seed in job.resampled_seeds:
                key = _resampled_key(job, spec, torque, seed)
                if job.force or load_cached(_resampled_cache(job.base, spec, seed), key) is None:
                    pending[(spec, seed, RESAMPLED)] = submit_grid(spec, job.target, seed=seed, bound=torque,
                                                                   backend=backend, protocol=RESAMPLED)  # fmt: skip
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
        record = Record(controller=spec, system=job.system, protocol=PROTOCOL_VERSION, bound=bound,
                        key=part["key"], figures={"performance": part["performance"]} if "performance" in part else {},
                        provenance=part.get("provenance", {}), dependencies=part.get("dependencies"))  # fmt: skip
        if "performance_failure" in part:
            return replace(record, status="failed", error=part["performance_failure"]), True
        per_seed: dict[str, dict[str, float]] = {}
        platforms = {part["provenance"]["platform"]}
        figures = dict(record.figures)
        if job.robustness:
            per_seed, success, grid_platforms, computed = self._robustness(spec, built, bound, job, remote, cached)
            if success is not None:
                from workbench.leaderboard import SUCCESS_FIGURE

                figures[SUCCESS_FIGURE] = success
            combined, computed_c = self._combined(spec, built, bound, job, cached)
            fresh |= computed or computed_c
            platforms |= grid_platforms | {combined["provenance"]["platform"]}
            figures["combined"] = {k: combined[k] for k in ("seed", "runs", "success_fraction")}
            if job.resampled_seeds:
                resampled, resampled_platforms, computed_r = self._resampled(spec, built, bound, job, remote, cached)
                fresh |= computed_r
                platforms |= resampled_platforms
                figures["resampled"] = resampled
        if per_seed and (fresh or not (folder / "robustness.png").is_file()):
            from workbench.plotting import plot_robustness

            plot_robustness(load_robustness_runs(folder, job.seeds), folder / "robustness.png",
                            title=f"{spec} on the {job.system}: robustness over {len(per_seed)} seed(s)")  # fmt: skip
        return replace(record, figures=figures, seeds=tuple(int(s) for s in per_seed), robustness_seeds=per_seed,
                       platforms=tuple(sorted(platforms))), fresh  # fmt: skip

    def _robustness(self, spec: str, built: Built, torque: float, job: CompareJob, remote: Remote, cached: bool
                    ) -> tuple[dict[str, dict[str, float]], dict[str, Any] | None, set[str], bool]:  # fmt: skip
        """Each seed's robustness sub-scores (the unseeded tests run once for all), the runs' successes (the
        record's `SUCCESS_FIGURE`; None unless every seed's are known), the platforms that ran them and whether
        any part was computed."""
        from workbench.suites.v2.grid import run_from_json

        report = job.reporter(spec)
        work = partial(_unseeded_part, built, job.target, torque, report, remote.get((spec, None)))
        unseeded, fresh = job.reuse(Part(_unseeded_cache(job.base, spec), _unseeded_key(job, spec, torque),
                                         _GRID_CODE, work), built, cached)  # fmt: skip
        platforms = set(_platforms(unseeded))
        runs = [run_from_json(r) for r in _rows(unseeded["runs"])]
        per_seed: dict[str, dict[str, float]] = {}
        seeded: dict[str, dict[str, str] | None] = {}
        for seed in job.seeds:
            work = partial(_seed_part, built, job.target, seed, torque, job.base / slug(spec), runs, report,
                           remote.get((spec, seed)))  # fmt: skip
            rob, computed = job.reuse(Part(seed_cache(job.base, spec, seed),
                                           _seed_key(job, spec, torque, seed, unseeded), _GRID_CODE, work),
                                      built, cached)  # fmt: skip
            fresh |= computed
            per_seed[str(seed)] = rob["scores"]
            seeded[str(seed)] = _seed_success(rob, job.base / slug(spec), runs)
            platforms.update(_platforms(rob))
        known = all(v is not None for v in seeded.values())
        success = {"unseeded": _success(runs), "seeds": seeded} if known and runs else None
        return per_seed, success, platforms, fresh

    def _resampled(self, spec: str, built: Built, torque: float, job: CompareJob, remote: Remote, cached: bool
                   ) -> tuple[dict[str, Any], set[str], bool]:  # fmt: skip
        """The resampled grid under each held-out seed (`CompareJob.resampled_seeds`): the record's ``resampled``
        figure (protocol, seeds, each seed's sub-scores and runs' successes), the platforms and whether any part
        was computed."""
        from workbench.suites.v2.resampled import PROTOCOL

        figure: dict[str, Any] = {"protocol": PROTOCOL, "seeds": list(job.resampled_seeds), "scores": {},
                                  "success": {}}  # fmt: skip
        platforms: set[str] = set()
        fresh = False
        for seed in job.resampled_seeds:
            work = partial(_resampled_part, built, job.target, seed, torque, job.reporter(spec),
                           remote.get((spec, seed, RESAMPLED)))  # fmt: skip
            part, computed = job.reuse(Part(_resampled_cache(job.base, spec, seed),
                                            _resampled_key(job, spec, torque, seed), _RESAMPLED_CODE, work),
                                       built, cached)  # fmt: skip
            fresh |= computed
            figure["scores"][str(seed)] = part["scores"]
            figure["success"][str(seed)] = part["success"]
            platforms.update(_platforms(part))
        return figure, platforms, fresh

    def _combined(self, spec: str, built: Built, torque: float, job: CompareJob, cached: bool
                  ) -> tuple[dict[str, Any], bool]:  # fmt: skip
        from workbench.suites.v2.combined import PROTOCOL

        key = job.key(spec, torque, seed=COMBINED_SEED, robustness=True, protocol=PROTOCOL)
        path = job.base / "cache" / slug(spec) / f"combined-seed-{COMBINED_SEED}.json"
        work = partial(_combined_part, built, job.target, torque, job.reporter(spec))
        return job.reuse(Part(path, key, _COMBINED_CODE, work), built, cached)

    def failed(self, spec: str, bound: float | None, job: CompareJob, status: str, error: str) -> Record:
        return Record(controller=spec, system=job.system, protocol=PROTOCOL_VERSION, bound=bound, status=status,
                      error=error)  # fmt: skip

    def references(self, job: CompareJob) -> list[tuple[Record, bool | None]]:
        """The limit of the performance score (`workbench.suites.v2.score_limit.limit_reference_row`: the shipped
        run's figures, nothing to compute or cache); none on a board under another plant torque than the limit's."""
        from workbench.suites.v2.score_limit import LIMIT_BOUND, limit_reference_row

        if job.bound is not None and job.bound != LIMIT_BOUND:
            return []
        limit = limit_reference_row(job.target)
        note = f"{limit.how}; made by `{limit.meta['command']}`" if limit.meta.get("command") else limit.how
        record = Record(controller=REFERENCE, source="reference", system=job.system, protocol=PROTOCOL_VERSION,
                        bound=LIMIT_BOUND, figures={"performance": {**limit.criteria, "score": limit.score}},
                        provenance={"platform": limit.meta.get("platform", "")}, note=note)  # fmt: skip
        return [(record, None)]

    def published(self, job: CompareJob) -> tuple[Record, ...]:
        """The official leaderboard's rows; not beside a performance-only board (ranked by their final score,
        they would lead it)."""
        from workbench.suites.v2.published import published_records

        return published_records(job.target) if job.published and job.robustness else ()

    def board(self, records: Sequence[Record], published: Sequence[Record] = ()) -> pd.DataFrame:
        from workbench.leaderboard import leaderboard_frame

        return leaderboard_frame(list(records), published=published)

    def markdown(self, frame: pd.DataFrame, job: CompareJob, notes: Sequence[str]) -> str:
        from workbench.leaderboard import REFERENCE_SOURCE, to_markdown

        header = _markdown_header(job.system, job.seeds if job.robustness else ())
        if job.robustness and job.resampled_seeds:
            header += _resampled_note(job.resampled_seeds)
        if (frame["Source"] == REFERENCE_SOURCE).any():
            from workbench.suites.v2.score_limit import limit_reference_row

            header += _reference_note(limit_reference_row(job.target).meta)
        return header + to_markdown(frame)

    def summary_columns(self) -> tuple[str, ...]:
        return ("Rank", "Controller", "RealAI Score", "Overall Robustness Score", "Final Score", "Final Score low",
                "Final Score high", "Combined [%]", "Resampled Final", "Status")  # fmt: skip


def _markdown_header(system: str, seeds: Sequence[int]) -> str:
    from workbench.bootstrap import N_RESAMPLES

    shown = f"robustness over {len(seeds)} seed(s) ({seed_text(seeds)})" if seeds else "no robustness run"
    return (
        f"# {system} leaderboard ({PROTOCOL_VERSION}, {shown})\n\nFinal score = mean of the RealAI performance "
        "score and the overall robustness score; robustness figures are means over the seeds (the official "
        "figures), ranked by the mean, each with the 95 % interval of the grid's sample, `[low, high]`: a "
        f"stratified bootstrap ({N_RESAMPLES} resamples, percentile) of each test's units (its runs, the noise "
        "tests' levels) within the test, pooled over the seeds, the model, responsiveness and delay tests (the same "
        "runs under every seed) counted once. `≈` marks a row whose final score is not significantly different "
        "from the next computed row's (5 %; the test is named below the table). Rows marked "
        "`published` are the official leaderboard's (not recomputed). `Combined [%]` is our own "
        f"combined-disturbance test (not official, not in the final score): the share of its 200 runs (seed "
        f"{COMBINED_SEED}) that end balanced, every model parameter in the central quarter of its grid range at "
        "once with small noises, delay, responsiveness and one perturbation profile (`workbench robustness "
        "--protocol combined`). Generated by `workbench compare`; do not edit.\n\n"
    )


def _resampled_note(seeds: Sequence[int]) -> str:
    """The paragraph on the resampled columns: what the protocol is, its seeds, its intervals, its limits."""
    from workbench.bootstrap import N_RESAMPLES, P_FLOOR
    from workbench.suites.v2.resampled import PROTOCOL

    return (
        f"`Resampled Robustness` and `Resampled Final` are ours, not official ({PROTOCOL}, `workbench robustness "
        "--protocol v2-resampled`): the v2 grid's tests, ranges, repetitions and success rule with every test's "
        f"points drawn from the seed, over the held-out seeds {seed_text(seeds)} (never used to tune an entry), "
        "so that no part of the robustness score is the same under every seed; the final score is the same "
        "RealAI score's mean with it. Their intervals are stratified bootstrap intervals (95 %, percentile, "
        f"{N_RESAMPLES} resamples): the runs (the noise tests' levels) of each test resampled within the test, "
        "pooled over the seeds; a sub-score of 0 or 1 on every seed has no width there. `Resampled ≈ Next` marks "
        "a row whose resampled final is not significantly different from the next row's with one (paired "
        f"bootstrap on the shared runs, 5 %; `Resampled Next p`, shown as `< {P_FLOOR:.0e}` below what "
        f"{N_RESAMPLES} resamples resolve). `tvlqr-robust-adaptive` identifies delays of 0-40 ms only (the "
        "official grid's range): a longer delay is taken for a shorter one.\n\n"
    )


def _reference_note(meta: Mapping[str, Any]) -> str:
    """The paragraph on the reference row: what it is, how it was found, the command that made it."""
    from workbench.suites.v2.score_limit import LIMIT_BOUND

    command = f" (`{meta['command']}`)" if meta.get("command") else ""
    return (
        f"The `reference` row ({REFERENCE}) is not an entry and not ranked: the best RealAI performance score "
        f"found on this plant under {LIMIT_BOUND:g} Nm, an estimate of its limit from below (direct "
        f"optimisation of the score, IPOPT on RK4 multiple shooting, best of {meta.get('starts', 'several')} "
        f"starts{command}, its run replayed through the simulator). Its performance criteria are that run's; it "
        "has no robustness, final score or combined test.\n\n"
    )


#: The suite of the acrobot and the pendubot (`workbench.models.systems.System.suite`).
SUITE = V2Suite()
