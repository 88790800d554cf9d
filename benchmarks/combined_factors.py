"""What limits an entry on our combined-disturbance test: the test with one part switched off at a time, and the
success rate by each model parameter's drawn deviation (lower / upper half of its range).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/combined_factors.py --system acrobot \
        --entry tvlqr-robust-adaptive --seed 0 [--split b1,cf1]

``--split NAMES`` adds two runs of the same draws: the model errors of ``NAMES`` alone (every other model parameter
at its nominal value), and every model error but those (``NAMES`` nominal): what a controller that mastered
``NAMES`` could reach at most, and what ``NAMES`` alone cost.

Parts: ``model`` (fraction 0: the nominal model), ``noise`` (no velocity or torque noise), ``delay`` (no delay),
``responsiveness`` (exactly 1). The perturbation profile cannot be switched off (one per run, as in the test).
The table of deviations reads the full test's runs: a parameter whose low and high halves succeed alike does not
limit the entry; one whose one side fails is what the entry's model gets wrong.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from typing import Any

import numpy as np

import workbench as wb
from workbench.models.double_pendulum.parameters import v2_parameters
from workbench.models.systems import System, get_system
from workbench.registry import bound_of
from workbench.scores import final_state_success
from workbench.simulator import SimulationConfig, simulate
from workbench.suites.v2.combined import _APPLY_ORDER, NOISE_KEY_OFFSET, CombinedConfig, combined_runs, run_combined
from workbench.suites.v2.grid import MODEL_TESTS, vary_parameter

#: Each part of the test and the settings that switch it off.
PARTS: dict[str, dict[str, Any]] = {
    "model": {"fraction": 0.0},
    "noise": {"velocity_noise": (0.0, 0.0), "torque_noise": (0.0, 0.0)},
    "delay": {"delay_steps": (0, 0)},
    "responsiveness": {"responsiveness": (1.0, 1.0)},
}


def success_with_drawn(ctrl: object, system: System, seed: int, drawn: set[str], bound: float,
                       config: CombinedConfig | None = None) -> np.ndarray:  # fmt: skip
    """Success (R,) bool of each of the combined test's runs (``seed``, ``config``) with only the model errors of
    ``drawn`` applied (the other model parameters nominal; noise, delay, responsiveness and perturbation as
    drawn)."""
    nominal = v2_parameters(system.name, bound)
    runs = combined_runs(system, seed=seed, bound=bound, config=config)
    scenarios = []
    for conditions, scenario in runs:
        plant = nominal
        for name in (n for n in _APPLY_ORDER if n in drawn):
            plant = vary_parameter(plant, name, conditions.parameters[name])
        scenarios.append(dataclasses.replace(scenario, plant=plant))
    out = simulate(ctrl, scenarios, config=SimulationConfig(), seed=seed,
                   seed_keys=[NOISE_KEY_OFFSET + i for i in range(len(runs))])  # fmt: skip
    return final_state_success(out.x_final) & np.array([f is None for f in out.failures])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--system", default="acrobot")
    parser.add_argument("--entry", default="tvlqr-robust-adaptive")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--split", default="", help="model parameters to split on, e.g. b1,cf1")
    parser.add_argument("--no-parts", action="store_true", help="skip the runs with one part switched off")
    args = parser.parse_args()
    torque = bound_of(args.entry)
    system = get_system(args.system)
    ctrl = wb.make(args.entry, system)
    base = CombinedConfig()
    start = time.perf_counter()
    full = run_combined(ctrl, system, seed=args.seed, config=base, bound=torque)
    print(f"{args.entry} on the {args.system}, seed {args.seed}: full test {full.success_fraction:.3f} "
          f"({time.perf_counter() - start:.0f} s)", flush=True)  # fmt: skip
    split = {n for n in args.split.split(",") if n}
    if split - set(MODEL_TESTS):
        parser.error(f"--split: unknown model parameters {sorted(split - set(MODEL_TESTS))}")
    if split:
        alone = success_with_drawn(ctrl, system, args.seed, split, torque).mean()
        rest = success_with_drawn(ctrl, system, args.seed, set(MODEL_TESTS) - split, torque).mean()
        label = ",".join(sorted(split))
        print(f"  model errors of {label} alone: {alone:.3f}; every model error but those: {rest:.3f}", flush=True)
    parts: dict[str, dict[str, Any]] = {} if args.no_parts else PARTS
    for part, off in parts.items():
        result = run_combined(ctrl, system, seed=args.seed, config=dataclasses.replace(base, **off),
                              bound=torque)  # fmt: skip
        print(f"  without {part:15s}: {result.success_fraction:.3f}", flush=True)
    print(
        "  success by each parameter's draw (full test's runs), split at its median (the nominal value's "
        "neighbourhood): low half / high half"
    )
    names = sorted(full.runs[0].parameters)
    ok = np.array([r.success for r in full.runs])
    for name in names:
        values = np.array([r.parameters[name] for r in full.runs])
        centre = float(np.median(values))
        low, high = ok[values <= centre], ok[values > centre]
        print(f"    {name:6s} {low.mean():.3f} / {high.mean():.3f}  (split at {centre:.4g})")


if __name__ == "__main__":
    main()
