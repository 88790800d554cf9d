"""`workbench compare`: run entries through their system's protocol suite, cache the parts, write the board.

One loop for every suite (`workbench.suites.base.Suite`, named by the system): each entry's record comes from
`Suite.entry` (its parts reused when cached), a failure or a skip becomes its row, the suite's reference and
published rows join them, and the board is written under ``out/<system>/``::

    leaderboard.csv, leaderboard.md        one row per entry (ours, the references and the published ones)
    records.json                           the records behind them (what the site reads)
    <controller>/...                       each entry's files (the suite's module docstring lists them)
    cache/...                              each part and the key it was computed for

The site is ``out/index.html`` (`workbench.site`). Each part is reused when its key (controller spec and
registration, protocol version, seed, control bound, the plug-in file's hash) is unchanged and so is every file it
depended on: the import closure of the entry's module and of the protocol's, and the files opened while it was
computed (see `workbench.record_cache`). Records are written atomically after each compare, so an interrupted
compare resumes where it stopped.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from workbench import registry
from workbench.distributed import RayBackend, ray_session
from workbench.errors import ConfigError
from workbench.models.systems import System
from workbench.models.tables import atomic_write
from workbench.registry import slug
from workbench.site import write_site
from workbench.suites.base import (
    CompareJob,
    Progress,
    Record,
    Remote,
    Suite,
    board_folder,
    load_robustness_runs,
    suite_of,
)

if TYPE_CHECKING:
    import pandas as pd

    from workbench.registry import ControllerSource

__all__ = [
    "COMMITTED",
    "CompareResult",
    "Progress",
    "committed_reports",
    "compare",
    "load_robustness_runs",
    "named_sources",
    "slug",
    "write_index",
]  # fmt: skip

#: The committed boards (written by `make compare` only): a compare into another folder starts from their cached
#: parts, so the registered entries are reused (while their keys and dependencies hold) and a plug-in is ranked
#: beside all of them. ``WORKBENCH_COMMITTED_REPORTS`` names another folder (empty: none; the tests' setting).
COMMITTED = Path(__file__).resolve().parents[1] / "reports"


def committed_reports() -> Path | None:
    """The folder a compare starts from (`COMMITTED`, or ``WORKBENCH_COMMITTED_REPORTS``; None when empty)."""
    value = os.environ.get("WORKBENCH_COMMITTED_REPORTS")
    if value is None:
        return COMMITTED
    return Path(value) if value else None


@dataclass(frozen=True)
class CompareResult:
    """What a compare produced: the records (one per entry, the reference rows included) and the report paths;
    ``notes``: one line per entry left out and why."""

    records: tuple[Record, ...]
    leaderboard_csv: Path
    leaderboard_md: Path
    computed: tuple[str, ...]
    reused: tuple[str, ...]
    suite: Suite = field(repr=False)
    published: tuple[Record, ...] = ()
    notes: tuple[str, ...] = ()

    def to_frame(self) -> pd.DataFrame:
        """The leaderboard (the rows of ``leaderboard.csv``), ranked, published rows included."""
        return self.suite.board(list(self.records), self.published)

    def _repr_html_(self) -> str:
        frame = self.to_frame()
        columns = [c for c in self.suite.summary_columns() if c in frame.columns]
        shown = frame[columns].astype(object).where(frame[columns].notna(), "-")  # a reference row has no rank
        return str(shown.to_html(index=False))


def named_sources(specs: Sequence[ControllerSource]) -> dict[str, ControllerSource]:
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


def _start_from_committed(base: Path, names: Sequence[str], committed: Path = COMMITTED) -> list[str]:
    """Copy the committed board's cached parts and files of the entries ``names`` into ``base`` where ``base``
    has none of its own (never the other way: the committed boards are only written by `make compare`); the
    names copied. The parts are reused only if their keys and dependencies still hold (`workbench.record_cache`)."""
    source = committed / base.name
    if not source.is_dir() or base.resolve() == source.resolve():
        return []
    copied = []
    for name in names:
        parts = (source / "cache" / f"{slug(name)}.json", source / "cache" / slug(name), source / slug(name))
        found = [p for p in parts if p.exists()]
        if not found or (base / "cache" / f"{slug(name)}.json").exists():
            continue
        for path in found:
            target = base / path.relative_to(source)
            target.parent.mkdir(parents=True, exist_ok=True)
            if path.is_dir():
                shutil.copytree(path, target, dirs_exist_ok=True)
            else:
                shutil.copy2(path, target)
        copied.append(name)
    return copied


def _entries(suite: Suite, named: dict[str, ControllerSource], job: CompareJob, remote: Remote
             ) -> tuple[list[Record], list[str], list[str], list[str]]:  # fmt: skip
    """Every entry's record (a failure or a skip becomes its row), which were computed, reused, and the notes."""
    records: list[Record] = []
    computed: list[str] = []
    reused: list[str] = []
    notes: list[str] = []
    for spec, source in named.items():
        bound = job.bound
        missing = registry.missing_files(spec) if isinstance(source, str) else ()
        if missing:
            why = f"{', '.join(missing)} not there yet"
            records.append(suite.failed(spec, suite.bound(source, job.target, job.bound), job, "skipped", why))
            notes.append(f"{spec}: skipped ({why})")
            continue
        try:
            bound = suite.bound(source, job.target, job.bound)
            record, fresh = suite.entry(spec, source, bound, job, remote)
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # noqa: BLE001 - one entry's failure becomes its row; the others go on
            error = f"{type(exc).__name__}: {exc}".splitlines()[0]
            record, fresh = suite.failed(spec, bound, job, "failed", error), True
        records.append(record)
        (computed if fresh else reused).append(spec)
    return records, computed, reused, notes


