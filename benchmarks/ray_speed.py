"""The 722-run robustness grid on the local backend and on Ray, for a scalar and a batch controller.

Time whole processes, local against Ray, on a quiet machine, e.g. with a Ray head already running
(``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 ray start --head --node-ip-address=127.0.0.1 --port=6399 --num-cpus=2``)::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/ray_speed.py --controller scalar --backend local
    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/ray_speed.py --controller scalar --backend ray \\
        --address 127.0.0.1:6399

``scalar`` is `NumpyTracker`, an LQR-tracking plug-in in plain numpy called one state at a time (one deep copy
per rollout, as any scalar plug-in); ``scalar-tvlqr`` is the registered ``tvlqr`` behind the same per-call
interface (building it imports python-control, 1.1 s in every worker); ``batch`` is the registered ``tvlqr``.
Each run prints its grid's wall time, without the start-up (imports, connecting), and the overall robustness
(the same on both backends).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from workbench.models.systems import get_system

#: The pendubot's LQR gain about the top, ``workbench.controllers.lqr.LQRController(v2_parameters("pendubot")).K[0]``
#: (python-control's CARE with the default `workbench.controllers.lqr.LQRConfig`), written out: the plug-in needs
#: nothing but
#: numpy.
K_TOP = np.array([-74.0625187195792, -71.58880260094263, -17.239516925082984, -12.792756538438743])

TRAJECTORY = Path(__file__).resolve().parents[1] / "controllers" / "data" / "trajectories" / "pendubot_swingup.csv.gz"


class NumpyTracker:
    """The shipped pendubot swing-up tracked with its stored iLQR gains, then LQR about the top, in plain numpy.

    ``u1 = u_ref[n] - K[n] (x_ref[n] - x)`` at the nearest sample ``n`` (angle errors wrapped), until the state
    enters the box (0.2, 0.2, 1.0, 1.0) around the top; from then on ``u1 = -K_TOP wrap(x - top)``; clipped to
    6 Nm. ``reset()`` starts a rollout on the trajectory again.
    """

    def __init__(self) -> None:
        table = np.loadtxt(TRAJECTORY, delimiter=",", skiprows=1)
        self.dt = float(table[1, 0] - table[0, 0])
        self.x_ref, self.u_ref, self.K = table[:, 1:5], table[:, 5], table[:, 7:11]
        self.top = np.array([np.pi, 0.0, 0.0, 0.0])
        self.box = np.array([0.2, 0.2, 1.0, 1.0])
        self.switched = False

    def reset(self) -> None:
        self.switched = False

    def get_control_output(self, x: np.ndarray, t: float) -> np.ndarray:
        error = np.asarray(x, dtype=float) - self.top
        error[:2] = np.mod(error[:2] + np.pi, 2 * np.pi) - np.pi
        self.switched = self.switched or bool(np.all(np.abs(error) <= self.box))
        if self.switched:
            u = -K_TOP @ error
        else:
            n = min(round(t / self.dt), len(self.u_ref) - 1)
            e = self.x_ref[n] - x
            e[:2] = np.mod(e[:2] + np.pi, 2 * np.pi) - np.pi
            u = self.u_ref[n] - self.K[n] @ e
        return np.array([np.clip(u, -6.0, 6.0), 0.0])


class ScalarTVLQR:
    """`tvlqr` called one state at a time, as a scalar plug-in is: ``u = get_control_output(x, t)``."""

    def __init__(self) -> None:
        from workbench.registry import make

        self.inner = make("tvlqr", "pendubot")

    def reset(self) -> None:
        self.inner.reset()

    def get_control_output(self, x: np.ndarray, t: float) -> np.ndarray:
        return np.asarray(self.inner.get_control_output(x, t))


SPECS = {"scalar": "NumpyTracker", "scalar-tvlqr": "ScalarTVLQR", "batch": None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", choices=list(SPECS), default="scalar")
    parser.add_argument("--backend", choices=["local", "ray"], default="local")
    parser.add_argument("--address", default=None, help="a running Ray head (default: start one in this process)")
    parser.add_argument("--chunk-size", type=int, default=None)
    parser.add_argument("--keep-workers", action="store_true", help="the kept worker pool (needs --address)")
    args = parser.parse_args()
    cls = SPECS[args.controller]
    spec = f"{Path(__file__).resolve()}:{cls}" if cls else "tvlqr"
    if args.backend == "local":
        from workbench.registry import make
        from workbench.suites.v2.grid import run_robustness

        controller = make(spec, "pendubot")
        start = time.perf_counter()
        result = run_robustness(controller, get_system("pendubot"), seed=0)
    else:
        from workbench.distributed import RayBackend, ray_session, submit_grid

        backend = RayBackend(address=args.address, chunk_size=args.chunk_size, keep_workers=args.keep_workers)
        with ray_session(backend):
            start = time.perf_counter()
            result = submit_grid(spec, get_system("pendubot"), seed=0, bound=6.0, backend=backend)()
    elapsed = time.perf_counter() - start
    print(f"{args.controller} {args.backend}: grid {elapsed:.2f} s, overall {result.scores.overall:.6f}")


if __name__ == "__main__":
    main()
