"""Speed of the model-based baselines: swing-up optimisation per robot and full robustness grids.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/baselines_speed.py [--skip-mpc]

Prints the IPOPT + iLQR pipeline time per robot, and the wall time of the 722-run v2 robustness grid for
TVLQR (target <= 10 s) and iLQR-MPC (target <= 20 min), with their scores.
"""

from __future__ import annotations

import argparse
import time

from controllers.baselines import ilqr_mpc, tvlqr
from controllers.swingup import SwingUpPipelineConfig, build_reference
from workbench.robustness import run_robustness


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-mpc", action="store_true", help="skip the (minutes long) MPC grids")
    args = parser.parse_args()
    for system in ("acrobot", "pendubot"):
        t0 = time.perf_counter()
        build_reference(SwingUpPipelineConfig(system=system))
        print(f"{system}: swing-up optimisation (IPOPT collocation + iLQR polish): {time.perf_counter() - t0:.1f} s")
    for name, factory in (("tvlqr", tvlqr), ("ilqr-mpc", ilqr_mpc)):
        if name == "ilqr-mpc" and args.skip_mpc:
            continue
        for system in ("acrobot", "pendubot"):
            controller = factory(system)
            t0 = time.perf_counter()
            result = run_robustness(controller, system, seed=0)
            elapsed = time.perf_counter() - t0
            print(f"{system} {name}: 722-run robustness grid {elapsed:.1f} s, overall {result.scores.overall:.3f}")


if __name__ == "__main__":
    main()
