"""`workbench compare`: run controllers through both v2 protocols, cache the results, write the reports.

Layout under ``out/<system>/``::

    leaderboard.csv, leaderboard.md       one row per controller, sorted by final score
    <controller>/trajectory.csv.gz        the performance run in the official format (gzip)
    <controller>/timeseries.png, robustness.png, swingup.gif, robustness.json
    cache/<controller>.json               the result record and the key it was computed for

A controller's record is reused when its key (controller spec, protocol version, seed, plant torque, whether
robustness was run, the plug-in file's hash) is unchanged and so is every file it depended on: the record
lists, with their hashes, the project's modules loaded when it was computed and the files opened while it was
computed (its data: trajectories, policies, ...). An edit elsewhere does not invalidate it. Records are written
atomically after each controller, so an interrupted compare resumes where it stopped; a controller that fails
gets a row with the reason and the others are still ranked.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING, Any

from models.errors import ConfigError
from models.parameters import check_system
from models.tables import atomic_write
from workbench import registry
from workbench.leaderboard import leaderboard_frame, to_markdown
from workbench.protocols import PROTOCOL_VERSION

if TYPE_CHECKING:
    import pandas as pd

    from workbench.registry import ControllerSource

__all__ = ["CompareResult", "compare", "controller_key", "slug"]

_ROOT = Path(__file__).resolve().parents[1]
_VERSIONED = ("numpy", "casadi", "pin", "control", "torch", "stable-baselines3")


def slug(spec: str) -> str:
    """File-system name of a controller spec."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", spec).strip("_") or "controller"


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
#: Modules loaded on the way to a compare that cannot change a result: the command line and the public API's
#: entrance (they only hand the arguments on), and the leaderboard formatter (it builds the tables from the
#: stored records every time).
_NOT_RESULT_MODULES = ("workbench/__init__.py", "workbench/api.py", "workbench/cli.py", "workbench/leaderboard.py")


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
        path = _ROOT / rel
        if not path.is_file() or hashlib.sha256(path.read_bytes()).hexdigest() != digest:
            return False
    return True


def controller_key(spec: str, *, system: str, seed: int, plant_torque: float, robustness: bool) -> str:
    """Cache key of a controller's result (see the module docstring; the dependencies are checked apart)."""
    parts = {"spec": spec, "system": system, "seed": seed, "plant_torque": plant_torque, "robustness": robustness,
             "protocol": PROTOCOL_VERSION}  # fmt: skip
    target = spec.rpartition(":")[0]
    if target.endswith(".py") and Path(target).is_file():
        parts["plugin"] = _hash_paths([Path(target).resolve()])
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


def _versions() -> dict[str, str]:
    out = {}
    for name in _VERSIONED:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "-"
    return out


def _git_commit() -> str:
    try:
        proc = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=_ROOT, capture_output=True, text=True,
                              timeout=10)  # fmt: skip
        return proc.stdout.strip() if proc.returncode == 0 else ""
    except (OSError, subprocess.SubprocessError):
        return ""


@dataclass(frozen=True)
class CompareResult:
    """What a compare produced: the records (one per controller) and the report paths."""

    records: tuple[dict[str, Any], ...]
    leaderboard_csv: Path
    leaderboard_md: Path
    computed: tuple[str, ...]
    reused: tuple[str, ...]

    def to_frame(self) -> pd.DataFrame:
        """The leaderboard (the rows of ``leaderboard.csv``), sorted by final score."""
        return leaderboard_frame(list(self.records))

    def _repr_html_(self) -> str:
        columns = ["Rank", "Controller", "RealAI Score", "Overall Robustness Score", "Final Score", "Status"]
        return str(self.to_frame()[columns].to_html(index=False))


Progress = Callable[[str, str, int, int], None]


