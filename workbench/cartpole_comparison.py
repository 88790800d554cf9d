"""`workbench compare --system cartpole`: the cart-pole's leaderboard, from the caching steps of the v2 compare.

Layout under ``out/cartpole/`` (as the double pendulum's, `workbench.comparison`)::

    leaderboard.csv, leaderboard.md        one row per entry and the time-optimal bound, by swing-up time
    records.json                           the records behind them
    <controller>/trajectory.csv.gz         the swing-up run (columns time, s, theta, ds, dtheta, force)
    <controller>/timeseries.png, robustness.png
    <controller>/robustness/seed-K.json.gz the per-run results of each seed of our robustness grid
    <best>/swingup.gif                     the swing-up of the best-ranked entry (only that one)
    cache/<controller>.json, cache/<controller>/seed-K.json, cache/time-optimal.json

Each entry runs the ``cartpole-swingup`` protocol and, with robustness, our grid
(`workbench.cartpole_protocol`) under every seed; each part is cached and reused under the same rules as the v2
compare (its key, and every file it depended on unchanged). A registered entry whose data files are not there
yet (`workbench.registry.missing_files`) gets a ``skipped`` row and a note instead of a failure. The
limit of the score (`workbench.cartpole_protocol.score_limit_reference`: the earliest grid time from which the
tip can stay in the ball, its forces replayed through the simulator) is a reference row, with the time-optimal
swing-up to the upright at rest (``T*``) beside it.
"""

from __future__ import annotations

import gzip
import json
import os
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench import registry
from workbench.cartpole_protocol import FACTORS, ROBUSTNESS_VERSION, SWINGUP_VERSION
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
from workbench.leaderboard import cartpole_leaderboard_frame, cartpole_markdown
from workbench.models.errors import ConfigError
from workbench.models.systems import CARTPOLE, System, get_system
from workbench.models.tables import atomic_write
from workbench.record_cache import Built, controller_key, seed_cache
from workbench.registry import slug
from workbench.site import write_site

if TYPE_CHECKING:
    import pandas as pd

    from workbench.cartpole_protocol import SwingupResult
    from workbench.registry import ControllerSource

__all__ = ["REFERENCE", "compare_cartpole"]

#: The modules that run the swing-up part and a seed's grid (`workbench.record_cache`: the roots of their import
#: closure beside the entry's own module).
_SWINGUP_CODE = ("workbench.cartpole_protocol", "workbench.trajectory", "workbench.plotting")
_GRID_CODE = ("workbench.cartpole_protocol",)

#: Name of the reference row (the limit of the swing-up time, not an entry).
REFERENCE = "time-optimal limit"
_FACTOR_LABELS = {"cart_mass": "cart mass / nominal", "pole_mass": "pole mass / nominal",
                  "pole_length": "pole length / nominal", "cart_friction": "cart friction bc [N s/m]",
                  "pole_friction": "pole friction bp [N m s/rad]", "velocity_noise": "velocity noise std",
                  "force_noise": "force noise std [N]", "delay": "measurement delay [steps of 10 ms]"}  # fmt: skip


def _write_swingup(result: SwingupResult, folder: Path, title: str) -> None:
    from workbench.plotting import plot_cartpole_trajectory
    from workbench.trajectory import write_trajectory_csv

    write_trajectory_csv(result.trajectory, folder / "trajectory.csv.gz", model=CARTPOLE)
    plot_cartpole_trajectory(result.trajectory, folder / "timeseries.png", pole_length=result.pole_length,
                             swingup_time=result.swingup_time, title=title)  # fmt: skip


def _swingup_part(built: Built, spec: str, target: System, bound: float, folder: Path, report: Any
                  ) -> dict[str, Any]:  # fmt: skip
    from workbench.cartpole_protocol import run_swingup

    result = run_swingup(built.get(), target, force_limit=bound,
                         progress=(lambda d, t: report("swing-up", d, t)) if report else None)  # fmt: skip
    _write_swingup(result, folder, f"{spec} on the {target.name} ({SWINGUP_VERSION})")
    part: dict[str, Any] = {"swingup": result.as_dict()}
    if result.trajectory.failure is not None:
        part["swingup_failure"] = result.trajectory.failure
    return part


