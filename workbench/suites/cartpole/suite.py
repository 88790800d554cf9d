"""The cart-pole suite: the EvolSAC paper's swing-up protocol, our robustness grid and the limit of the score.

Layout of an entry under ``out/cartpole/`` (written by `workbench.comparison.compare`)::

    <controller>/trajectory.csv.gz         the swing-up run (columns time, s, theta, ds, dtheta, force)
    <controller>/timeseries.png, robustness.png
    <controller>/robustness/seed-K.json.gz the per-run results of each seed of our robustness grid
    <best>/swingup.gif                     the swing-up of the best-ranked entry (only that one)
    cache/<controller>.json, cache/<controller>/seed-K.json, cache/time-optimal-limit.json

Each entry runs the swing-up protocol and, with robustness, our grid (`workbench.suites.cartpole.protocol`) under
every seed. The limit of the score (`workbench.suites.cartpole.protocol.score_limit_reference`: the earliest
grid time from which the tip can stay in the ball, its forces replayed through the simulator) is a reference
row, with the time-optimal swing-up to the upright at rest (``T*``) beside it.
"""

from __future__ import annotations

import gzip
import json
import math
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench.errors import ConfigError
from workbench.models.systems import CARTPOLE, System
from workbench.models.tables import atomic_write
from workbench.record_cache import Built, seed_cache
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
from workbench.suites.cartpole.protocol import FACTORS, ROBUSTNESS_VERSION, SWINGUP_VERSION

if TYPE_CHECKING:
    import pandas as pd

    from workbench.distributed import RayBackend
    from workbench.registry import ControllerSource
    from workbench.simulator import Scenario
    from workbench.suites.cartpole.protocol import CartPoleRobustnessResult, SwingupResult
    from workbench.trajectory import Trajectory

__all__ = ["REFERENCE", "SUITE", "CartPoleSuite"]

#: The modules that run the swing-up part and a seed's grid (`workbench.record_cache`: the roots of their import
#: closure beside the entry's own module).
_SWINGUP_CODE = ("workbench.suites.cartpole.protocol", "workbench.trajectory", "workbench.plotting")
_GRID_CODE = ("workbench.suites.cartpole.protocol",)

#: Name of the reference row (the limit of the swing-up time, not an entry).
REFERENCE = "time-optimal limit"
_FACTOR_LABELS = {"cart_mass": "cart mass / nominal", "pole_mass": "pole mass / nominal",
                  "pole_length": "pole length / nominal", "cart_friction": "cart friction bc [N s/m]",
                  "pole_friction": "pole friction bp [N m s/rad]", "velocity_noise": "velocity noise std",
                  "force_noise": "force noise std [N]", "delay": "measurement delay [steps of 10 ms]"}  # fmt: skip
Report = Callable[[str, int, int], None] | None


def _write_swingup(result: SwingupResult, folder: Path, title: str) -> None:
    from workbench.plotting import plot_cartpole_trajectory
    from workbench.trajectory import write_trajectory_csv

    write_trajectory_csv(result.trajectory, folder / "trajectory.csv.gz", model=CARTPOLE)
    plot_cartpole_trajectory(result.trajectory, folder / "timeseries.png", pole_length=result.pole_length,
                             swingup_time=result.swingup_time, title=title)  # fmt: skip


def _swingup_part(built: Built, spec: str, target: System, bound: float, folder: Path, report: Report
                  ) -> dict[str, Any]:  # fmt: skip
    from workbench.suites.cartpole.protocol import run_swingup

    result = run_swingup(built.get(), target, bound=bound,
                         progress=(lambda d, t: report("swing-up", d, t)) if report else None)  # fmt: skip
    _write_swingup(result, folder, f"{spec} on the {target.name} ({SWINGUP_VERSION})")
    part: dict[str, Any] = {"swingup": result.as_dict()}
    if result.trajectory.failure is not None:
        part["swingup_failure"] = result.trajectory.failure
    return part


def _grid_part(built: Built, target: System, seed: int, bound: float, folder: Path, report: Report
               ) -> dict[str, Any]:  # fmt: skip
    from workbench.suites.cartpole.protocol import run_cartpole_robustness

    result = run_cartpole_robustness(built.get(), target, seed=seed, bound=bound,
                                     progress=(lambda d, t: report(f"robustness seed {seed}", d, t)) if report
                                     else None)  # fmt: skip
    data = json.dumps(result.to_json()).encode()
    atomic_write(robustness_runs_path(folder, seed), gzip.compress(data, mtime=0))
    return {"seed": seed, "scores": result.scores}


