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
import time

import numpy as np

import workbench as wb
from workbench.registry import bound_of
from workbench.statistics import parse_seeds
from workbench.suites.v2.combined import run_combined
from workbench.suites.v2.grid import TESTS, assemble, run_robustness

TUNING_SEEDS = frozenset(range(5))
#: The grid's tests whose runs draw nothing from the seed.
UNSEEDED = ("model", "responsiveness", "delay")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--system", default="acrobot")
    parser.add_argument("--entries", default="tvlqr-robust,tvlqr-robust-gains,evolsac-robust-kf")
    parser.add_argument("--seeds", default="0-4,100-109")
    parser.add_argument("--reuse-unseeded", action="store_true", help="run model, responsiveness, delay once")
    parser.add_argument("--combined-seeds", default=None, help="seeds of the combined test (default: every seed)")
    args = parser.parse_args()
    seeds = parse_seeds(args.seeds)
    combined_seeds = set(parse_seeds(args.combined_seeds) if args.combined_seeds else seeds)
    for name in args.entries.split(","):
        torque = bound_of(name)
        ctrl = wb.make(name, args.system)
        start = time.perf_counter()
        perf = wb.score(ctrl, args.system, bound=torque).score
        print(f"{name} on the {args.system}: performance {perf:.4f} ({time.perf_counter() - start:.1f} s)", flush=True)
        rows = {}
        unseeded: list = []
        for seed in seeds:
            start = time.perf_counter()
            if args.reuse_unseeded and unseeded:
                seeded = [t for t in TESTS if t not in UNSEEDED]
                result = run_robustness(ctrl, args.system, seed=seed, bound=torque, tests=seeded)
                result = assemble(args.system, seed, [*unseeded, *result.runs], result.perturbations)
            else:
                result = run_robustness(ctrl, args.system, seed=seed, bound=torque)
                unseeded = [r for r in result.runs if r.test in UNSEEDED]
            scores = result.scores.as_dict()
            grid_seconds = time.perf_counter() - start
            combined = (run_combined(ctrl, args.system, seed=seed, bound=torque).success_fraction
                        if seed in combined_seeds else float("nan"))  # fmt: skip
            rows[seed] = {**scores, "final": (perf + scores["overall"]) / 2, "combined": combined}
            cells = " ".join(f"{k} {v:.3f}" for k, v in rows[seed].items())
            print(f"  seed {seed:3d}: {cells} (grid {grid_seconds:.1f} s)", flush=True)
        for label, group in (("tuning seeds 0-4", TUNING_SEEDS), ("held-out seeds", None)):
            chosen = [s for s in seeds if (s in TUNING_SEEDS) == (group is not None)]
            if chosen:
                mean = {k: float(np.nanmean([rows[s][k] for s in chosen])) for k in rows[chosen[0]]}
                cells = " ".join(f"{k} {v:.3f}" for k, v in mean.items())
                print(f"  mean, {label} ({len(chosen)}): {cells}", flush=True)


if __name__ == "__main__":
    main()
