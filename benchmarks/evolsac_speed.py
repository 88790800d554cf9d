"""Wall time of one SNES generation: 40 candidates x one 10 s rollout at 2 ms with the action noise.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/evolsac_speed.py --actor runs/sac-pendubot/best/actor.npz

Times, in the same run: one noiseless rollout of the actor through `SACController` (the baseline), one
generation of the performance objective (the population plus the noiseless centre, as `finetune_evolsac`
evaluates them) and one of the robust objective. The cost depends on the network size, not on how well the
policy is trained. ``--threads`` simulates batches of candidates in that many threads.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--actor", required=True, help="actor .npz or SB3 .zip")
    parser.add_argument("--system", default=None, help="default: the actor's metadata")
    parser.add_argument("--popsize", type=int, default=40)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    import torch

    from workbench.controllers.evolsac import ActorLayout
    from workbench.controllers.sac import SACController, load_policy
    from workbench.suites.v2.performance import run_performance
    from workbench.training.evolsac import EvolSACConfig, PopulationFitness

    torch.set_num_threads(1)
    actor = load_policy(args.actor, args.system or "acrobot")
    system = args.system or actor.metadata.get("system", "acrobot")
    layout = ActorLayout(actor, "hidden")
    rng = np.random.default_rng(0)
    centre = layout.flatten()
    flat = np.vstack([centre + 0.0075 * rng.standard_normal((args.popsize, layout.size)).astype(np.float32), centre])
    sigmas = [0.1] * args.popsize + [0.0]

    def best_of(fn) -> float:  # type: ignore[no-untyped-def]
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return min(times)

    t_single = best_of(lambda: run_performance(SACController(actor, system), system))
    print(f"{system} actor {[w.shape for w in actor.weights]}, {layout.size} free parameters, threads "
          f"{args.threads}")  # fmt: skip
    print(f"  one noiseless rollout (SACController): {t_single:.2f} s")
    for objective in ("performance", "robust"):
        fit = PopulationFitness(layout, EvolSACConfig(system=system, objective=objective), threads=args.threads)
        t_gen = best_of(lambda fit=fit: fit.evaluate(flat, generation=0, action_noise=sigmas))
        rows = len(flat) * len(fit.scenarios)
        print(f"  one generation, {objective:11s}: {t_gen:.2f} s for {len(flat)} candidates x {len(fit.scenarios)} "
              f"rollouts ({rows} rollouts, {fit.candidates_per_batch} candidates per batch), "
              f"{t_gen / t_single:.1f}x one rollout")  # fmt: skip


if __name__ == "__main__":
    main()