def compare(
    system: System,
    specs: Sequence[ControllerSource],
    *,
    out: str | os.PathLike[str] = "reports",
    seeds: Sequence[int] = (0,),
    bound: float | None = None,
    robustness: bool = True,
    force: bool = False,
    progress: Progress | None = None,
    animations: bool = True,
    published: bool = True,
    ray: RayBackend | None = None,
    suite: str | None = None,
    resampled_seeds: Sequence[int] = (),
) -> CompareResult:
    """Run (or reuse) every entry of ``specs`` on the system's suite and write its leaderboard.

    Parameters
    ----------
    system : System
        The system (its suite: `workbench.suites.base.suite_of`).
    specs : sequence of str, controller objects or factories
        Specs are cached (see the module docstring); an object or a factory has no key to find it by next
        time, so it is computed on every call and its record is not cached.
    seeds : sequence of int
        Seeds of the robustness protocol; each is cached on its own, so adding seeds computes only the new ones.
    bound : float, optional
        The control bound of every entry (the double pendulum's plant torque [Nm], the cart-pole's force bound
        [N]); None: each entry's own (`workbench.registry.bound_of`) or the system's.
    robustness : bool
        Run the suite's robustness protocols under ``seeds``; False: the performance protocol only.
    progress : callable, optional
        ``progress(task, done, total)`` during the simulations (`workbench.progress.ProgressCallback`; a task is
        ``"<entry>: <stage>"``).
    animations : bool
        Write the swing-up animations.
    published : bool
        Add the suite's published rows (the official leaderboard's, marked as such).
    ray : RayBackend, optional
        Run the robustness grids on Ray where the suite can (every uncached grid sent at once, in chunks;
        `workbench.distributed`); the rest runs here meanwhile. Same results.
    suite : str, optional
        One of the system's suites by its short name (``"v3"``: the ICRA 2025 protocol of the acrobot and the
        pendubot); its board goes to ``out/<system>-<suite>/``. None: the system's own suite, ``out/<system>/``.
    resampled_seeds : sequence of int
        Held-out seeds of our resampled grid (`workbench.suites.v2.resampled`, the acrobot's and the pendubot's
        suite only): each is a whole 722-run grid, cached on its own; the board's ``Resampled ...`` columns.
        None by default (`make compare`: 100-104).
    """
    target = system
    chosen = suite_of(target, suite)
    if not specs:
        raise ConfigError("compare needs at least one controller")
    seeds = tuple(dict.fromkeys(int(s) for s in seeds))
    if robustness and not seeds:
        raise ConfigError("compare with robustness needs at least one seed")
    resampled_seeds = tuple(dict.fromkeys(int(s) for s in resampled_seeds))
    if resampled_seeds and "v2-resampled" not in chosen.robustness_protocols:
        raise ConfigError(f"--resampled-seeds: the {target.name}'s {chosen.key} suite has no resampled grid "
                          "(the acrobot's and the pendubot's v2 suite have)")  # fmt: skip
    base = board_folder(Path(out), target, chosen)
    job = CompareJob(target, seeds, bound, robustness, base, Path(out), force, progress, animations,
                     published, resampled_seeds)  # fmt: skip
    chosen.check_compare(job, ray)
    named = named_sources(specs)
    committed = committed_reports()
    if not force and committed is not None:
        names = [*(s for s, v in named.items() if isinstance(v, str)), *chosen.reference_names]
        _start_from_committed(base, names, committed)
    with ray_session(ray) if ray is not None else nullcontext():
        remote = chosen.submit(named, job, ray) if ray is not None else {}
        records, computed, reused, notes = _entries(chosen, named, job, remote)
    for record, fresh in chosen.references(job):
        records.append(record)
        if fresh is not None:
            (computed if fresh else reused).append(record.controller)
    official = chosen.published(job)
    frame = chosen.board(records, official)
    chosen.finish(frame, job, computed)
    csv_path, md_path = base / "leaderboard.csv", base / "leaderboard.md"
    atomic_write(csv_path, frame.to_csv(index=False))
    atomic_write(md_path, chosen.markdown(frame, job, notes))
    atomic_write(base / "records.json", json.dumps([r.to_json(dependencies=False) for r in records], indent=1))
    write_index(Path(out))
    write_site(Path(out))
    return CompareResult(tuple(records), csv_path, md_path, tuple(computed), tuple(reused), chosen, official,
                         tuple(notes))  # fmt: skip


def write_index(out: Path) -> None:
    """``out/README.md``: every system's leaderboard and each entry's files, as links."""
    lines = ["# Reports", "", "Generated by `workbench compare` (`make compare`); do not edit by hand.", ""]
    for system_dir in sorted(p for p in out.iterdir() if (p / "leaderboard.md").is_file()):
        lines.append(f"## {system_dir.name}")
        lines.append("")
        lines.append(f"- [leaderboard]({system_dir.name}/leaderboard.md) ([csv]({system_dir.name}/leaderboard.csv))")
        for folder in sorted(p for p in system_dir.iterdir() if p.is_dir() and p.name != "cache"):
            files = [f for f in ("timeseries.png", "robustness.png", "swingup.gif", "trajectory.csv.gz",
                                 "trajectory-50hz.csv.gz", "seeded.json.gz") if (folder / f).is_file()]  # fmt: skip
            links = ", ".join(f"[{f}]({system_dir.name}/{folder.name}/{f})" for f in files)
            lines.append(f"- {folder.name}: {links}")
        lines.append("")
    atomic_write(out / "README.md", "\n".join(lines))
