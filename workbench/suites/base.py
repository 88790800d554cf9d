"""A protocol suite as one object (benchopt's "objective as a plug-in").

A `Suite` is everything the workbench runs on a family of systems: the API's verbs (`Suite.score`,
`Suite.robustness`), the parts of an entry's record in `workbench compare` with their cache keys and code roots
(`Suite.entry`, built from `Part`), the reference and published rows, the board's columns and header
(`Suite.board`, `Suite.markdown`) and its plots. A `workbench.models.systems.System` names its suite
(``System.suite``, a ``"module:attr"`` reference, resolved once by `suite_of`); `workbench.comparison.compare`
is one loop over any suite. Adding a protocol is a module in a suite's folder and a method here, not edits
across the house.

The two suites: `workbench.suites.v2` (the AI Olympics v2 performance protocol and robustness grid, our combined
test and the published rows; acrobot and pendubot) and `workbench.suites.cartpole` (the EvolSAC paper's swing-up
and our robustness grid, with the limit of its score as a reference row).
"""

from __future__ import annotations

import gzip
import importlib
import json
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench.errors import ConfigError
from workbench.models.systems import System
from workbench.record_cache import Built, controller_key, reused_or_computed
from workbench.records import BoardRecord

if TYPE_CHECKING:
    import pandas as pd

    from workbench.distributed import RayBackend
    from workbench.registry import ControllerSource
    from workbench.simulator import Scenario
    from workbench.trajectory import Trajectory

__all__ = ["CompareJob", "Part", "Progress", "Record", "Remote", "Suite", "board_folder", "load_robustness_runs",
           "robustness_runs_path", "seed_text", "suite_of"]  # fmt: skip

#: ``progress(task, done, total)`` (`workbench.progress.ProgressCallback`); a compare's tasks are
#: ``"<entry>: <stage>"``.
Progress = Callable[[str, int, int], None]
#: One row's record: what the leaderboard, ``records.json`` and the site read.
Record = BoardRecord
#: Ray's pending grids by (spec, seed); seed None: the spec's unseeded tests; (spec, seed, protocol): a grid of
#: another of the suite's protocols (the resampled grid's held-out seeds).
Remote = Mapping[tuple[Any, ...], Callable[[], Any]]


@dataclass(frozen=True)
class Part:
    """One cached part of an entry's record.

    Attributes
    ----------
    path : Path
        Its cache file.
    key : str
        What was asked (`workbench.record_cache.controller_key`): the part is reused while the key is the same
        and none of the files it depended on changed.
    code : tuple of str
        The modules that compute it (roots of its import closure beside the entry's own module).
    work : callable
        ``work() -> dict`` computes the part.
    store_if : callable, optional
        ``store_if(part) -> bool``: store only such parts (a failed run is retried next time).
    """

    path: Path
    key: str
    code: tuple[str, ...]
    work: Callable[[], dict[str, Any]]
    store_if: Callable[[dict[str, Any]], bool] | None = None


@dataclass(frozen=True)
class CompareJob:
    """What one compare call asks of every entry: the system, seeds, where the reports go, and how (``force``:
    recompute every part; ``progress``: ``progress("<entry>: <stage>", done, total)``; ``resampled_seeds``: the
    held-out seeds of the v2 suite's resampled grid, none by default)."""

    target: System
    seeds: tuple[int, ...]
    bound: float | None
    robustness: bool
    base: Path
    out: Path
    force: bool
    progress: Progress | None
    animations: bool
    published: bool = True
    resampled_seeds: tuple[int, ...] = ()

    @property
    def system(self) -> str:
        """The system's name."""
        return self.target.name

    def key(self, spec: str, bound: float, *, seed: int | None, robustness: bool, protocol: str) -> str:
        """The cache key of one part of ``spec``'s record (`workbench.record_cache.controller_key`)."""
        return controller_key(spec, system=self.target, seed=seed, bound=bound, robustness=robustness,
                              protocol=protocol)  # fmt: skip

    def reuse(self, part: Part, built: Built, cached: bool) -> tuple[dict[str, Any], bool]:
        """The stored ``part`` or a fresh one (`workbench.record_cache.reused_or_computed`), and whether it was
        computed."""
        return reused_or_computed(part.path, part.key, part.work, built, evaluation=part.code, outputs=self.out,
                                  force=self.force, cached=cached, store_if=part.store_if)  # fmt: skip

    def reporter(self, spec: str) -> Callable[[str, int, int], None] | None:
        """``report(stage, done, total)`` of one entry, or None without progress."""
        progress = self.progress
        return (lambda stage, done, total: progress(f"{spec}: {stage}", done, total)) if progress else None


