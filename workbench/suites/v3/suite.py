"""The AI Olympics v3 suite (acrobot, pendubot): the 60 s global-policy run under 15 resets, scored by uptime.

`V3Suite.score` runs the official mode (`workbench.suites.v3.protocol.run_official`: the official rules, the
schedule of the legacy seed 333 acrobot / 777 pendubot). `V3Suite.robustness` with protocol ``v3-seeded`` runs
our seeded variant under one seed (there is no official v3 robustness protocol, spec §3.3; the seeded variant
is the v3 figure that has an interval, so it takes the robustness verb's place: one seed a call, several seeds a
sample).

Layout of an entry under ``out/<system>/`` (written by `workbench.comparison.compare`)::

    <controller>/trajectory-50hz.csv.gz    the official-mode run thinned for its plot: every 10th step (50 Hz,
                                           3 000 rows), rounded to 1e-4, the official columns (gzip, about 45 KB)
    <controller>/timeseries.png            its plot (64 colours, about 25 KB)
    <controller>/seeded.json.gz            every seeded run: criteria, schedule and reset windows
    cache/<controller>.json                the official-mode part and its key
    cache/<controller>/v3-seeded.json      the seeded part (the compare's seeds) and its key

The full run is not kept (`workbench.suites.v3.artefacts` says why and how to recompute it).

The board (`v3_board`): rank (by the official-mode score), controller, source (``published`` or ``workbench``),
official-mode uptime [s], score and #swingups, and the seeded mean score with its 95 % Student t interval over
the compare's seeds (ours, not official). Published rows have the official figures only.
"""

from __future__ import annotations

import gzip
import json
import math
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench import registry
from workbench.models.systems import System
from workbench.models.tables import atomic_write
from workbench.record_cache import Built
from workbench.registry import slug
from workbench.suites.base import CompareJob, Part, Record, Remote, Suite, seed_text
from workbench.suites.v3.artefacts import TRAJECTORY_FILE
from workbench.suites.v3.protocol import OFFICIAL_SEEDS, PROTOCOL_VERSION, SEEDED_PROTOCOL

if TYPE_CHECKING:
    import pandas as pd

    from workbench.registry import ControllerSource
    from workbench.simulator import Scenario
    from workbench.suites.v3.protocol import V3Result, V3Run
    from workbench.trajectory import Trajectory

__all__ = ["SUITE", "V3Suite", "v3_board"]

_OFFICIAL_CODE = (
    "workbench.suites.v3.protocol",
    "workbench.suites.v3.artefacts",
    "workbench.trajectory",
    "workbench.plotting",
)
_SEEDED_CODE = ("workbench.suites.v3.protocol",)
Report = Callable[[str, int, int], None] | None

#: The board's columns, in order.
COLUMNS = ("Rank", "Controller", "Source", "Uptime official [s]", "Score official", "#swingups official",
           "Score v3-seeded (ours)", "Score v3-seeded CI", "Seeds", "Status")  # fmt: skip


def _official_part(built: Built, spec: str, system: System, folder: Path, report: Report) -> dict[str, Any]:
    from workbench.suites.v3.artefacts import write_compact_plot, write_thinned_csv
    from workbench.suites.v3.protocol import run_official

    run = run_official(built.get(), system, progress=(lambda d, t: report("v3 official", d, t)) if report else None)
    write_thinned_csv(run.trajectory, folder / TRAJECTORY_FILE)
    title = f"{spec} on the {system.name} ({PROTOCOL_VERSION})"
    write_compact_plot(run.trajectory, folder / "timeseries.png", title)
    part: dict[str, Any] = {"official": run.as_dict()}
    if run.trajectory.failure is not None:
        part["official_failure"] = run.trajectory.failure
    return part


def _seeded_part(built: Built, system: System, seeds: Sequence[int], folder: Path, report: Report) -> dict[str, Any]:
    from workbench.suites.v3.protocol import run_seeded

    result = run_seeded(built.get(), system, seeds,
                        progress=(lambda d, t: report("v3-seeded", d, t)) if report else None)  # fmt: skip
    data = result.to_json()
    atomic_write(folder / "seeded.json.gz", gzip.compress(json.dumps(data).encode(), mtime=0))
    return {"seeded": {"summary": data["summary"], "seeds": list(seeds),
                       "scores": [r.score for r in result.runs]}}  # fmt: skip


