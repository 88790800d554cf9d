"""The time-optimal cart-pole swing-up (issue 20): T*, its score on the protocol, solver time, force sweep.

For the task's plant (``barto1983_quarter``, 2.5 N) at two grid sizes and with an optional rail bound: the
minimum time ``T*``, the swing-up-time score of that trajectory on the protocol's 0.05 s grid and on a 0.5 ms
grid (the entry into the 0.1 m ball), the number of force switches, the largest cart excursion and the IPOPT
time; whether any guess finds a swing-up 2 % shorter; then, with ``--forces``, ``T*`` of the 1983 masses
(``barto1983``) under other force bounds.

    OPENBLAS_NUM_THREADS=1 nice -n 19 .venv/bin/python benchmarks/cartpole_min_time.py [--forces 2.5,10,20]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from workbench.controllers.min_time import (
    CartPoleMinTimeConfig,
    MinTimeConfig,
    cartpole_min_time,
    cartpole_rhs,
    sample_solution,
)
from workbench.models.cartpole import CartPoleParameters, load_cartpole_parameters
from workbench.models.errors import SolverError
from workbench.suites.cartpole.scores import CartPoleSwingupProtocol, swingup_time


def report(label: str, params: CartPoleParameters, config: CartPoleMinTimeConfig) -> None:
    start = time.perf_counter()
    try:
        sol = cartpole_min_time(params, config)
    except SolverError as exc:
        print(f"{label}: {exc} ({time.perf_counter() - start:.1f} s)", flush=True)
        return
    wall = time.perf_counter() - start
    rhs = cartpole_rhs(params)
    protocol = CartPoleSwingupProtocol()
    grid = protocol.times()
    score = swingup_time(grid, sample_solution(sol, rhs, grid), params.L, protocol=protocol)
    fine = np.arange(0.0, protocol.t_final + 1e-9, 0.0005)
    entry = swingup_time(fine, sample_solution(sol, rhs, fine), params.L, protocol=protocol)
    switches = int(np.count_nonzero(np.diff(np.sign(sol.u[:, 0])) != 0))
    print(f"{label}: T* {sol.T:.4f} s, score {score:.3f} s on the 0.05 s grid (ball entry {entry:.4f} s), "
          f"{switches} force switches, max |s| {np.abs(sol.x[:, 0]).max():.3f} m; IPOPT {sol.solve_time:.2f} s "
          f"({sol.iterations} iterations) for the winning guess ({sol.extras['pumps']} half-swings), {wall:.1f} s "
          f"for all guesses {sol.extras['attempts']}", flush=True)  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--forces", default="", help="comma-separated force bounds [N] for the 1983 masses")
    args = parser.parse_args()
    task = load_cartpole_parameters()
    for n in (150, 300):
        solver = MinTimeConfig(intervals=n, time_bounds=(0.2, 10.0))
        report(f"task plant, N={n}", task, CartPoleMinTimeConfig(solver=solver))
    report("task plant, |s| <= 0.3 m", task, CartPoleMinTimeConfig(cart_limit=0.3))
    # no guess finds a swing-up 2 % faster than T* (a local check, not a proof of global optimality)
    t_star = cartpole_min_time(task).T
    shorter = MinTimeConfig(intervals=150, time_bounds=(0.2, 0.98 * t_star))
    report(f"task plant, T <= 0.98 T* = {0.98 * t_star:.4f} s", task,
           CartPoleMinTimeConfig(solver=shorter, pumps=(1, 2, 3, 4, 5, 6, 7)))  # fmt: skip
    classic = load_cartpole_parameters("barto1983")
    for force in (float(f) for f in args.forces.split(",") if f):
        config = CartPoleMinTimeConfig(force_limit=force, pumps=(1, 2, 3, 4, 5, 6, 7))
        report(f"1983 masses, {force:g} N", classic, config)


if __name__ == "__main__":
    main()