class Suite(ABC):
    """A protocol suite: its protocols, the API's verbs on them and what `workbench compare` does of an entry.

    Subclasses set `name` (the protocol version on the board), `bound_label` (the control bound's name and unit)
    and `robustness_protocols` (``--protocol`` names of `robustness`, the first the default).
    """

    name: str = ""
    #: Its short name (``workbench compare --suite``).
    key: str = ""
    bound_label: str = ""
    robustness_protocols: tuple[str, ...] = ()
    #: Names of the reference rows (`references`): their cached parts are files like an entry's.
    reference_names: tuple[str, ...] = ()

    # -- the API's verbs ---------------------------------------------------------------------------------------

    @abstractmethod
    def bound(self, source: ControllerSource, target: System, given: float | None) -> float:
        """The control bound an entry runs under: ``given`` when not None, else the entry's or the system's."""

    @abstractmethod
    def default_scenario(self, target: System, controller: ControllerSource, bound: float | None) -> Scenario:
        """The scenario of ``workbench.simulate`` without scenarios: the suite's nominal plant."""

    @abstractmethod
    def score(self, controller: Any, target: System, bound: float,
              progress: Callable[[int, int], None] | None = None) -> Any:  # fmt: skip
        """Run the suite's performance protocol on a built controller; a result with ``score``, ``trajectory``,
        ``as_dict()`` and ``to_frame()``."""

    @abstractmethod
    def score_trajectory(self, trajectory: Trajectory, target: System, bound: float | None) -> Any:
        """Score a given trajectory under the performance protocol (the result of `score`)."""

    @abstractmethod
    def read_trajectory(self, path: Path, target: System) -> Trajectory:
        """A trajectory CSV in the suite's format."""

    def plot_trajectory(self, result: Any, path: Path, title: str) -> None:
        """The time-series plot of a `score` result (PNG): the double pendulum's by default."""
        from workbench.plotting import plot_trajectory

        plot_trajectory(result.trajectory, path, title=title)

    @abstractmethod
    def robustness(self, controller: Any, target: System, *, protocol: str, seed: int, bound: float,
                   perturbations: Any = None, progress: Callable[[str, int, int], None] | None = None
                   ) -> Any:  # fmt: skip
        """Run robustness protocol ``protocol`` on a built controller under ``seed``; a result with
        ``summary()``, ``to_json()`` and ``to_frame()``."""

    def check_robustness(self, protocol: str, *, perturbations: bool, ray: bool) -> None:
        """Raise `ConfigError` when ``protocol`` or an option does not apply to this suite."""
        if protocol not in self.robustness_protocols:
            raise ConfigError(f"--protocol must be one of {', '.join(self.robustness_protocols)} on this system, "
                              f"got {protocol!r}")  # fmt: skip

    def robustness_title(self, protocol: str) -> str:
        """How a robustness protocol is named in a table's title."""
        return protocol

    def robustness_on_ray(self, spec: str, target: System, seeds: Sequence[int], bound: float, perturbations: Any,
                          backend: RayBackend, protocol: str = "v2") -> dict[int, Any]:  # fmt: skip
        """Every seed's grid on Ray (where the suite has a Ray backend)."""
        raise ConfigError(f"the {target.name}'s robustness runs locally: drop --backend ray")

    # -- workbench compare ------------------------------------------------------------------------------------

    def check_compare(self, job: CompareJob, ray: RayBackend | None) -> None:
        """Raise `ConfigError` when an option of the compare does not apply to this suite."""
        return None

    def submit(self, named: Mapping[str, ControllerSource], job: CompareJob, backend: RayBackend) -> Remote:
        """Send the entries' uncached grids to Ray at once (none by default)."""
        return {}

    @abstractmethod
    def entry(self, spec: str, source: ControllerSource, bound: float, job: CompareJob, remote: Remote
              ) -> tuple[Record, bool]:  # fmt: skip
        """One entry's record, each part reused when cached, and whether anything was computed."""

    @abstractmethod
    def failed(self, spec: str, bound: float | None, job: CompareJob, status: str, error: str) -> Record:
        """The row of an entry that failed (``status`` "failed") or could not run (``"skipped"``)."""

    def references(self, job: CompareJob) -> list[tuple[Record, bool | None]]:
        """Reference rows (not entries), each with whether it was computed (None: read from shipped data, neither
        computed nor cached); none by default."""
        return []

    def published(self, job: CompareJob) -> tuple[Record, ...]:
        """Published rows beside the computed ones (none by default)."""
        return ()

    @abstractmethod
    def board(self, records: Sequence[Record], published: Sequence[Record] = ()) -> pd.DataFrame:
        """The leaderboard of the records (its CSV)."""

    @abstractmethod
    def markdown(self, frame: pd.DataFrame, job: CompareJob, notes: Sequence[str]) -> str:
        """``leaderboard.md``: the header (what the columns mean) and the table."""

    def finish(self, frame: pd.DataFrame, job: CompareJob, computed: Sequence[str]) -> None:
        """Anything written from the whole board (e.g. the best entry's animation); nothing by default."""
        return None

    def summary_columns(self) -> tuple[str, ...]:
        """The board's columns in a notebook's table of a compare result."""
        return ("Rank", "Controller", "Status")


