"""Speed of the full 722-run robustness grid of a SAC actor through the batched actor network.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/sac_robustness_speed.py --actor runs/sac-acrobot/best/actor.npz

The cost depends on the network size, not on how well the policy is trained: any [256, 256] actor measures
what a shipped policy costs.
"""

from __future__ import annotations

import argparse
import time

from workbench.controllers.sac import SACController, load_policy
from workbench.registry import bound_of
from workbench.suites.v2.grid import run_robustness


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--actor", required=True, help="actor .npz or SB3 .zip")
    parser.add_argument("--system", default=None, help="default: the actor's metadata")
    args = parser.parse_args()
    actor = load_policy(args.actor, args.system or "acrobot")
    system = args.system or actor.metadata.get("system", "acrobot")
    controller = SACController(actor, system)
    t0 = time.perf_counter()
    torque = bound_of(args.actor)  # the leaderboard's plant for a policy file: its action scale
    result = run_robustness(controller, system, seed=0, bound=torque)
    elapsed = time.perf_counter() - t0
    layers = [w.shape for w in actor.weights]
    print(f"{system} SAC actor {layers} ({actor.n_parameters} parameters): 722-run grid {elapsed:.1f} s "
          f"({722 / elapsed:.0f} simulations/s), overall robustness {result.scores.overall:.3f} "
          f"({torque:g} Nm plant)")  # fmt: skip


if __name__ == "__main__":
    main()