def _reference_part(target: System, bound: float, folder: Path) -> dict[str, Any]:
    from workbench.suites.cartpole.protocol import score_limit_reference

    result, limit = score_limit_reference(target, bound)
    _write_swingup(result, folder, f"the score's limit on the {target.name}: {limit.score:.2f} s (T* = "
                                   f"{limit.t_star:.3f} s to the upright at rest)")  # fmt: skip
    return {"swingup": result.as_dict(), "t_star": limit.t_star, "t_star_score": limit.t_star_score}


class CartPoleSuite(Suite):
    """The cart-pole's suite: the swing-up (the paper's time on the 0.05 s grid) and our robustness grid (84
    runs, one factor at a time; not the paper's), with the score's limit as a reference row."""

    name = SWINGUP_VERSION
    key = "cartpole"
    bound_label = "bound [N]"
    robustness_protocols = ("v2", ROBUSTNESS_VERSION)  # "v2": the CLI's default name, our grid here
    reference_names = (REFERENCE,)

    # -- the API's verbs ---------------------------------------------------------------------------------------

    def bound(self, source: ControllerSource, target: System, given: float | None) -> float:
        return float(target.nominal_parameters(given).force_limit)

    def default_scenario(self, target: System, controller: ControllerSource, bound: float | None) -> Scenario:
        from workbench.simulator import Scenario

        return Scenario(plant=target.nominal_parameters(bound), label="nominal")

    def score(self, controller: Any, target: System, bound: float,
              progress: Callable[[int, int], None] | None = None) -> SwingupResult:  # fmt: skip
        from workbench.suites.cartpole.protocol import run_swingup

        return run_swingup(controller, target, bound=bound, progress=progress)

    def score_trajectory(self, trajectory: Trajectory, target: System, bound: float | None) -> SwingupResult:
        from workbench.suites.cartpole.protocol import score_swingup

        return score_swingup(trajectory, target.nominal_parameters(bound), target)

    def read_trajectory(self, path: Path, target: System) -> Trajectory:
        from workbench.trajectory import read_trajectory_csv

        return read_trajectory_csv(path, n_rows=None, model=target.model)

    def plot_trajectory(self, result: Any, path: Path, title: str) -> None:
        from workbench.plotting import plot_cartpole_trajectory

        plot_cartpole_trajectory(result.trajectory, path, pole_length=result.pole_length,
                                 swingup_time=result.swingup_time, title=title)  # fmt: skip

    def robustness(self, controller: Any, target: System, *, protocol: str, seed: int, bound: float,
                   perturbations: Any = None, progress: Callable[[str, int, int], None] | None = None
                   ) -> CartPoleRobustnessResult:  # fmt: skip
        from workbench.suites.cartpole.protocol import run_cartpole_robustness

        self.check_robustness(protocol, perturbations=perturbations is not None, ray=False)
        report = (lambda done, total: progress("grid", done, total)) if progress else None
        return run_cartpole_robustness(controller, target, seed=seed, bound=bound, progress=report)

    def check_robustness(self, protocol: str, *, perturbations: bool, ray: bool) -> None:
        if protocol not in self.robustness_protocols or perturbations or ray:
            raise ConfigError("the cart-pole has one robustness grid of its own: drop --protocol, --perturbations "
                              "and --backend")  # fmt: skip

    def robustness_title(self, protocol: str) -> str:
        return f"{ROBUSTNESS_VERSION} (ours, not the paper's)"

    # -- workbench compare ------------------------------------------------------------------------------------

    def check_compare(self, job: CompareJob, ray: RayBackend | None) -> None:
        if ray is not None:
            raise ConfigError("the cart-pole's grid is one local batch of 84 runs: compare it without Ray")

    def entry(self, spec: str, source: ControllerSource, bound: float, job: CompareJob, remote: Remote
              ) -> tuple[Record, bool]:  # fmt: skip
        """The swing-up, then each seed's grid, each reused when cached; only successes of specs are cached."""
        target = job.target
        cached, folder, built, report = isinstance(source, str), job.base / slug(spec), Built(source, target), \
            job.reporter(spec)  # fmt: skip
        key = job.key(spec, bound, seed=None, robustness=False, protocol=SWINGUP_VERSION)
        record: Record = {"controller": spec, "system": target.name, "protocol": SWINGUP_VERSION,
                          "robustness_protocol": ROBUSTNESS_VERSION, "bound": bound, "key": key}  # fmt: skip
        work = partial(_swingup_part, built, spec, target, bound, folder, report)
        part, fresh = job.reuse(Part(job.base / "cache" / f"{slug(spec)}.json", key, _SWINGUP_CODE, work,
                                     lambda p: "swingup_failure" not in p), built, cached)  # fmt: skip
        record |= {k: part[k] for k in ("swingup", "provenance", "dependencies") if k in part}
        if "swingup_failure" in part:
            return record | {"status": "failed", "error": part["swingup_failure"], "seeds": []}, True
        per_seed: dict[str, dict[str, float]] = {}
        platforms = {part["provenance"]["platform"]}
        for seed in job.seeds if job.robustness else ():
            seed_key = job.key(spec, bound, seed=seed, robustness=True, protocol=ROBUSTNESS_VERSION)
            work = partial(_grid_part, built, target, seed, bound, folder, report)
            rob, computed = job.reuse(Part(seed_cache(job.base, spec, seed), seed_key, _GRID_CODE, work), built,
                                      cached)  # fmt: skip
            fresh |= computed
            per_seed[str(seed)] = rob["scores"]
            platforms.add(rob["provenance"]["platform"])
        if per_seed and (fresh or not (folder / "robustness.png").is_file()):
            from workbench.plotting import plot_cartpole_robustness

            plot_cartpole_robustness(load_robustness_runs(folder, job.seeds), folder / "robustness.png",
                                     factors={f: _FACTOR_LABELS[f] for f in FACTORS},
                                     title=f"{spec} on the {target.name}: {ROBUSTNESS_VERSION} (ours), "
                                     f"{len(per_seed)} seed(s)")  # fmt: skip
        record |= {"status": "ok", "seeds": [int(s) for s in per_seed], "robustness_seeds": per_seed,
                   "platforms": sorted(platforms)}  # fmt: skip
        return record, fresh

    def failed(self, spec: str, bound: float | None, job: CompareJob, status: str, error: str) -> Record:
        return {"controller": spec, "system": job.system, "protocol": SWINGUP_VERSION, "bound": bound,
                "status": status, "error": error, "seeds": []}  # fmt: skip

    def references(self, job: CompareJob) -> list[tuple[Record, bool]]:
        """The score limit's row (`workbench.suites.cartpole.protocol.score_limit_reference`), cached."""
        target = job.target
        bound = self.bound(REFERENCE, target, job.bound)
        key = job.key(REFERENCE, bound, seed=None, robustness=False, protocol=SWINGUP_VERSION)
        built = Built(REFERENCE, target)  # nothing to build: it only carries no opened files
        work = partial(_reference_part, target, bound, job.base / slug(REFERENCE))
        part, fresh = job.reuse(Part(job.base / "cache" / f"{slug(REFERENCE)}.json", key, _GRID_CODE, work), built,
                                True)  # fmt: skip
        record = {"controller": REFERENCE, "source": "reference", "system": target.name, "protocol": SWINGUP_VERSION,
                  "bound": bound, "key": key, "status": "ok", "seeds": [], "t_star": part["t_star"],
                  "t_star_score": part["t_star_score"],
                  **{k: part[k] for k in ("swingup", "provenance", "dependencies")}}  # fmt: skip
        return [(record, fresh)]

    def board(self, records: Sequence[Record], published: Sequence[Record] = ()) -> pd.DataFrame:
        from workbench.leaderboard import cartpole_leaderboard_frame

        return cartpole_leaderboard_frame(list(records))

    def markdown(self, frame: pd.DataFrame, job: CompareJob, notes: Sequence[str]) -> str:
        from workbench.leaderboard import cartpole_markdown

        return _markdown_header(job.target, job.seeds if job.robustness else (), notes) + cartpole_markdown(frame)

    def finish(self, frame: pd.DataFrame, job: CompareJob, computed: Sequence[str]) -> None:
        """The swing-up GIF of the best-ranked entry that swings up (the reference row aside), and no other."""
        from workbench.plotting import animate_cartpole
        from workbench.trajectory import read_trajectory_csv

        ranked = frame[(frame["Source"] == "workbench") & (frame["Status"] == "ok")]
        best = next((c for c, t in zip(ranked["Controller"], ranked["Swing-up Time [s]"], strict=True)
                     if math.isfinite(t)), None)  # fmt: skip
        for gif in job.base.glob("*/swingup.gif"):
            if best is None or gif.parent.name != slug(best):
                gif.unlink()
        if best is None or not job.animations:
            return
        folder = job.base / slug(best)
        if best in computed or not (folder / "swingup.gif").is_file():
            traj = read_trajectory_csv(folder / "trajectory.csv.gz", n_rows=None, model=CARTPOLE)
            length = job.target.nominal_parameters(None).L
            animate_cartpole(traj, folder / "swingup.gif", pole_length=length, title=f"{best} (cartpole)")

    def summary_columns(self) -> tuple[str, ...]:
        return ("Rank", "Controller", "Source", "Swing-up Time [s]", "Overall Robustness", "Status")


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


#: The cart-pole's suite (`workbench.models.systems.System.suite`).
SUITE = CartPoleSuite()
