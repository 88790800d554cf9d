"""Bit-for-bit identity of the simulator across a refactor: record a representative set of runs, then compare.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/simulator_identity.py save before.npz
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/simulator_identity.py check before.npz

Every `simulate` call made by the cases below (directly, or inside `run_performance`, `run_swingup` and
`run_robustness`) is recorded: ``t``, ``x``, ``u``, ``x_final``, ``t_final`` and the failure reasons.
``check`` compares them with ``np.array_equal`` (NaN equal to NaN, nothing else tolerated) and the failure
strings exactly; it exits non-zero on any difference.

Cases: the v2 performance run of ``lqr``, ``tvlqr``, ``ilqr-riccati`` and ``tvlqr-robust-adaptive`` on the
acrobot and the pendubot; a batch with every disturbance on (delays in both modes, measurement, torque and
process noise, responsiveness, perturbation profiles, ``selection`` actuation, RK4 and Euler, per-rollout
initial states and seed keys); a scalar controller; controllers that fail mid-run (NaN rows, a wrong shape,
a non-array, an exception, a scalar one raising row by row); the cart-pole swing-up of a registered entry;
seed 0 of the robustness grid's measurement-noise test of ``lqr``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

import workbench.simulator as simulator
import workbench.suites.cartpole.protocol as cartpole_protocol
import workbench.suites.v2.grid as robustness_grid
import workbench.suites.v2.performance as protocols
from workbench import registry
from workbench.controllers.base import BatchControllerBase
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.systems import get_system
from workbench.perturbations import PerturbationProfile, random_profile
from workbench.simulator import Disturbances, Scenario, SimulationConfig

RECORD: list[tuple[str, Any]] = []
_CASE = [""]


def _recording(original: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        out = original(*args, **kwargs)
        RECORD.append((_CASE[0], out))
        return out

    return wrapper


def _install() -> None:
    rec = _recording(simulator.simulate)
    for module in (protocols, cartpole_protocol, robustness_grid):
        module.simulate = rec  # type: ignore[attr-defined]
    globals()["simulate"] = rec


class _Linear(BatchControllerBase):
    """u = -K x on (B, 4) rows, a batch controller that reads every measured component."""

    def __init__(self, gain: np.ndarray) -> None:
        self.gain = np.asarray(gain, dtype=float)

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> np.ndarray:
        return -(x - np.array([np.pi, 0.0, 0.0, 0.0])) @ self.gain.T * 0.05 + np.sin(t)


class _ScalarLinear:
    def __init__(self) -> None:
        self.calls = 0

    def reset(self) -> None:
        self.calls = 0

    def get_control_output(self, x: np.ndarray, t: float) -> np.ndarray:
        self.calls += 1
        return np.array([0.3 * np.sin(x[0]) - 0.1 * x[2], 0.5 * np.cos(t) - 0.05 * x[3] + 1e-3 * self.calls])


class _Flaky(BatchControllerBase):
    """NaN for rollout 1 after 0.1 s; then, when rollout 2 is called after 0.2 s, by ``mode``: a wrong shape,
    a list (not an array), or an exception (each fails every row of that call)."""

    def __init__(self, mode: str) -> None:
        self.mode = mode

    def get_control_output_batch(self, x: np.ndarray, t: float, index: np.ndarray) -> Any:
        u = 0.1 * np.tanh(x[:, :2]) + 0.01 * t
        u[index == 1] = np.nan if t > 0.1 else 0.0
        if t > 0.2 and (index == 2).any():
            if self.mode == "shape":
                return np.zeros((len(index), 3))
            if self.mode == "list":
                return [[0.0, 0.0]] * len(index)
            if self.mode == "object":
                return object()
            raise RuntimeError("rollout 2 seen")
        return u


class _ScalarRaises:
    def reset(self) -> None:
        pass

    def get_control_output(self, x: np.ndarray, t: float) -> Any:
        if x[2] > 0.05:
            raise RuntimeError("moving")
        if x[3] > 0.08:
            return np.zeros(3)
        if x[2] < -0.05:
            return np.array([np.inf, 0.0])
        return np.array([0.2, 0.1])


def _profile(seed: int) -> PerturbationProfile:
    return random_profile(np.random.default_rng(seed))


def _disturbed_batch() -> list[Scenario]:
    pendu, acro = v2_parameters("pendubot"), v2_parameters("acrobot")
    d = [
        Disturbances(),
        Disturbances(measurement_noise=(0.01, 0.02, 0.1, 0.2)),
        Disturbances(torque_noise=(0.1, 0.3)),
        Disturbances(process_noise=(1e-4, 2e-4, 1e-3, 2e-3)),
        Disturbances(responsiveness=0.7),
        Disturbances(responsiveness=1.3),
        Disturbances(delay=0.01),
        Disturbances(delay=0.03, delay_mode="vel"),
        Disturbances(perturbation=_profile(1)),
        Disturbances(
            measurement_noise=(0.01, 0.0, 0.05, 0.0),
            torque_noise=(0.2, 0.2),
            process_noise=(1e-4,) * 4,
            responsiveness=0.8,
            delay=0.006,
            delay_mode="vel",
            perturbation=_profile(2),
        ),
        Disturbances(delay=0.02, perturbation=_profile(3), measurement_noise=(0.0, 0.0, 0.3, 0.3)),
    ]
    out = [Scenario(plant=pendu, disturbances=di, label=f"p{i}") for i, di in enumerate(d)]
    out += [Scenario(plant=pendu, actuation="selection", disturbances=di, label=f"s{i}") for i, di in enumerate(d)]
    out += [Scenario(plant=acro, actuation="selection", disturbances=di, label=f"a{i}") for i, di in enumerate(d)]
    return out


def run_cases() -> None:
    sim = globals()["simulate"]
    for system in ("acrobot", "pendubot"):
        for name in ("lqr", "tvlqr", "ilqr-riccati", "tvlqr-robust-adaptive"):
            _CASE[0] = f"performance/{system}/{name}"
            protocols.run_performance(registry.make(name, system), get_system(system))

    gain = np.array([[10.0, 5.0, 2.0, 1.0], [3.0, 8.0, 1.0, 2.0]])
    batch = _disturbed_batch()
    for integrator in ("rk4", "euler"):
        cfg = SimulationConfig(t_final=3.0, integrator=integrator, x0=(0.1, -0.2, 0.0, 0.3))
        _CASE[0] = f"disturbed/{integrator}"
        sim(_Linear(gain), batch, config=cfg, seed=7)
        _CASE[0] = f"disturbed-keys-x0/{integrator}"
        starts = np.random.default_rng(5).normal(size=(len(batch), 4)) * 0.2
        sim(_Linear(gain), batch, config=cfg, seed=3, seed_keys=list(range(100, 100 + len(batch))), x0=starts)
    _CASE[0] = "disturbed/casadi-backend"
    sim(_Linear(gain), batch[:11], config=SimulationConfig(t_final=0.5), seed=7, backend="casadi")

    _CASE[0] = "scalar"
    sim(_ScalarLinear(), batch[:12], config=SimulationConfig(t_final=1.0), seed=11)
    for mode in ("shape", "list", "object", "raise"):
        _CASE[0] = f"flaky-batch/{mode}"
        sim(_Flaky(mode), batch[:8], config=SimulationConfig(t_final=0.6), seed=2)
    _CASE[0] = "scalar-raises"
    sim(_ScalarRaises(), batch[:12], config=SimulationConfig(t_final=2.0), seed=4)

    _CASE[0] = "cartpole/cartpole-energy-lqr"
    cartpole_protocol.run_swingup(registry.make("cartpole-energy-lqr", "cartpole"), get_system("cartpole"))

    _CASE[0] = "robustness/lqr/measurement_noise"
    robustness_grid.run_robustness(
        registry.make("lqr", "acrobot"), get_system("acrobot"), seed=0, tests=["measurement_noise"]
    )


def _arrays() -> tuple[dict[str, np.ndarray], dict[str, list[str | None]]]:
    arrays: dict[str, np.ndarray] = {}
    failures: dict[str, list[str | None]] = {}
    for k, (case, r) in enumerate(RECORD):
        key = f"{k:03d}:{case}"
        for name in ("t", "x", "u", "x_final"):
            arrays[f"{key}/{name}"] = np.asarray(getattr(r, name))
        arrays[f"{key}/t_final"] = np.array(r.t_final)
        failures[key] = list(r.failures)
    return arrays, failures


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("save", "check"))
    parser.add_argument("path", help="the .npz file (failures go beside it, .json)")
    args = parser.parse_args()
    _install()
    run_cases()
    arrays, failures = _arrays()
    fpath = args.path.removesuffix(".npz") + ".failures.json"
    if args.mode == "save":
        np.savez(args.path, **arrays)
        with open(fpath, "w") as f:
            json.dump(failures, f, indent=1)
        n_failed = sum(f is not None for v in failures.values() for f in v)
        print(f"saved {len(RECORD)} simulate calls, {len(arrays)} arrays, {n_failed} failed rollouts")
        return 0
    ref = np.load(args.path)
    with open(fpath) as f:
        ref_failures = json.load(f)
    bad = [k for k in sorted(set(ref.files) | set(arrays)) if k not in ref.files or k not in arrays
           or ref[k].shape != arrays[k].shape or not np.array_equal(ref[k], arrays[k], equal_nan=True)]  # fmt: skip
    keys = sorted(set(ref_failures) | set(failures))
    bad += [f"{k}/failures" for k in keys if ref_failures.get(k) != failures.get(k)]
    n_failed = sum(f is not None for v in failures.values() for f in v)
    print(f"compared {len(RECORD)} simulate calls, {len(arrays)} arrays, {n_failed} failed rollouts: "
          f"{'all identical' if not bad else f'{len(bad)} differ'}")  # fmt: skip
    for k in bad:
        print("  differs:", k)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
