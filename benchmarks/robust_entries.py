"""The robust entries of issue 17 on both protocols and our combined test, per seed.

For each entry: the v2 performance score, each seed's robustness sub-scores, overall robustness and final score
(with the grid's wall time), and the combined test's success fraction; then the mean over the tuning seeds
(0-4, the seeds the settings were chosen on) and over the held-out seeds (100-109) separately.

    OPENBLAS_NUM_THREADS=1 nice -n 19 .venv/bin/python benchmarks/robust_entries.py --system acrobot \
        --entries tvlqr,tvlqr-robust --seeds 0-4,100-109

``--reuse-unseeded`` runs the tests that draw nothing from the seed (model, responsiveness, delay: no noise, no
perturbation profile) once, on the first seed, and only the seeded ones (the two noise tests, the perturbations)
per seed: the same sub-scores (the reused runs are the same runs), a third of the grid's time for an MPC-type
entry. The grid time printed is then that of the seeded tests (and, on the first seed, of all).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

import workbench as wb
from workbench.models.systems import get_system
from workbench.registry import bound_of
from workbench.statistics import parse_seeds
from workbench.suites.v2.combined import run_combined
from workbench.suites.v2.grid import TESTS, RunResult, assemble, run_from_json, run_robustness

TUNING_SEEDS = frozenset(range(5))
#: The grid's tests whose runs draw nothing from the seed.
UNSEEDED = ("model", "responsiveness", "delay")


def cached(folder: Path | None, name: str) -> Any:
    """The JSON ``folder/name`` if there is one (None without a cache folder or file)."""
    path = folder / name if folder is not None else None
    return json.loads(path.read_text()) if path is not None and path.is_file() else None


def store(folder: Path | None, name: str, data: Any) -> None:
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(json.dumps(data, indent=1) + "\n")


def unseeded_runs(folder: Path | None) -> list[RunResult]:
    """The cached runs of the unseeded tests (none if not cached)."""
    data = cached(folder, "unseeded-runs.json")
    return [run_from_json(r) for r in data] if data else []


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--system", default="acrobot")
    parser.add_argument("--entries", default="tvlqr-robust,tvlqr-robust-gains,evolsac-robust-kf")
    parser.add_argument("--seeds", default="0-4,100-109")
    parser.add_argument("--reuse-unseeded", action="store_true", help="run model, responsiveness, delay once")
    parser.add_argument(
        "--combined-seeds",
        default=None,
        help="seeds of the combined test (default: every seed; 'none': no combined test)",
    )
    parser.add_argument("--cache", type=Path, default=None, help="folder of per-seed results to resume from")
    args = parser.parse_args()
    seeds = parse_seeds(args.seeds)
    combined_seeds = set(seeds if args.combined_seeds is None else
                         () if args.combined_seeds == "none" else parse_seeds(args.combined_seeds))  # fmt: skip
    system = get_system(args.system)  # the suites take a System (the API's verbs also take its name)
    for name in args.entries.split(","):
        folder = args.cache / args.system / name if args.cache is not None else None
        torque = bound_of(name)
        ctrl = wb.make(name, args.system)
        start = time.perf_counter()
        perf = wb.score(ctrl, args.system, bound=torque).score
        print(f"{name} on the {args.system}: performance {perf:.4f} ({time.perf_counter() - start:.1f} s)", flush=True)
        rows = {}
        unseeded: list = unseeded_runs(folder) if args.reuse_unseeded else []
        for seed in seeds:
            hit = cached(folder, f"seed-{seed}.json")
            if hit is not None and (seed not in combined_seeds or np.isfinite(hit["combined"])):
                rows[seed] = hit
                cells = " ".join(f"{k} {v:.3f}" for k, v in hit.items() if k != "grid_seconds")
                print(f"  seed {seed:3d}: {cells} (cached)", flush=True)
                continue
            start = time.perf_counter()
            if args.reuse_unseeded and unseeded:
                seeded = [t for t in TESTS if t not in UNSEEDED]
                result = run_robustness(ctrl, system, seed=seed, bound=torque, tests=seeded)
                result = assemble(args.system, seed, [*unseeded, *result.runs], result.perturbations)
            else:
                result = run_robustness(ctrl, system, seed=seed, bound=torque)
                unseeded = [r for r in result.runs if r.test in UNSEEDED]
                if args.reuse_unseeded:
                    store(folder, "unseeded-runs.json", [asdict(r) for r in unseeded])
            scores = result.scores.as_dict()
            grid_seconds = time.perf_counter() - start
            combined = (run_combined(ctrl, system, seed=seed, bound=torque).success_fraction
                        if seed in combined_seeds else float("nan"))  # fmt: skip
            rows[seed] = {**scores, "final": (perf + scores["overall"]) / 2, "combined": combined}
            cells = " ".join(f"{k} {v:.3f}" for k, v in rows[seed].items())
            print(f"  seed {seed:3d}: {cells} (grid {grid_seconds:.1f} s)", flush=True)
            store(folder, f"seed-{seed}.json", {**rows[seed], "grid_seconds": round(grid_seconds, 1)})
        for label, group in (("tuning seeds 0-4", TUNING_SEEDS), ("held-out seeds", None)):
            chosen = [s for s in seeds if (s in TUNING_SEEDS) == (group is not None)]
            if chosen:
                keys = [k for k in rows[chosen[0]] if k != "grid_seconds"]
                values = {k: [rows[s][k] for s in chosen] for k in keys}  # combined: NaN on seeds without it
                mean = {k: float(np.nanmean(v)) if not np.all(np.isnan(v)) else float("nan") for k, v in values.items()}
                cells = " ".join(f"{k} {v:.3f}" for k, v in mean.items())
                print(f"  mean, {label} ({len(chosen)}): {cells}", flush=True)


if __name__ == "__main__":
    main()