@cache
def _load(reference: str) -> Suite:
    module, _, attr = reference.partition(":")
    suite = getattr(importlib.import_module(module), attr)
    if not isinstance(suite, Suite):
        raise TypeError(f"{reference} is not a Suite")
    return suite


def suite_of(system: System, name: str | None = None) -> Suite:
    """The suite a system names (``System.suite``; with ``name``, the one of its suites of that short name or
    protocol name, ``System.other_suites`` included), imported once.

    Raises
    ------
    ConfigError
        The system has no suite called ``name``; the message lists its suites.
    """
    target = system
    if name is None:
        return _load(target.suite)
    suites = [_load(reference) for reference in (target.suite, *target.other_suites)]
    for suite in suites:
        if name in (suite.key, suite.name):
            return suite
    known = ", ".join(suite.key for suite in suites)
    raise ConfigError(f"the {target.name} has no suite {name!r}; its suites: {known}")


def board_folder(out: Path, target: System, suite: Suite) -> Path:
    """Where a board of ``suite`` goes under ``out``: ``out/<system>`` for the system's own suite,
    ``out/<system>-<suite key>`` for another (the v3 boards: ``reports/acrobot-v3``)."""
    return out / (target.name if suite is _load(target.suite) else f"{target.name}-{suite.key}")


def robustness_runs_path(folder: Path, seed: int) -> Path:
    """Where a controller's per-run robustness results of ``seed`` are (gzip-compressed JSON)."""
    return folder / "robustness" / f"seed-{seed}.json.gz"


def load_robustness_runs(folder: Path, seeds: Sequence[int]) -> dict[int, list[dict[str, Any]]]:
    """Per-run results of each seed that has them (each result's ``to_json()["runs"]``)."""
    runs = {}
    for seed in seeds:
        path = robustness_runs_path(folder, seed)
        if path.is_file():
            runs[seed] = json.loads(gzip.decompress(path.read_bytes()))["runs"]
    return runs


def seed_text(seeds: Sequence[int]) -> str:
    """``0-4`` for a run of consecutive seeds, else ``0, 3, 5``."""
    if len(seeds) > 2 and list(seeds) == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return ", ".join(str(s) for s in seeds)
