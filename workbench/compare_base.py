"""What the two comparisons (`workbench.comparison` for the v2 systems, `workbench.cartpole_comparison`) share:
the job they run, the result they return, the per-run robustness files and the index of the reports."""

from __future__ import annotations

import gzip
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench import registry
from workbench.leaderboard import leaderboard_frame
from workbench.models.tables import atomic_write
from workbench.record_cache import Built, controller_key, reused_or_computed

if TYPE_CHECKING:
    import pandas as pd

    from workbench.registry import ControllerSource

__all__ = ["CompareJob", "CompareResult", "Progress", "load_robustness_runs", "named_sources",
           "robustness_runs_path", "seed_text", "write_index"]  # fmt: skip

#: ``progress(controller, stage, done, total)`` during the simulations.
Progress = Callable[[str, str, int, int], None]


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


@dataclass(frozen=True)
class CompareJob:
    """What one compare call asks of every entry: the system, seeds, where the reports go, and how (``force``:
    recompute every part; ``progress``: ``progress(controller, stage, done, total)``)."""

    system: str
    seeds: tuple[int, ...]
    plant_torque: float | None
    robustness: bool
    base: Path
    out: Path
    force: bool
    progress: Progress | None
    animations: bool

    def key(self, spec: str, torque: float, *, seed: int | None, robustness: bool, protocol: str) -> str:
        """The cache key of one part of ``spec``'s record (`workbench.record_cache.controller_key`)."""
        return controller_key(spec, system=self.system, seed=seed, plant_torque=torque, robustness=robustness,
                              protocol=protocol)  # fmt: skip

    def reuse(self, path: Path, key: str, work: Callable[[], dict[str, Any]], built: Built, evaluation: Sequence[str],
              cached: bool, store_if: Callable[[dict[str, Any]], bool] | None = None
              ) -> tuple[dict[str, Any], bool]:  # fmt: skip
        """`workbench.record_cache.reused_or_computed` under this job's outputs and ``force``."""
        return reused_or_computed(path, key, work, built, evaluation=evaluation, outputs=self.out, force=self.force,
                                  cached=cached, store_if=store_if)  # fmt: skip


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


def seed_text(seeds: Sequence[int]) -> str:
    """``0-4`` for a run of consecutive seeds, else ``0, 3, 5``."""
    if len(seeds) > 2 and list(seeds) == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(str(s) for s in seeds)


def write_index(out: Path) -> None:
    """``out/README.md``: every system's leaderboard and each entry's files, as links."""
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
