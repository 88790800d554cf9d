"""The 722-run robustness grid on the local backend and on Ray, for a scalar and a batch controller.

Time whole processes, local against Ray, on a quiet machine, e.g. with a Ray head already running
(``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 ray start --head --node-ip-address=127.0.0.1 --port=6399 --num-cpus=2``)::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/ray_speed.py --controller scalar --backend local
    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/ray_speed.py --controller scalar --backend ray \\
        --address 127.0.0.1:6399

``scalar`` is `ScalarTVLQR`, the TVLQR entry behind a plain per-call numpy interface (one deep copy per rollout,
as any scalar plug-in); ``batch`` is the registered ``tvlqr``. Each run prints its grid's wall time, without
the start-up (imports, connecting), and the overall robustness (the same on both backends).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from workbench.registry import make


class ScalarTVLQR:
    """`tvlqr` called one state at a time, as a scalar plug-in is: ``u = get_control_output(x, t)``."""

    def __init__(self) -> None:
        self.inner = make("tvlqr", "pendubot")

    def reset(self) -> None:
        self.inner.reset()

    def get_control_output(self, x: np.ndarray, t: float) -> np.ndarray:
        return np.asarray(self.inner.get_control_output(x, t))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", choices=["scalar", "batch"], default="scalar")
    parser.add_argument("--backend", choices=["local", "ray"], default="local")
    parser.add_argument("--address", default=None, help="a running Ray head (default: start one in this process)")
    parser.add_argument("--chunk-size", type=int, default=None)
    args = parser.parse_args()
    spec = f"{Path(__file__).resolve()}:ScalarTVLQR" if args.controller == "scalar" else "tvlqr"
    if args.backend == "local":
        from workbench.robustness_grid import run_robustness

        controller = make(spec, "pendubot")
        start = time.perf_counter()
        result = run_robustness(controller, "pendubot", seed=0)
    else:
        from workbench.distributed import RayBackend, ray_session, submit_grid

        backend = RayBackend(address=args.address, chunk_size=args.chunk_size)
        with ray_session(backend):
            start = time.perf_counter()
            result = submit_grid(spec, "pendubot", seed=0, plant_torque=6.0, backend=backend)()
    elapsed = time.perf_counter() - start
    print(f"{args.controller} {args.backend}: grid {elapsed:.2f} s, overall {result.scores.overall:.6f}")


if __name__ == "__main__":
    main()
