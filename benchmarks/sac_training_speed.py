"""Training throughput of SB3 SAC on the batched environment: PyTorch's default CPU Adam against the fused one.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/sac_training_speed.py --system pendubot \
        --net-arch 64,64 --features trig10 --gradient-steps 4

Each variant builds the model `train sac` builds (`workbench.training.sac.new_model`, same seed), fills its
buffer to ``learning_starts`` and then times ``learn`` over ``--transitions`` more; the variants alternate for
``--repeats`` rounds so that a background load shifts both alike. Prints the median transitions per second of
each and their ratio. Run it on a quiet machine for absolute figures.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from workbench.training.env import DoublePendulumVecEnv, EnvConfig
from workbench.training.sac import SACConfig, new_model


def _throughput(config: SACConfig, fused: bool, transitions: int) -> float:
    model = new_model(config, DoublePendulumVecEnv(config.env, config.n_envs, seed=config.seed), fused_adam=fused)
    model.learn(config.learning_starts + 4 * config.n_envs)  # fill the buffer, first gradient steps
    t0 = time.perf_counter()
    model.learn(transitions, reset_num_timesteps=False)
    return transitions / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", default="pendubot")
    parser.add_argument("--net-arch", default="64,64")
    parser.add_argument("--features", default="trig10")
    parser.add_argument("--gradient-steps", type=int, default=4)
    parser.add_argument("--n-envs", type=int, default=32)
    parser.add_argument("--transitions", type=int, default=16_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = SACConfig(env=EnvConfig(system=args.system, reset_near_top=0.5, terminate_on_fall=True),
                       n_envs=args.n_envs, net_arch=tuple(int(n) for n in args.net_arch.split(",")),
                       features=args.features, gradient_steps=args.gradient_steps, learning_starts=2_000)  # fmt: skip
    rates: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(args.repeats):
        for fused in (False, True):
            rates[fused].append(_throughput(config, fused, args.transitions))
    default, fused = statistics.median(rates[False]), statistics.median(rates[True])
    print(f"{args.system} SAC {list(config.net_arch)} {args.features}, {args.gradient_steps} gradient steps per "
          f"{args.n_envs} transitions: default Adam {default:.0f} transitions/s, fused Adam {fused:.0f} "
          f"transitions/s ({fused / default:.2f}x; medians of {args.repeats})")  # fmt: skip


if __name__ == "__main__":
    main()