def _grid_part(built: Built, target: System, seed: int, bound: float, folder: Path, report: Any) -> dict[str, Any]:
    from workbench.cartpole_protocol import run_cartpole_robustness

    result = run_cartpole_robustness(built.get(), target, seed=seed, force_limit=bound,
                                     progress=(lambda d, t: report(f"robustness seed {seed}", d, t)) if report
                                     else None)  # fmt: skip
    data = json.dumps(result.to_json()).encode()
    atomic_write(robustness_runs_path(folder, seed), gzip.compress(data, mtime=0))
    return {"seed": seed, "scores": result.scores}


def _entry(
    spec: str, source: ControllerSource, target: System, bound: float, job: CompareJob
) -> tuple[dict[str, Any], bool]:
    """One entry's record (the swing-up, then each seed's grid, each reused when cached) and whether anything
    was computed; only successes of specs are cached."""
    from workbench.plotting import plot_cartpole_robustness

    cached, folder, built = isinstance(source, str), job.base / slug(spec), Built(source, target.name)
    progress = job.progress
    report = (lambda stage, done, total: progress(spec, stage, done, total)) if progress else None
    key = controller_key(spec, system=target.name, seed=None, plant_torque=bound, robustness=False,
                         protocol=SWINGUP_VERSION)  # fmt: skip
    record: dict[str, Any] = {"controller": spec, "system": target.name, "protocol": SWINGUP_VERSION,
                              "robustness_protocol": ROBUSTNESS_VERSION, "force_limit": bound, "key": key}  # fmt: skip
    part, fresh = job.reuse(job.base / "cache" / f"{slug(spec)}.json", key,
                            partial(_swingup_part, built, spec, target, bound, folder, report), built, _SWINGUP_CODE,
                            cached, store_if=lambda part: "swingup_failure" not in part)  # fmt: skip
    record |= {k: part[k] for k in ("swingup", "provenance", "dependencies") if k in part}
    if "swingup_failure" in part:
        return record | {"status": "failed", "error": part["swingup_failure"], "seeds": []}, True
    per_seed: dict[str, dict[str, float]] = {}
    platforms = {part["provenance"]["platform"]}
    for seed in job.seeds if job.robustness else ():
        seed_key = controller_key(spec, system=target.name, seed=seed, plant_torque=bound, robustness=True,
                                  protocol=ROBUSTNESS_VERSION)  # fmt: skip
        work = partial(_grid_part, built, target, seed, bound, folder, report)
        rob, computed = job.reuse(seed_cache(job.base, spec, seed), seed_key, work, built, _GRID_CODE, cached)
        fresh |= computed
        per_seed[str(seed)] = rob["scores"]
        platforms.add(rob["provenance"]["platform"])
    if per_seed and (fresh or not (folder / "robustness.png").is_file()):
        plot_cartpole_robustness(load_robustness_runs(folder, job.seeds), folder / "robustness.png",
                                 factors={f: _FACTOR_LABELS[f] for f in FACTORS},
                                 title=f"{spec} on the {target.name}: {ROBUSTNESS_VERSION} (ours), "
                                 f"{len(per_seed)} seed(s)")  # fmt: skip
    record |= {"status": "ok", "seeds": [int(s) for s in per_seed], "robustness_seeds": per_seed,
               "platforms": sorted(platforms)}  # fmt: skip
    return record, fresh