def _evaluate(source: ControllerSource, spec: str, system: str, seed: int, plant_torque: float, robustness: bool,
              folder: Path, progress: Progress | None, animations: bool) -> dict[str, Any]:  # fmt: skip
    from workbench.plotting import animate_trajectory, plot_robustness, plot_trajectory
    from workbench.protocols import run_performance
    from workbench.robustness_grid import run_robustness
    from workbench.trajectory import write_trajectory_csv

    controller, _ = registry.build(source, system)
    report = (lambda stage, done, total: progress(spec, stage, done, total)) if progress else None
    perf = run_performance(controller, system, plant_torque=plant_torque,
                           progress=(lambda d, t: report("performance", d, t)) if report else None)  # fmt: skip
    traj = perf.trajectory
    write_trajectory_csv(traj, folder / "trajectory.csv.gz")  # the official CSV, gzip-compressed
    plot_trajectory(traj, folder / "timeseries.png", title=f"{spec} on the {system} ({PROTOCOL_VERSION})")
    if animations:
        animate_trajectory(traj, folder / "swingup.gif", title=f"{spec} ({system})")
    record: dict[str, Any] = {"performance": perf.criteria.as_dict(), "robustness": None}
    if traj.failure is not None:
        record["performance_failure"] = traj.failure
    if robustness:
        rob = run_robustness(controller, system, seed=seed, plant_torque=plant_torque,
                             progress=(lambda test, d, t: report(test, d, t)) if report else None)  # fmt: skip
        data = rob.to_json()
        atomic_write(folder / "robustness.json", json.dumps(data))
        plot_robustness(data["runs"], folder / "robustness.png", title=f"{spec} on the {system}: robustness")
        record["robustness"] = rob.scores.as_dict()
    return record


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


def compare(
    system: str,
    specs: Sequence[ControllerSource],
    *,
    out: str | os.PathLike[str] = "reports",
    seed: int = 0,
    plant_torque: float | None = None,
    robustness: bool = True,
    force: bool = False,
    progress: Progress | None = None,
    animations: bool = True,
) -> CompareResult:
    """Run (or reuse) every controller of ``specs`` and write the leaderboard of ``system``.

    Parameters
    ----------
    specs : sequence of str, controller objects or factories
        Specs are cached (see the module docstring); an object or a factory has no key to find it by next
        time, so it is computed on every call and its record is not cached.
    plant_torque : float, optional
        Plant torque limit on the actuated joint [Nm] for every entry; None: each entry's own
        (`workbench.registry.plant_torque`: 3 Nm for the learned policies, else 6 Nm).
    progress : callable, optional
        ``progress(controller, stage, done, total)`` during the simulations.
    animations : bool
        Write the swing-up GIF of each computed controller.
    """
    system = check_system(system)
    if not specs:
        raise ConfigError("compare needs at least one controller")
    base = Path(out) / system
    records: list[dict[str, Any]] = []
    computed, reused = [], []
    for spec, source in _named(specs).items():
        cached = isinstance(source, str)
        torque = registry.plant_torque(source, plant_torque)
        key = controller_key(spec, system=system, seed=seed, plant_torque=torque, robustness=robustness)
        cache = base / "cache" / f"{slug(spec)}.json"
        if cached and not force and cache.is_file():
            try:
                stored = json.loads(cache.read_text())
            except json.JSONDecodeError:
                stored = {}
            if stored.get("key") == key and _unchanged(stored.get("dependencies")):
                records.append(stored)
                reused.append(spec)
                continue
        record: dict[str, Any] = {"controller": spec, "system": system, "protocol": PROTOCOL_VERSION, "seed": seed,
                                  "plant_torque": torque, "key": key, "versions": _versions(),
                                  "git_commit": _git_commit()}  # fmt: skip
        try:
            _Opened.start()
            try:
                record |= _evaluate(source, spec, system, seed, torque, robustness, base / slug(spec), progress,
                                    animations)  # fmt: skip
            finally:
                record["dependencies"] = _dependencies(_Opened.stop(), Path(out))
            record["status"] = "ok" if "performance_failure" not in record else "failed"
            if record["status"] != "ok":
                record["error"] = record["performance_failure"]
            elif cached:  # only complete successes of specs are cached: a failure is retried next time
                atomic_write(cache, json.dumps(record, indent=1))
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # noqa: BLE001 - one controller's failure becomes its row; the others go on
            record |= {"status": "failed", "error": f"{type(exc).__name__}: {exc}".splitlines()[0]}
        records.append(record)
        computed.append(spec)
    frame = leaderboard_frame(records)
    csv_path, md_path = base / "leaderboard.csv", base / "leaderboard.md"
    atomic_write(csv_path, frame.to_csv(index=False))
    header = (
        f"# {system} leaderboard ({PROTOCOL_VERSION}, seed {seed})\n\nFinal score = mean of the RealAI "
        "performance score and the overall robustness score. Generated by `workbench compare`; do not edit.\n\n"
    )
    atomic_write(md_path, header + to_markdown(frame))
    _write_index(Path(out))
    return CompareResult(tuple(records), csv_path, md_path, tuple(computed), tuple(reused))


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