class V3Suite(Suite):
    """The AI Olympics v3 suite: the official-mode run (score), the seeded variant (``v3-seeded``, ours) and the
    published rows."""

    name = PROTOCOL_VERSION
    key = "v3"
    bound_label = "bound [Nm]"
    robustness_protocols = ("v3-seeded",)

    # -- the API's verbs ---------------------------------------------------------------------------------------

    def bound(self, source: ControllerSource, target: System, given: float | None) -> float:
        """The entry's torque bound (its own, else 6 Nm): the controller's; the v3 plant clips at 6 Nm anyway."""
        return registry.bound_of(source, given)

    def default_scenario(self, target: System, controller: ControllerSource, bound: float | None) -> Scenario:
        from workbench.suites.v3.protocol import v3_scenario

        return v3_scenario(target)

    def score(self, controller: Any, target: System, bound: float,
              progress: Callable[[int, int], None] | None = None) -> V3Run:  # fmt: skip
        """The official-mode run under the legacy seed of the system (`OFFICIAL_SEEDS`)."""
        from workbench.suites.v3.protocol import run_official

        return run_official(controller, target, progress=progress)

    def score_trajectory(self, trajectory: Trajectory, target: System, bound: float | None) -> V3Run:
        from workbench.suites.v3.protocol import score_run

        return score_run(trajectory, target)

    def read_trajectory(self, path: Path, target: System) -> Trajectory:
        from workbench.trajectory import read_trajectory_csv

        return read_trajectory_csv(path, n_rows=30_000)

    def robustness(self, controller: Any, target: System, *, protocol: str, seed: int, bound: float,
                   perturbations: Any = None, progress: Callable[[str, int, int], None] | None = None
                   ) -> V3Result:  # fmt: skip
        """Our seeded variant under ``seed`` (one 60 s run)."""
        from workbench.suites.v3.protocol import run_seeded

        self.check_robustness(protocol, perturbations=perturbations is not None, ray=False)
        shown = (lambda done, total: progress(protocol, done, total)) if progress else None
        return run_seeded(controller, target, [seed], progress=shown)

    def check_robustness(self, protocol: str, *, perturbations: bool, ray: bool) -> None:
        from workbench.errors import ConfigError

        super().check_robustness(protocol, perturbations=perturbations, ray=ray)
        if perturbations:
            raise ConfigError("the v3 seeded variant has no perturbation profiles: drop --perturbations")
        if ray:
            raise ConfigError("the v3 seeded variant runs locally (one batch): drop --backend")

    def robustness_title(self, protocol: str) -> str:
        return f"{SEEDED_PROTOCOL} (ours, not official)"

    # -- workbench compare ------------------------------------------------------------------------------------

    def entry(self, spec: str, source: ControllerSource, bound: float, job: CompareJob, remote: Remote
              ) -> tuple[Record, bool]:  # fmt: skip
        """The official-mode run, then the seeded runs over the compare's seeds (one batch); each reused when
        cached, only successes of specs cached."""
        cached, folder, built, report = isinstance(source, str), job.base / slug(spec), Built(source, job.target), \
            job.reporter(spec)  # fmt: skip
        key = job.key(spec, bound, seed=None, robustness=False, protocol=PROTOCOL_VERSION)
        work = partial(_official_part, built, spec, job.target, folder, report)
        part, fresh = job.reuse(Part(job.base / "cache" / f"{slug(spec)}.json", key, _OFFICIAL_CODE, work,
                                     lambda p: "official_failure" not in p), built, cached)  # fmt: skip
        record: Record = {"controller": spec, "system": job.system, "protocol": PROTOCOL_VERSION,
                          "bound": bound, "key": part["key"], "source": "workbench"}  # fmt: skip
        record |= {k: part[k] for k in ("official", "provenance", "dependencies") if k in part}
        if "official_failure" in part:
            return record | {"status": "failed", "error": part["official_failure"], "seeds": []}, True
        seeds = tuple(job.seeds)
        if seeds:
            seeded_key = job.key(spec, bound, seed=None, robustness=True,
                                 protocol=f"{SEEDED_PROTOCOL}/seeds {seed_text(seeds)}")  # fmt: skip
            work = partial(_seeded_part, built, job.target, seeds, folder, report)
            seeded, computed = job.reuse(Part(job.base / "cache" / slug(spec) / "v3-seeded.json", seeded_key,
                                              _SEEDED_CODE, work), built, cached)  # fmt: skip
            fresh |= computed
            record["seeded"] = seeded["seeded"]
        return record | {"status": "ok", "seeds": list(seeds)}, fresh

    def failed(self, spec: str, bound: float | None, job: CompareJob, status: str, error: str) -> Record:
        return {"controller": spec, "system": job.system, "protocol": PROTOCOL_VERSION, "bound": bound,
                "source": "workbench", "status": status, "error": error, "seeds": []}  # fmt: skip

    def published(self, job: CompareJob) -> tuple[Record, ...]:
        from workbench.suites.v3.published import published_records

        return published_records(job.target) if job.published else ()

    def board(self, records: Sequence[Record], published: Sequence[Record] = ()) -> pd.DataFrame:
        return v3_board([*records, *published])

    def markdown(self, frame: pd.DataFrame, job: CompareJob, notes: Sequence[str]) -> str:
        return _markdown_header(job.system, job.seeds) + v3_markdown(frame) + "".join(f"\n{n}" for n in notes)

    def summary_columns(self) -> tuple[str, ...]:
        return ("Rank", "Controller", "Source", "Score official", "Score v3-seeded (ours)", "Status")