def _reference_part(target: System, bound: float, folder: Path) -> dict[str, Any]:
    from workbench.cartpole_protocol import score_limit_reference

    result, limit = score_limit_reference(target, bound)
    _write_swingup(result, folder, f"the score's limit on the {target.name}: {limit.score:.2f} s (T* = "
                                   f"{limit.t_star:.3f} s to the upright at rest)")  # fmt: skip
    return {"swingup": result.as_dict(), "t_star": limit.t_star, "t_star_score": limit.t_star_score}


def _reference(target: System, bound: float, job: CompareJob) -> tuple[dict[str, Any], bool]:
    """The score limit's row (`workbench.cartpole_protocol.score_limit_reference`), cached."""
    key = controller_key(REFERENCE, system=target.name, seed=None, plant_torque=bound, robustness=False,
                         protocol=SWINGUP_VERSION)  # fmt: skip
    built = Built(REFERENCE, target.name)  # nothing to build: it only carries no opened files
    work = partial(_reference_part, target, bound, job.base / slug(REFERENCE))
    part, fresh = job.reuse(job.base / "cache" / f"{slug(REFERENCE)}.json", key, work, built, _GRID_CODE, True)
    record = {"controller": REFERENCE, "source": "reference", "system": target.name, "protocol": SWINGUP_VERSION,
              "force_limit": bound, "key": key, "status": "ok", "seeds": [], "t_star": part["t_star"],
              "t_star_score": part["t_star_score"],
              **{k: part[k] for k in ("swingup", "provenance", "dependencies")}}  # fmt: skip
    return record, fresh


def _failed(spec: str, target: System, bound: float, status: str, error: str) -> dict[str, Any]:
    return {"controller": spec, "system": target.name, "protocol": SWINGUP_VERSION, "force_limit": bound,
            "status": status, "error": error, "seeds": []}  # fmt: skip


def _records(named: dict[str, ControllerSource], target: System, bound: float, job: CompareJob
             ) -> tuple[list[dict[str, Any]], list[str], list[str], list[str]]:  # fmt: skip
    """Every entry's record (a failure or a skip becomes its row), which were computed, reused, and the notes."""
    records: list[dict[str, Any]] = []
    computed: list[str] = []
    reused: list[str] = []
    notes: list[str] = []
    for spec, source in named.items():
        missing = registry.missing_files(spec) if isinstance(source, str) else ()
        if missing:
            why = f"{', '.join(missing)} not there yet"
            records.append(_failed(spec, target, bound, "skipped", why))
            notes.append(f"{spec}: skipped ({why})")
            continue
        try:
            record, fresh = _entry(spec, source, target, bound, job)
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # noqa: BLE001 - one entry's failure becomes its row; the others go on
            record, fresh = _failed(spec, target, bound, "failed", f"{type(exc).__name__}: {exc}".splitlines()[0]), True
        records.append(record)
        (computed if fresh else reused).append(spec)
    return records, computed, reused, notes


def _best_gif(frame: pd.DataFrame, base: Path, fresh: set[str], animations: bool) -> None:
    """The swing-up GIF of the best-ranked entry that swings up (the reference row aside), and no other."""
    import math

    from workbench.plotting import animate_cartpole
    from workbench.trajectory import read_trajectory_csv

    ranked = frame[(frame["Source"] == "workbench") & (frame["Status"] == "ok")]
    best = next((c for c, t in zip(ranked["Controller"], ranked["Swing-up Time [s]"], strict=True)
                 if math.isfinite(t)), None)  # fmt: skip
    for gif in base.glob("*/swingup.gif"):
        if best is None or gif.parent.name != slug(best):
            gif.unlink()
    if best is None or not animations:
        return
    folder = base / slug(best)
    if best in fresh or not (folder / "swingup.gif").is_file():
        traj = read_trajectory_csv(folder / "trajectory.csv.gz", n_rows=None, model=CARTPOLE)
        length = get_system(base.name).nominal_parameters(None).L
        animate_cartpole(traj, folder / "swingup.gif", pole_length=length, title=f"{best} (cartpole)")


