"""Speed of the model-based baselines: swing-up optimisation per robot and full robustness grids.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/baselines_speed.py [--skip-mpc]

Prints the IPOPT + iLQR pipeline time per robot, and for TVLQR (grid target <= 10 s), iLQR Riccati gains
and iLQR-MPC (grid target <= 20 min) the v2 performance score and the wall time and scores of the 722-run
robustness grid.
"""

from __future__ import annotations

import argparse
import time

from workbench.controllers.baselines import ilqr_mpc, ilqr_riccati, tvlqr
from workbench.controllers.swingup import SwingUpPipelineConfig, build_reference
from workbench.models.systems import get_system
from workbench.suites.v2.grid import run_robustness
from workbench.suites.v2.performance import run_performance


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-mpc", action="store_true", help="skip the (minutes long) MPC grids")
    args = parser.parse_args()
    for system in ("acrobot", "pendubot"):
        t0 = time.perf_counter()
        build_reference(SwingUpPipelineConfig(system=system))
        print(f"{system}: swing-up optimisation (IPOPT collocation + iLQR polish): {time.perf_counter() - t0:.1f} s")
    for name, factory in (("tvlqr", tvlqr), ("ilqr-riccati", ilqr_riccati), ("ilqr-mpc", ilqr_mpc)):
        if name == "ilqr-mpc" and args.skip_mpc:
            continue
        for system in ("acrobot", "pendubot"):
            target = get_system(system)
            controller = factory(target)
            perf = run_performance(controller, target).criteria
            t0 = time.perf_counter()
            result = run_robustness(controller, target, seed=0)
            elapsed = time.perf_counter() - t0
            subs = ", ".join(f"{k} {v:.3f}" for k, v in result.scores.as_dict().items())
            print(f"{system} {name}: performance {perf.score:.4f} (success {perf.success}, swing-up "
                  f"{perf.swingup_time:.3f} s); 722-run robustness grid {elapsed:.1f} s: {subs}")  # fmt: skip


if __name__ == "__main__":
    main()
