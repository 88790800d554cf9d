"""Make the shipped limit runs of the v2 performance score (``controllers/data/score_limit/``).

For each system: each start (a registered entry's performance run) goes through
`workbench.controllers.v2_score_limit.scan_score_limit` (the swing-up time scanned on the 2 ms grid, the smooth criteria
optimised by IPOPT); the best optimiser score over the starts is recorded through the simulator
(`workbench.suites.v2.score_limit.record_limit_run`), replayed open loop and scored; the run and a JSON sidecar
(score, criteria, starts, scan, wall time, this command) are written.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 nice -n 10 .venv/bin/python -m benchmarks.v2_score_limit \
        --system pendubot --starts ilqr-riccati,evolsac,sac

A margined run (the reference of ``tvlqr-robust-limit-margin``, `workbench.controllers.robust_limit_margin`): the
shipped limit run as the only start (``--starts shipped``), solved at the given first up samples only
(``--first-up``, no scan; each solve warm started from the previous one, shifted), under a torque bound below
the plant's (``--torque-limit``), written to another folder::

    ... -m benchmarks.v2_score_limit --system acrobot --starts shipped --first-up 650,700 --torque-limit 5.4 \
        --out workbench/controllers/data/score_limit_margin
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from workbench.controllers.v2_score_limit import (
    LimitScan,
    V2LimitConfig,
    first_up_sample,
    read_shipped_limit,
    scan_score_limit,
    solve_fixed_swingup,
)
from workbench.models.systems import get_system
from workbench.registry import bound_of, make
from workbench.suites.v2.performance import run_performance
from workbench.suites.v2.score_limit import record_limit_run, replay_open_loop, write_limit

DEFAULT_STARTS = "ilqr-riccati,evolsac,sac"


def log(line: str) -> None:
    print(line, flush=True)


#: The start name that stands for the shipped limit run (`read_shipped_limit`) instead of a registered entry.
SHIPPED = "shipped"


def start_run(name: str, system: str) -> tuple[np.ndarray, np.ndarray, float]:
    """A start: states (5000, 4), torques (5000, 2) and score of a registered entry's performance run, or of
    the shipped limit run (``name`` `SHIPPED`)."""
    if name == SHIPPED:
        run, meta = read_shipped_limit(system)
        return run.x, run.u, float(meta["score"])
    result = run_performance(make(name, system), get_system(system), bound=bound_of(name))
    return result.trajectory.x, result.trajectory.u, result.score


def solve_at(config: V2LimitConfig, samples: list[int], x: np.ndarray, u: np.ndarray) -> LimitScan:
    """Solve at each first up sample of ``samples`` in turn, each warm started from the previous solution
    shifted to it (the first from the start ``x`` (5000, 4), ``u`` (5000, 2) shifted from its own first up
    sample); the best optimiser score of these, no scan."""
    began = time.perf_counter()
    attempts: dict[int, float | str] = {}
    best = None
    guess_x, guess_u, guess_j = x, u, first_up_sample(config, x)
    for j in samples:
        shift = guess_j - j  # > 0: the guess moves earlier
        xs, us = shifted(guess_x, guess_u, shift)
        result = solve_fixed_swingup(config, j, xs, us)
        if isinstance(result, str):
            attempts[j] = result
            log(f"  j {j} (t {j * config.dt:.3f} s): {result}")
            continue
        attempts[j] = result.score
        log(f"  j {j} (t {j * config.dt:.3f} s): S {result.score:.6f} {result.criteria} ({result.solve_time:.1f} s)")
        guess_x, guess_u, guess_j = result.x, result.u, j
        if best is None or result.score > best.score:
            best = result
    if best is None:
        raise SystemExit(f"{config.system}: IPOPT found no solution at {samples}: {attempts}")
    return LimitScan(best=best, attempts=attempts, solve_time=time.perf_counter() - began)


def shifted(x: np.ndarray, u: np.ndarray, shift: int) -> tuple[np.ndarray, np.ndarray]:
    """The run ``x`` (rows, 4), ``u`` (rows, 2) moved ``shift`` steps earlier (> 0) or later (< 0): the rest
    hanging at the start, the end state held with zero torque at the end."""
    if shift > 0:
        xs = np.concatenate([x[shift:], np.repeat(x[-1:], shift, axis=0)])
        us = np.concatenate([u[shift:], np.zeros((shift, 2))])
        xs[0] = 0.0
        return xs, us
    if shift < 0:
        return (np.concatenate([np.zeros((-shift, 4)), x[:shift]]),
                np.concatenate([np.zeros((-shift, 2)), u[:shift]]))  # fmt: skip
    return x, u


def limit_for(system: str, starts: list[str], coarse: int, settle: float, max_iter: int, out: Path | None,
              torque_limit: float = 6.0, samples: list[int] | None = None) -> dict[str, Any]:  # fmt: skip
    config = V2LimitConfig(system=system, settle=settle, max_iter=max_iter, torque_limit=torque_limit)
    began = time.perf_counter()
    scans: dict[str, Any] = {}
    best = None
    for name in starts:
        x, u, own = start_run(name, system)
        j0 = first_up_sample(config, x)
        log(f"{system}: start {name} (its score {own:.6f}, up from sample {j0})")
        if samples:
            scan = solve_at(config, samples, x, u)
        else:
            scan = scan_score_limit(config, j0, x, u, coarse=coarse, log=log)
        log(f"{system}: start {name}: best S {scan.best.score:.6f} at j {scan.best.j} ({scan.solve_time:.0f} s)")
        scans[name] = {"start_score": own, "start_j": j0, "best_j": scan.best.j, "best_optimiser_score":
                       scan.best.score, "solve_time_s": round(scan.solve_time, 1),
                       "attempts": {str(k): v for k, v in sorted(scan.attempts.items())}}  # fmt: skip
        if best is None or scan.best.score > best[1].score:
            best = (name, scan.best)
    assert best is not None  # at least one start (argparse)
    optimise_time = time.perf_counter() - began
    name, solution = best
    recorded_result, recorded = record_limit_run(get_system(system), solution.x, solution.u)
    replayed = replay_open_loop(get_system(system), recorded.u)
    if not np.array_equal(replayed.trajectory.x, recorded.x):
        log(f"{system}: warning: the open-loop replay differs from the recording")
    meta = {
        "system": system, "score": replayed.score, "criteria": replayed.criteria.as_dict(),
        "recorded_score": recorded_result.score, "optimiser_score": solution.score, "best_start": name,
        "starts": len(starts), "start_entries": starts, "coarse_steps": coarse, "settle_s": settle,
        "margin_m": config.margin, "max_iter": max_iter, "optimiser_torque_limit_nm": torque_limit,
        "first_up_samples": samples, "optimisation_wall_time_s": round(optimise_time, 1),
        "scans": scans,
        "platform": f"{platform.machine()} {platform.python_version()} numpy {np.__version__}",
        "command": "python -m benchmarks.v2_score_limit " + " ".join(sys.argv[1:]),
    }  # fmt: skip
    csv, _ = write_limit(get_system(system), recorded, meta, out)
    log(f"{system}: limit S {replayed.score:.6f} {replayed.criteria} (optimisation {optimise_time:.0f} s) -> {csv}")
    return meta


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--system", default="acrobot,pendubot", help="comma-separated systems")
    parser.add_argument("--starts", default=DEFAULT_STARTS, help="comma-separated registered entries")
    parser.add_argument("--coarse", type=int, default=10, help="grid steps of the coarse scan")
    parser.add_argument("--settle", type=float, default=0.8, help="time to the upright at rest after T[j] [s]")
    parser.add_argument("--max-iter", type=int, default=3000, help="IPOPT iterations per solve")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: the package data)")
    parser.add_argument("--torque-limit", type=float, default=6.0, help="the optimiser's torque bound [Nm]")
    parser.add_argument("--first-up", default=None, help="comma-separated first up samples to solve at (no scan)")
    args = parser.parse_args()
    samples = [int(j) for j in args.first_up.split(",")] if args.first_up else None
    for system in args.system.split(","):
        limit_for(system, args.starts.split(","), args.coarse, args.settle, args.max_iter, args.out,
                  args.torque_limit, samples)  # fmt: skip


if __name__ == "__main__":
    main()
