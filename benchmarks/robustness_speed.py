"""Speed of the simulator: one 10 s performance run and the full 722-run robustness grid.

Controller: the stored-gain pendubot entry (``ref-ilqr-riccati``). Run on a quiet machine:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/robustness_speed.py [--repeat 3]

Prints wall times, simulations per second and, as a baseline in the same run, the simulator alone with a
zero-torque controller (the cost of the stepping loop without the controller's own numpy work).
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from workbench.controllers.base import BatchControllerBase
from workbench.controllers.official import ref_ilqr_riccati
from workbench.models.systems import get_system
from workbench.simulator import simulate
from workbench.suites.v2.grid import run_robustness
from workbench.suites.v2.performance import performance_scenario


class _Zero(BatchControllerBase):
    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        return np.zeros((len(index), 2))


def _best(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="repetitions (the best time is reported)")
    args = parser.parse_args()
    controller = ref_ilqr_riccati(get_system("pendubot"))
    scenario = performance_scenario(get_system("pendubot"))
    simulate(controller, scenario)  # compile / load the plant step once
    single = _best(lambda: simulate(controller, scenario), args.repeat)
    zero = _best(lambda: simulate(_Zero(), scenario), args.repeat)
    grid = _best(lambda: run_robustness(controller, get_system("pendubot"), seed=0), max(1, args.repeat - 1))
    print(f"machine: {platform.machine()}, {platform.python_implementation()} {platform.python_version()}")
    print(f"one 10 s simulation (5000 steps), ref-ilqr-riccati: {single:.3f} s")
    print(f"one 10 s simulation, zero-torque controller (simulator alone): {zero:.3f} s")
    print(f"full robustness grid (722 simulations): {grid:.2f} s = {722 / grid:.0f} simulations/s "
          f"({grid / 722 * 1e3:.1f} ms per simulation)")  # fmt: skip


if __name__ == "__main__":
    main()