def compare_cartpole(
    system: str,
    specs: Sequence[ControllerSource],
    *,
    out: str | os.PathLike[str] = "reports",
    seeds: Sequence[int] = (0,),
    force_limit: float | None = None,
    robustness: bool = True,
    force: bool = False,
    progress: Progress | None = None,
    animations: bool = True,
) -> CompareResult:
    """Run (or reuse) every entry of ``specs`` on the cart-pole's protocols and write its leaderboard.

    Parameters
    ----------
    system : str
        A system with the ``cartpole-swingup`` protocol.
    specs : sequence of str, controller objects or factories
        Specs are cached; objects and factories are computed on every call.
    seeds : sequence of int
        Seeds of our robustness grid (each cached on its own).
    force_limit : float, optional
        Force bound of the plant [N] (None: the nominal 2.5 N).
    robustness : bool
        Run our robustness grid under ``seeds``; False: the swing-up only.
    animations : bool
        Write the best entry's swing-up GIF.
    """
    target = get_system(system)
    if not specs:
        raise ConfigError("compare needs at least one controller")
    seeds = tuple(dict.fromkeys(int(s) for s in seeds))
    if robustness and not seeds:
        raise ConfigError("compare with robustness needs at least one seed")
    bound = float(target.nominal_parameters(force_limit).force_limit)
    base = Path(out) / target.name
    job = CompareJob(target.name, seeds, force_limit, robustness, base, Path(out), force, progress, animations)
    records, computed, reused, notes = _records(named_sources(specs), target, bound, job)
    reference, fresh = _reference(target, bound, job)
    records.append(reference)
    (computed if fresh else reused).append(REFERENCE)
    frame = cartpole_leaderboard_frame(records)
    _best_gif(frame, base, set(computed), animations)
    csv_path, md_path = base / "leaderboard.csv", base / "leaderboard.md"
    atomic_write(csv_path, frame.to_csv(index=False))
    atomic_write(md_path, _markdown_header(target, seeds if robustness else (), notes) + cartpole_markdown(frame))
    shown = [{k: v for k, v in r.items() if k != "dependencies"} for r in records]
    atomic_write(base / "records.json", json.dumps(shown, indent=1))
    write_index(Path(out))
    write_site(Path(out))
    return CompareResult(tuple(records), csv_path, md_path, tuple(computed), tuple(reused),
                         board=cartpole_leaderboard_frame, notes=tuple(notes))  # fmt: skip


def _markdown_header(target: System, seeds: Sequence[int], notes: Sequence[str]) -> str:
    shown = f"our robustness grid over {len(seeds)} seed(s) ({seed_text(seeds)})" if seeds else "no robustness run"
    lines = "".join(f"- {note}\n" for note in notes)
    return (
        f"# {target.name} leaderboard ({SWINGUP_VERSION}, {shown})\n\nRanked by the swing-up time of the EvolSAC "
        "paper (section 4.1): the first time on the 0.05 s grid from which the pole tip stays within 0.1 m of the "
        "upright tip until T = 3 s, from hanging at rest under |u| <= 2.5 N (`inf`: no swing-up). The robustness "
        f"columns are ours ({ROBUSTNESS_VERSION}, not the paper's): the share of successful swing-ups when one "
        "factor at a time is varied (7 values each; the noises 3 seeded repetitions per level), as mean ± the "
        "half-width of the 95 % interval over the seeds; Overall Robustness is their mean. The `reference` row is "
        "the limit of the swing-up time on this plant under the force bound, not an entry: the earliest grid time "
        "from which the tip can stay in the ball (controllers/cartpole_score_limit.py, IPOPT), its forces "
        "replayed open loop through the simulator; the time-optimal swing-up to the upright at rest "
        "(controllers/min_time.py, T* 1.615 s) scores 1.45 s. Generated by `workbench compare --system "
        "cartpole`; do not edit.\n\n" + (f"Left out:\n\n{lines}\n" if notes else "")
    )