def v3_board(records: Sequence[Record]) -> pd.DataFrame:
    """The v3 board of ``records`` (ours and published), ranked by the official-mode score (then the seeded
    mean); rows without a score (failed, skipped) last, unranked.

    ``Score v3-seeded CI`` is the half-width of the 95 % Student t interval of the seeded mean (NaN with fewer
    than 2 seeds and for published rows).
    """
    import pandas as pd

    from workbench.statistics import mean_interval

    rows = []
    for r in records:
        official = r.get("official") or {}
        scores = (r.get("seeded") or {}).get("scores") or []
        iv = mean_interval(scores) if scores else None
        rows.append({"Rank": None, "Controller": r["controller"], "Source": r.get("source", "workbench"),
                     "Uptime official [s]": official.get("uptime", math.nan),
                     "Score official": official.get("score", math.nan),
                     "#swingups official": official.get("swingups"),
                     "Score v3-seeded (ours)": iv.mean if iv else math.nan,
                     "Score v3-seeded CI": (iv.mean - iv.low) if iv and math.isfinite(iv.low) else math.nan,
                     "Seeds": seed_text(r.get("seeds") or []) if scores else "",
                     "Status": r.get("status", "ok")})  # fmt: skip
    frame = pd.DataFrame(rows, columns=list(COLUMNS))
    key = frame["Score official"].fillna(frame["Score v3-seeded (ours)"])
    frame = frame.assign(_key=key).sort_values("_key", ascending=False, na_position="last", kind="stable")
    ranked = frame["_key"].notna()
    frame.loc[ranked, "Rank"] = range(1, int(ranked.sum()) + 1)
    return frame.drop(columns="_key").reset_index(drop=True)


def v3_markdown(frame: pd.DataFrame) -> str:
    """The board as a markdown table: uptime 3 decimals, scores 3, the seeded score as ``mean ± half-width``."""
    from workbench.leaderboard import with_interval

    shown = frame.drop(columns="Score v3-seeded CI").astype(object)
    shown["Uptime official [s]"] = [_fixed(v, 3) for v in frame["Uptime official [s]"]]
    shown["Score official"] = [_fixed(v, 3) for v in frame["Score official"]]
    shown["Score v3-seeded (ours)"] = [with_interval(m, h, 3) or "-" for m, h in
                                       zip(frame["Score v3-seeded (ours)"], frame["Score v3-seeded CI"],
                                           strict=True)]  # fmt: skip
    shown = shown.map(lambda v: "-" if v is None or (isinstance(v, float) and math.isnan(v)) else v)
    return str(shown.to_markdown(index=False, disable_numparse=True)) + "\n"


def _fixed(value: Any, digits: int) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _markdown_header(system: str, seeds: Sequence[int]) -> str:
    shown = f"seeds {seed_text(seeds)}" if seeds else "no seeded runs"
    return (
        f"# {system} leaderboard ({PROTOCOL_VERSION}, {shown})\n\nThe 60 s global-policy run of the 3rd AI Olympics "
        "(ICRA 2025): 15 resets (a PID with gravity compensation drives the links for 0.2 s towards a random "
        "configuration), score = time with the end effector above 90 % of its reach / 60 s. `official` columns: "
        f"the official rules under the legacy schedule of seed {OFFICIAL_SEEDS[system]} (one draw of a chaotic "
        "run: comparable to a published figure statistically, not bit for bit), with the passive joint's torque "
        "zeroed outside resets. `v3-seeded` (ours, not official): one run per seed with its own schedule, windows "
        "of exactly 100 steps and a cleaned reset PID; mean ± 95 % interval (Student t) over the seeds. Rows "
        "marked `published` are the official leaderboard's (not recomputed; their schedule came from their place "
        "in the official process). Generated by `workbench compare`; do not edit.\n\n"
    )


#: The suite of the acrobot and the pendubot under the v3 rules (`workbench.models.systems.System.suite`).
SUITE = V3Suite()
